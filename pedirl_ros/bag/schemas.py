r"""Complete message definitions, byte for byte as rosbag2 stores them in an MCAP schema record.

rosbag2 (rosbag2_cpp's LocalMessageDefinitionSource) builds the text of a type like this, and so do we:
- the type's own ``.msg`` file, verbatim (trailing newline included);
- its dependencies: every field type that is not a primitive, found with one regular expression over the
  whole file (``(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+``), **as written** in the file
  (``std_msgs/Header``), a name without a package resolved to the file's package (``Pose`` inside
  geometry_msgs -> ``geometry_msgs/Pose``); per file a *sorted set* (byte order), not the order of use;
- depth first: after a file, for each of its dependencies not seen before anywhere in the tree, ``"\n"``,
  then a line of 80 ``=``, then ``MSG: <the name as written>``, then that dependency's own text and its
  dependencies. Names are compared as written (``std_msgs/Header`` and ``std_msgs/msg/Header`` differ).
- A type without a ``.msg`` file falls back to its ``.idl``: the text then starts with the delimiter
  ``IDL: pkg/msg/Type``, dependencies are the ``#include`` lines, and the schema encoding is ``ros2idl``.

Foxglove, Lichtblick and PlotJuggler look dependencies up by exactly these names, which is why the names
must be written as rosbag2 writes them.

Where the files come from, first match wins:
1. ``share/<pkg>/msg/<Type>.msg`` (or ``.idl``) under every prefix of ``AMENT_PREFIX_PATH`` and under
   ``sys.prefix`` (a sourced ROS 2 install or the PyPI wheels in a venv): what rosbag2 would read;
2. the snapshot in ``pedirl_ros/bag/_msg_snapshot.py``: the Kilted ``.msg`` texts of the types the nodes
   publish and of their dependencies, so that the writer also works offline, without any ROS installed.
   Regenerate it with ``python -m pedirl_ros.bag.schemas --snapshot`` (a test checks it against the
   installed files when they exist).

No rclpy here: the bag package must run on a laptop without ROS.
"""

from __future__ import annotations

import functools
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from pedirl_ros.bag.errors import SchemaError

DELIMITER = "=" * 80
"""The line rosbag2 puts before each dependency's definition."""

PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string",
})
"""rosbag2's list of primitive field types (``wstring`` is not in it: rosbag2 treats it as a dependency)."""

MAX_DEPTH = 50
"""Deepest nesting of dependencies followed before giving up (rosbag2's limit)."""

NODE_TYPES = (
    "std_msgs/msg/String",
    "std_msgs/msg/Float64MultiArray",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseArray",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "nav_msgs/msg/Odometry",
    "nav_msgs/msg/Path",
    "nav_msgs/msg/OccupancyGrid",
    "visualization_msgs/msg/MarkerArray",
    "diagnostic_msgs/msg/DiagnosticArray",
)
"""The types on the pedirl topics (msg_docs/): the snapshot holds them and their dependencies (a test checks
that every type of the topic contract is listed here)."""

_TYPE_NAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$")
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r"(?:^|\n)#include\s+(?:\"|<)([a-zA-Z0-9_/]+)\.idl(?:\"|>)")


def normalize_type(type_name: str, *, strict: bool = True) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``, the one spelling the writer records and the
    reader compares. Anything else: SchemaError, or with strict=False (a recording's schema name, which
    reading reports rather than refuses) the name unchanged."""
    match = _TYPE_NAME.match(type_name.strip())
    if match is None:
        if strict:
            _split(type_name.strip())  # raises the SchemaError
        return type_name
    return f"{match.group(1)}/msg/{match.group(2)}"


def share_prefixes() -> list[Path]:
    """Install prefixes searched for ``share/<pkg>/msg``: AMENT_PREFIX_PATH, then sys.prefix."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    return prefixes


def _split(type_name: str) -> tuple[str, str]:
    """``pkg/Type``, ``pkg/msg/Type`` -> (pkg, Type) as rosbag2 matches them; SchemaError otherwise."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise SchemaError(f"message type {type_name!r}: expected 'pkg/msg/Type' or 'pkg/Type'")
    return match.group(1), match.group(2)


def _read_exact(path: Path) -> str:
    """A file's text exactly as stored (no newline translation, as rosbag2 reads it)."""
    return path.read_bytes().decode("utf-8")


def _installed_file(type_name: str, extension: str = ".msg") -> str | None:
    pkg, name = _split(type_name)
    for prefix in share_prefixes():
        path = prefix / "share" / pkg / "msg" / f"{name}{extension}"
        if path.is_file():
            return _read_exact(path)
    return None


def _installed_text(type_name: str) -> str | None:
    return _installed_file(type_name, ".msg")


def _snapshot_text(type_name: str) -> str | None:
    from pedirl_ros.bag._msg_snapshot import MSG_TEXTS

    pkg, name = _split(type_name)
    return MSG_TEXTS.get(f"{pkg}/msg/{name}")


def msg_text(type_name: str, *, installed: bool = True) -> str:
    """The ``.msg`` text of one type: the installed file (unless `installed` is False), else the snapshot."""
    text = _installed_text(type_name) if installed else None
    if text is None:
        text = _snapshot_text(type_name)
    if text is None:
        pkg, name = _split(type_name)
        raise SchemaError(
            f"no definition for {pkg}/msg/{name}: not under share/{pkg}/msg of "
            f"{', '.join(str(p) for p in share_prefixes())} nor in the shipped snapshot; "
            "source the ROS 2 install that has it"
        )
    return text


def msg_dependencies(text: str, package: str) -> list[str]:
    """The dependencies of one ``.msg`` text as rosbag2 finds them: names as written, relative ones
    prefixed with `package`, primitives left out, sorted, without repeats."""
    found = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name in PRIMITIVE_TYPES:
            continue
        found.add(name if "/" in name else f"{package}/{name}")
    return sorted(found)


def idl_dependencies(text: str) -> list[str]:
    """The ``#include``d types of one ``.idl`` text (``pkg/msg/Type``), sorted, without repeats."""
    return sorted({m.group(1) for m in _IDL_INCLUDE.finditer(text)})


@dataclass(frozen=True)
class MessageDefinition:
    """A schema record's content: `encoding` ``ros2msg`` or ``ros2idl``, `text` the complete definition."""

    encoding: str
    text: str


def _full_text(root: str, load, dependencies, kind: str) -> str:
    """rosbag2's recursion: text, then each dependency not seen before, after the delimiter."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaError(f"{root}: dependencies nested deeper than {MAX_DEPTH} levels")
        text = load(name)
        out = [text]
        for dep in dependencies(text, _split(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out.append(f"\n{DELIMITER}\n{kind}: {dep}\n")
                out.append(append(dep, depth - 1))
        return "".join(out)

    return append(root, MAX_DEPTH)


@functools.cache
def message_definition(type_name: str, *, installed: bool = True) -> MessageDefinition:
    """The complete definition of a type as rosbag2 writes it (see the module docstring).

    `installed` False uses the shipped snapshot only (what an offline laptop gets).
    """
    root = type_name.strip()
    _split(root)
    try:
        return MessageDefinition("ros2msg", _full_text(root, lambda n: msg_text(n, installed=installed),
                                                       msg_dependencies, "MSG"))
    except SchemaError:
        if not installed or _installed_file(root, ".idl") is None:
            raise

    def load_idl(name: str) -> str:
        text = _installed_file(name, ".idl")
        if text is None:
            raise SchemaError(f"no .msg or .idl definition for {name}")
        return text

    text = _full_text(root, load_idl, lambda t, _pkg: idl_dependencies(t), "IDL")
    return MessageDefinition("ros2idl", f"{DELIMITER}\nIDL: {root}\n{text}")


def complete_definition(type_name: str, *, installed: bool = True) -> str:
    """The complete definition text of a type (message_definition(...).text)."""
    return message_definition(type_name, installed=installed).text


def dependencies(type_name: str, *, installed: bool = True) -> list[str]:
    """Every type a type's complete definition holds, itself first, normalised to ``pkg/msg/Type``."""
    text = complete_definition(type_name, installed=installed)
    names = [type_name, *re.findall(r"^(?:MSG|IDL): (\S+)$", text, flags=re.MULTILINE)]
    out: list[str] = []
    for name in names:
        pkg, base = _split(name)
        if f"{pkg}/msg/{base}" not in out:
            out.append(f"{pkg}/msg/{base}")
    return out


def _write_snapshot(path: Path) -> None:
    """Regenerate the shipped snapshot from the installed ``.msg`` files of NODE_TYPES' closure."""
    names: list[str] = []
    for root in NODE_TYPES:
        for name in dependencies(root, installed=True):
            if _installed_text(name) is None:
                raise SchemaError(f"{name} is not installed; cannot regenerate the snapshot")
            if name not in names:
                names.append(name)
    lines = [
        "# ruff: noqa: E501",
        '"""Generated by `python -m pedirl_ros.bag.schemas --snapshot` from the installed ROS 2 .msg files.',
        "",
        "The Kilted interface definitions of the types the pedirl nodes publish and of their dependencies,",
        "verbatim, so that bags written without a ROS install carry the same schemas. Do not edit by hand.",
        '"""',
        "",
        "MSG_TEXTS: dict[str, str] = {",
    ]
    for name in sorted(names):
        lines.append(f"    {name!r}: {_installed_text(name)!r},")
    lines.append("}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    if sys.argv[1:] == ["--snapshot"]:
        _write_snapshot(Path(__file__).with_name("_msg_snapshot.py"))
    else:
        for arg in sys.argv[1:] or list(NODE_TYPES):
            print(complete_definition(arg))
