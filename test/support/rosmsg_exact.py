"""A strict reader of ros2msg schemas, as Foxglove's and PlotJuggler's parsers read them, and a CDR decoder.

Strict where the lenient readers (rosbags, mcap_ros2) are not: a field type is looked up **by the exact
name** the schema gives its definition (``MSG: std_msgs/Header`` serves ``std_msgs/Header``, not
``std_msgs/msg/Header``); a type without a package is resolved in the package of the definition that
uses it (``Pose`` in a geometry_msgs definition -> ``geometry_msgs/Pose``). A missing name is an error, as
in Foxglove ("Expected 1 top level type definition for 'std_msgs/Header' but found 0").

Written for the tests, independent of pedirl_ros.bag: it must catch what the writer gets wrong.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass

PRIMITIVES = {
    "bool": ("?", 1), "byte": ("B", 1), "char": ("B", 1), "int8": ("b", 1), "uint8": ("B", 1),
    "int16": ("h", 2), "uint16": ("H", 2), "int32": ("i", 4), "uint32": ("I", 4), "int64": ("q", 8),
    "uint64": ("Q", 8), "float32": ("f", 4), "float64": ("d", 8),
}
DELIMITER = re.compile(r"^={80}$")
FIELD = re.compile(r"^([A-Za-z][\w/]*)(<=\d+)?(\[(<=)?(\d*)\])?\s+([A-Za-z]\w*)(\s*=.*)?")


class ExactNameError(ValueError):
    """A schema names a type it does not define under exactly that name."""


@dataclass(frozen=True)
class Field:
    name: str
    type: str
    """A primitive, ``string``, ``wstring``, or the exact name of a definition in the schema."""
    array: bool
    length: int | None
    """Fixed length of an array; None for a sequence (or a bounded sequence)."""


def parse_schema(root_name: str, text: str) -> dict[str, list[Field]]:
    """Definitions of a ros2msg schema by exact name; the root under `root_name`. ExactNameError when a
    field names a type that no ``MSG:`` section defines under that exact name."""
    sections: list[tuple[str, list[str]]] = [(root_name, [])]
    lines = text.split("\n")
    i = 0
    while i < len(lines):
        if DELIMITER.match(lines[i]) and i + 1 < len(lines) and lines[i + 1].startswith("MSG: "):
            sections.append((lines[i + 1][5:].strip(), []))
            i += 2
            continue
        sections[-1][1].append(lines[i])
        i += 1
    names = [name for name, _ in sections]
    definitions: dict[str, list[Field]] = {}
    for name, body in sections:
        if name in definitions:
            raise ExactNameError(f"{name} is defined twice")
        package = name.split("/")[0]
        fields = []
        for raw in body:
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            match = FIELD.match(line)
            if match is None:
                raise ValueError(f"{name}: cannot parse {raw!r}")
            base, _bound, array, _upper, length, field_name, constant = match.groups()
            if constant and "=" in constant and not array:
                continue  # a constant, not a field
            if base not in PRIMITIVES and base not in ("string", "wstring"):
                base = base if "/" in base else f"{package}/{base}"
                if base not in names:
                    raise ExactNameError(
                        f"Expected 1 top level type definition for '{base}' but found 0 (schema {root_name})")
            fixed = int(length) if array and length and not _upper else None
            fields.append(Field(field_name, base, bool(array), fixed))
        definitions[name] = fields
    return definitions


class CdrReader:
    """Little-endian plain CDR (XCDR1) as ROS 2 serializes it; alignment from the end of the 4-byte header."""

    def __init__(self, data: bytes) -> None:
        if data[:2] != b"\x00\x01":
            raise ValueError(f"expected little-endian CDR, got encapsulation {data[:2].hex()}")
        self.data = data
        self.pos = 4

    def _align(self, size: int) -> None:
        self.pos += -(self.pos - 4) % size

    def primitive(self, type_name: str):
        code, size = PRIMITIVES[type_name]
        self._align(size)
        (value,) = struct.unpack_from("<" + code, self.data, self.pos)
        self.pos += size
        return value

    def string(self) -> str:
        n = self.primitive("uint32")
        raw = self.data[self.pos:self.pos + n]
        if len(raw) != n or (n and raw[-1] != 0):
            raise ValueError("string runs past the message or lacks its NUL")
        self.pos += n
        return raw[:-1].decode("utf-8")

    def remaining(self) -> int:
        return len(self.data) - self.pos


def decode(definitions: dict[str, list[Field]], root: str, data: bytes) -> tuple[dict, int]:
    """Decode one message with the exact-name definitions; returns (fields as a dict, bytes left over)."""
    reader = CdrReader(data)

    def one(type_name: str):
        if type_name in PRIMITIVES:
            return reader.primitive(type_name)
        if type_name == "string":
            return reader.string()
        if type_name == "wstring":
            raise ValueError("wstring is not used by the pedirl topics")
        return {f.name: value(f) for f in definitions[type_name]}

    def value(f: Field):
        if not f.array:
            return one(f.type)
        n = f.length if f.length is not None else reader.primitive("uint32")
        return [one(f.type) for _ in range(n)]

    out = one(root)
    if reader.remaining() < 0:
        raise ValueError("decoded past the end of the message")
    return out, reader.remaining()
