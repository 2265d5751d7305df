"""JSON and YAML from users' files, topics and recordings, within the limits of core/limits.py.

- `load_json`: refuses nesting deeper than LIMITS.nesting_depth (checked on the text before parsing, so
  a 100,000-deep array is one error, never a RecursionError), NaN/Infinity and numbers that overflow to
  infinity (1e999), integers of more than LIMITS.number_digits digits, and texts over a size limit.
- `load_yaml`: a first pass over PyYAML's event stream (iterative: no recursion) measures the nesting
  depth and the number of nodes once every alias is expanded, and refuses an alias bomb or deep nesting
  before anything is built; then the safe loader (duplicate keys refused) builds the data.

Every error is `error` (a PedirlError subclass) with a message that names `source` and quotes at most a
short prefix of the bad text.
"""

from __future__ import annotations

import functools
import json
import math
import re
from typing import Any

import numpy as np

from pedirl_ros.core.errors import PedirlError
from pedirl_ros.core.limits import LIMITS, quote

_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_OPEN = np.zeros(256, dtype=np.int8)
_OPEN[[ord("["), ord("{")]] = 1
_OPEN[[ord("]"), ord("}")]] = -1


def json_depth(text: str | bytes) -> int:
    """Deepest nesting of arrays/objects in a JSON text (strings skipped), without parsing it."""
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    if "[" not in text and "{" not in text:
        return 0
    bare = _JSON_STRING.sub("", text) if '"' in text else text
    codes = np.frombuffer(bare.encode("utf-8", errors="replace"), dtype=np.uint8)
    steps = _OPEN[codes]
    if not steps.any():
        return 0
    return int(np.max(np.cumsum(steps, dtype=np.int64)))


class _RefusedError(ValueError):
    pass


def _constant(name: str) -> float:
    raise _RefusedError(f"{name} is not a number JSON allows")


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _RefusedError(f"the number {quote(text)} is out of range")
    return value


def _int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > LIMITS.number_digits:
        raise _RefusedError(f"an integer of {digits:,} digits (at most {LIMITS.number_digits})")
    return int(text)


_CHECKED = json.JSONDecoder(parse_constant=_constant, parse_float=_float, parse_int=_int)
"""The checking decoder, built once (json.loads with hooks builds one per call)."""
_SCAN = _CHECKED.scan_once
_VALUE_START = frozenset('{["-0123456789tfnNI')
_VALUE_END = frozenset('}]"0123456789elyN')
"""First and last characters of a JSON text without surrounding whitespace (or a BOM)."""


def load_json(text: str | bytes, source: str, error: type[PedirlError], *, max_bytes: int | None = None) -> Any:
    """Parse one JSON value; `error` ("<source>: ...") on invalid JSON or any limit exceeded.

    max_bytes: the largest text accepted (None: no size check here, the caller bounded the input).
    """
    if max_bytes is not None and len(text) > max_bytes:
        raise error(f"{source}: {len(text):,} bytes of JSON, over the limit of {max_bytes:,}")
    # Nesting can be no deeper than the number of opening brackets: counting them (in C) settles almost
    # every message without the full scan.
    opening = text.count(b"[") + text.count(b"{") if isinstance(text, bytes) else text.count("[") + text.count("{")
    depth = json_depth(text) if opening > LIMITS.nesting_depth else 0
    if depth > LIMITS.nesting_depth:
        raise error(f"{source}: JSON nested {depth:,} levels deep, over the limit of {LIMITS.nesting_depth}")
    if isinstance(text, str) and text[:1] in _VALUE_START and text[-1:] in _VALUE_END:
        # No whitespace around it: one scan, as JSONDecoder.decode makes; anything else (an error, more
        # after the value) goes the whole way below, which says what is wrong
        try:
            value, end = _SCAN(text, 0)
        except (_RefusedError, StopIteration, ValueError, RecursionError):
            pass
        else:
            if end == len(text):
                return value
    try:
        if isinstance(text, str) and not text.startswith("\ufeff"):  # (json.loads refuses a BOM first)
            return _CHECKED.decode(text)
        return json.loads(text, parse_constant=_constant, parse_float=_float, parse_int=_int)
    except _RefusedError as exc:
        raise error(f"{source}: invalid JSON: {exc}") from None
    except json.JSONDecodeError as exc:
        raise error(f"{source}: invalid JSON: {exc.msg} (line {exc.lineno} column {exc.colno})") from None
    except (ValueError, RecursionError, UnicodeDecodeError) as exc:
        raise error(f"{source}: invalid JSON: {quote(str(exc))}") from None


def check_record(record: object, where: str, fields: tuple[str, ...], required: tuple[str, ...],
                 error: type[PedirlError]) -> dict:
    """A JSON-lines record of a file format: an object, with only `fields`, every one of `required`;
    `error` ("<where>: ...") naming the first field that is not."""
    if not isinstance(record, dict):
        raise error(f"{where}: expected a JSON object per line, got {type(record).__name__}")
    unknown = sorted(set(record) - set(fields))
    if unknown:
        raise error(f"{where}: field {quote(unknown[0])}: unknown field; fields are {', '.join(fields)} "
                    "(put anything else under 'meta')")
    for key in required:
        if key not in record:
            raise error(f"{where}: field {quote(key)}: missing required field")
    return record


def try_json(text: str | bytes, *, max_bytes: int | None = None) -> tuple[Any, str]:
    """(value, "") or (None, the reason): load_json for callers that count refusals instead of raising."""
    try:
        return load_json(text, "message", PedirlError, max_bytes=max_bytes), ""
    except PedirlError as exc:
        return None, str(exc).removeprefix("message: ")


# --------------------------------------------------------------------------- YAML


class _KeyError(PedirlError):
    pass


@functools.cache
def _loader() -> type:
    """The safe loader (libyaml's parser when PyYAML was built with it, about 10 times faster, else the
    pure-Python one), refusing duplicate mapping keys (PyYAML silently keeps the last one). Built on
    first use: importing PyYAML costs start-up that commands reading no YAML should not pay."""
    import yaml

    class UniqueKeyLoader(getattr(yaml, "CSafeLoader", yaml.SafeLoader)):  # type: ignore[misc]
        pass

    def construct_mapping(loader: UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, int] = {}
        for key_node, _value in node.value:
            key = loader.construct_object(key_node, deep=deep)
            try:
                hash(key)
            except TypeError:
                line, kind = key_node.start_mark.line + 1, type(key).__name__
                raise _KeyError(f"line {line}: a mapping key must be a plain value, got a {kind}") from None
            if key in seen:
                raise _KeyError(f"duplicate key {quote(key)} at line {key_node.start_mark.line + 1}")
            seen[key] = key_node.start_mark.line
        return yaml.constructor.SafeConstructor.construct_mapping(loader, node, deep=deep)

    UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, construct_mapping)
    return UniqueKeyLoader


def _check_yaml_events(text: str, source: str, error: type[PedirlError]) -> None:
    """Depth and alias-expanded size from the event stream, before any node is composed."""
    sizes: dict[str, int] = {}  # anchor -> expanded node count of its subtree
    opened: list[tuple[str | None, int]] = []  # open collections: (anchor, expanded count at their start)
    expanded = 0
    import yaml

    for event in yaml.parse(text, Loader=_loader()):
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            if len(opened) >= LIMITS.nesting_depth:
                line = event.start_mark.line + 1
                raise error(f"{source}: line {line}: YAML nested more than {LIMITS.nesting_depth} levels deep")
            opened.append((event.anchor, expanded))
            expanded += 1
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            anchor, before = opened.pop()
            if anchor is not None:
                sizes[anchor] = expanded - before
        elif isinstance(event, yaml.ScalarEvent):
            if event.anchor is not None:
                sizes[event.anchor] = 1
            expanded += 1
        elif isinstance(event, yaml.AliasEvent):
            expanded += sizes.get(event.anchor, 1)
        if expanded > LIMITS.yaml_expanded_nodes:
            raise error(f"{source}: YAML expands to more than {LIMITS.yaml_expanded_nodes:,} nodes once its "
                        "aliases are expanded; write the values out instead of aliasing aliases")


def load_yaml(text: str, source: str, error: type[PedirlError]) -> Any:
    """YAML text -> data (safe loader, duplicate keys refused) within the nesting and alias limits."""
    import yaml

    try:
        _check_yaml_events(text, source, error)
        return yaml.load(text, Loader=_loader())
    except _KeyError as exc:
        raise error(f"{source}: {exc}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        if "nesting depth" in problem:  # libyaml's own limit, met before ours on the deepest files
            raise error(f"{source}: {where}YAML nested more than {LIMITS.nesting_depth} levels deep") from None
        raise error(f"{source}: {where}invalid YAML: {problem[:120]}") from None
    except (RecursionError, ValueError) as exc:  # ValueError: an integer beyond int's digit limit
        raise error(f"{source}: invalid YAML: {quote(str(exc))}") from None
