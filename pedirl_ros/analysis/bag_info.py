"""What `pedirl bag info` shows of a recording (bag.reader.BagInfo): like `ros2 bag info`, as text or as JSON,
with the run's configuration from its metadata records."""

from __future__ import annotations

import datetime as dt
import json

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.bag.contract import flatten_metadata
from pedirl_ros.bag.reader import BagInfo


def _time(ns: int | None) -> str:
    if ns is None:
        return "-"
    stamp = dt.datetime.fromtimestamp(ns / 1e9, tz=dt.UTC)
    return f"{stamp:%Y-%m-%d %H:%M:%S}.{(ns // 1_000_000) % 1000:03d} UTC ({ns / 1e9:.6f})"


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return f"{n} B"


def _show(value: object) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def info_text(info: BagInfo) -> str:
    """The text `pedirl bag info` prints: file, size, storage, completeness, duration, start and end, per
    topic its type, count and rate, then the configuration (every metadata record, flattened)."""
    state = "yes (summary section and footer)" if info.complete else "NO: the writer did not finish the file"
    lines = [
        f"File:          {info.path}",
        f"Size:          {_size(info.size_bytes)}",
        f"Storage:       mcap, profile {info.profile or '-'}, written by {info.library or '-'}",
        f"Complete:      {state}",
        f"Duration:      {info.duration_s:.3f} s",
        f"Start:         {_time(info.start_ns)}",
        f"End:           {_time(info.end_ns)}",
        f"Messages:      {info.message_count}",
        "",
    ]
    rows = []
    for t in info.topics:
        freq = t.frequency_hz
        rows.append([t.topic, t.schema_name, t.count, "-" if freq != freq else f"{freq:.2f}"])
    lines.append(format_table(["topic", "type", "count", "frequency_hz"], rows) if rows else "(no topics)")
    flat = flatten_metadata(list(info.metadata))
    lines.append("")
    if info.metadata:
        names = ", ".join(sorted({name for name, _ in info.metadata}))
        lines.append(f"Configuration (metadata record{'s' if len(info.metadata) > 1 else ''}: {names}):")
        lines.append(format_table(["key", "value"], [[k, _show(v)] for k, v in sorted(flat.items())]))
    else:
        lines.append("Configuration: no metadata record in the file")
    return "\n".join(lines)


def info_json(info: BagInfo) -> dict[str, object]:
    """`pedirl bag info --json`: the same as plain data (a rate of fewer than two messages is None)."""
    return {
        "path": info.path, "size_bytes": info.size_bytes, "profile": info.profile, "library": info.library,
        "complete": info.complete, "duration_s": info.duration_s, "start_ns": info.start_ns,
        "end_ns": info.end_ns, "message_count": info.message_count,
        "topics": [{"topic": t.topic, "type": t.schema_name, "count": t.count,
                    "frequency_hz": None if t.frequency_hz != t.frequency_hz else t.frequency_hz}
                   for t in info.topics],
        "metadata": {name: data for name, data in info.metadata},
        "warnings": list(info.warnings),
    }
