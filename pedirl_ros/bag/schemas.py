"""Complete ``ros2msg`` message definitions, as rosbag2 stores them in an MCAP schema record.

A complete definition is the type's own ``.msg`` text, then every type it depends on (recursively,
each once, in order of first use), each after a line of 80 ``=`` and a line ``MSG: pkg/msg/Type``
(rosbag2's docs/message_definition_encoding.md).

Where the ``.msg`` texts come from, first match wins:
1. ``share/<pkg>/msg/<Type>.msg`` under every prefix of ``AMENT_PREFIX_PATH`` and under ``sys.prefix``
   (a sourced ROS 2 install or the PyPI wheels in a venv): exactly what rosbag2 would read;
2. the snapshot in ``pedirl_ros/bag/_msg_snapshot.py``: the Kilted texts of the types the nodes publish
   and their dependencies, so that the writer also works offline, without any ROS installed.
   Regenerate it with ``python -m pedirl_ros.bag.schemas --snapshot`` (a test checks it against the
   installed files when they exist).

No rclpy here: the bag package must run on a laptop without ROS.
"""

from __future__ import annotations

import functools
import os
import re
import sys
from pathlib import Path

from pedirl_ros.core.errors import PedirlError

DELIMITER = "=" * 80
"""The line rosbag2 puts before each dependency's definition."""

PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})

NODE_TYPES = (
    "std_msgs/msg/String",
    "std_msgs/msg/Float64MultiArray",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseArray",
    "visualization_msgs/msg/MarkerArray",
    "diagnostic_msgs/msg/DiagnosticArray",
)
"""The types on the pedirl topics (msg_docs/): the snapshot holds them and their dependencies."""


class SchemaError(PedirlError):
    """A message type's definition cannot be found or is malformed."""


def normalize_type(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``; SchemaError on anything else."""
    parts = type_name.strip().split("/")
    if len(parts) == 2 and all(parts):
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3 and parts[1] == "msg" and parts[0] and parts[2]:
        return type_name.strip()
    raise SchemaError(f"message type {type_name!r}: expected 'pkg/msg/Type' or 'pkg/Type'")


def share_prefixes() -> list[Path]:
    """Install prefixes searched for ``share/<pkg>/msg``: AMENT_PREFIX_PATH, then sys.prefix."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    return prefixes


def _installed_text(type_name: str) -> str | None:
    pkg, _, name = type_name.split("/")
    for prefix in share_prefixes():
        path = prefix / "share" / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text(encoding="utf-8")
    return None


def _snapshot_text(type_name: str) -> str | None:
    from pedirl_ros.bag._msg_snapshot import MSG_TEXTS

    return MSG_TEXTS.get(type_name)


def msg_text(type_name: str, *, installed: bool = True) -> str:
    """The ``.msg`` text of one type: the installed file (unless `installed` is False), else the snapshot."""
    type_name = normalize_type(type_name)
    text = _installed_text(type_name) if installed else None
    if text is None:
        text = _snapshot_text(type_name)
    if text is None:
        raise SchemaError(
            f"no definition for {type_name}: not under share/{type_name.split('/')[0]}/msg of "
            f"{', '.join(str(p) for p in share_prefixes())} nor in the shipped snapshot; "
            "source the ROS 2 install that has it"
        )
    return text


_FIELD = re.compile(r"^\s*([A-Za-z][\w/]*)(?:<=\d+)?(\[[^\]]*\])?\s+([A-Za-z]\w*)")


def field_types(type_name: str, text: str) -> list[str]:
    """The non-primitive types the fields of a ``.msg`` text use, normalised, in order, without repeats."""
    pkg = type_name.split("/")[0]
    seen: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        match = _FIELD.match(line)
        if match is None:
            raise SchemaError(f"{type_name}: cannot parse the definition line {raw.strip()!r}")
        base = match.group(1)
        if base in PRIMITIVE_TYPES:
            continue
        if base == "Header":
            dep = "std_msgs/msg/Header"
        elif "/" in base:
            dep = normalize_type(base)
        else:
            dep = f"{pkg}/msg/{base}"
        if dep not in seen:
            seen.append(dep)
    return seen


@functools.cache
def complete_definition(type_name: str, *, installed: bool = True) -> str:
    """The complete ``ros2msg`` definition of a type: its text, then each dependency once (depth first).

    `installed` False uses the shipped snapshot only (what an offline laptop gets).
    """
    root = normalize_type(type_name)
    order: list[str] = []
    texts: dict[str, str] = {}

    def visit(name: str) -> None:
        if name in texts:
            return
        texts[name] = msg_text(name, installed=installed)
        order.append(name)
        for dep in field_types(name, texts[name]):
            visit(dep)

    visit(root)
    parts = [texts[root].rstrip("\n")]
    for name in order[1:]:
        parts.append(f"{DELIMITER}\nMSG: {name}\n{texts[name].rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


def dependencies(type_name: str, *, installed: bool = True) -> list[str]:
    """Every type a type depends on, itself first (the order of complete_definition)."""
    text = complete_definition(type_name, installed=installed)
    return [normalize_type(type_name), *re.findall(r"^MSG: (\S+)$", text, flags=re.MULTILINE)]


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
