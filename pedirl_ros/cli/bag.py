"""`pedirl bag info | export | recover | layout`: look into a recording without ROS."""

from __future__ import annotations

import argparse
import contextlib
import csv
import datetime as dt
import json
import sys
from typing import TYPE_CHECKING

from pedirl_ros.analysis.tables import format_table

if TYPE_CHECKING:
    from pedirl_ros.bag.reader import BagInfo


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_command", required=True, metavar="{info,export,recover,layout}")
    p = sub.add_parser("info", help="duration, topics (type, count, rate) and the run's configuration",
                       description="Like `ros2 bag info`: duration, start and end, per topic the type, count "
                                   "and frequency, and the configuration from the metadata record.")
    p.add_argument("bag", help="the recording (.mcap)")
    p.add_argument("--json", action="store_true", help="print machine-readable JSON instead of tables")
    p.set_defaults(_bag=run_info)

    p = sub.add_parser("export", help="one topic's messages as CSV, for spreadsheets",
                       description="Write one topic's messages as CSV rows: log time, topic, then the fields "
                                   "(belief: one column per hypothesis; pose: x, y, z and orientation; JSON "
                                   "strings: one column per key).")
    p.add_argument("bag", help="the recording (.mcap)")
    p.add_argument("--topic", required=True,
                   help="topic name: exact (/show/belief) or its last part (belief: every namespace's)")
    p.add_argument("--csv", required=True, metavar="FILE", help="output CSV file ('-' for stdout)")
    p.set_defaults(_bag=run_export)

    p = sub.add_parser("recover", help="write a complete, indexed copy of a recording whose writer was killed",
                       description="Read BROKEN as far as its data goes and write every readable message, "
                                   "schema, channel and metadata record to FIXED, with summary and indexes.")
    p.add_argument("broken", help="the damaged recording")
    p.add_argument("fixed", help="the file to write")
    p.add_argument("--force", action="store_true", help="overwrite FIXED if it exists")
    p.set_defaults(_bag=run_recover)

    p = sub.add_parser("layout", help="a Foxglove layout for this recording's namespaces and hypotheses",
                       description="Write a Foxglove layout (Layouts -> Import from file) for the recording: per "
                                   "namespace with beliefs a 3D view of its world, a plot of the belief of each "
                                   "hypothesis (named, in belief order) and the estimate; the /diagnostics summary.")
    p.add_argument("bag", help="the recording (.mcap)")
    p.add_argument("-o", "--output", default=None,
                   help="the layout file to write (default: beside the recording, <name>.foxglove.json)")
    p.add_argument("--force", action="store_true", help="overwrite the layout file if it exists")
    p.set_defaults(_bag=run_layout)


def run(args: argparse.Namespace) -> int:
    return args._bag(args)


def _warn(lines) -> None:
    for line in lines:
        print(f"pedirl bag: warning: {line}", file=sys.stderr)


# --------------------------------------------------------------------------- info


def _time(ns: int | None) -> str:
    if ns is None:
        return "-"
    stamp = dt.datetime.fromtimestamp(ns / 1e9, tz=dt.UTC)
    return f"{stamp:%Y-%m-%d %H:%M:%S}.{(ns // 1_000_000) % 1000:03d} UTC ({ns / 1e9:.6f})"


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return f"{n} B"


def format_info(info: BagInfo) -> str:
    """The text `pedirl bag info` prints."""
    from pedirl_ros.bag.contract import flatten_metadata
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


def _show(value: object) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def run_info(args: argparse.Namespace) -> int:
    from pedirl_ros.bag.reader import BagReader
    reader = BagReader(args.bag)
    info = reader.info()
    _warn(info.warnings)
    if args.json:
        out = {
            "path": info.path, "size_bytes": info.size_bytes, "profile": info.profile, "library": info.library,
            "complete": info.complete, "duration_s": info.duration_s, "start_ns": info.start_ns,
            "end_ns": info.end_ns, "message_count": info.message_count,
            "topics": [{"topic": t.topic, "type": t.schema_name, "count": t.count,
                        "frequency_hz": None if t.frequency_hz != t.frequency_hz else t.frequency_hz}
                       for t in info.topics],
            "metadata": {name: data for name, data in info.metadata},
            "warnings": list(info.warnings),
        }
        print(json.dumps(out, indent=2))
    else:
        print(format_info(info))
    return 0


# --------------------------------------------------------------------------- export


def run_export(args: argparse.Namespace) -> int:
    from pedirl_ros.bag.export import export_topic
    from pedirl_ros.bag.reader import BagReader
    from pedirl_ros.core.textfile import atomic_output, check_output_target
    if args.csv != "-":
        check_output_target(args.csv)  # before the work: a bad target fails at once
    reader = BagReader(args.bag)
    export = export_topic(reader, args.topic)
    rows = export.rows
    _warn(reader.warnings)
    if export.undecodable:
        _warn([f"{args.bag}: {export.undecodable} message(s) could not be decoded and are not in the CSV"])
    first = min((r["log_time_ns"] for r in rows), default=0)
    header = ["log_time_ns", "time_s"] + [c for c in export.columns if c != "log_time_ns"]
    out = sys.stdout if args.csv == "-" else None
    with contextlib.nullcontext(out) if out is not None else atomic_output(args.csv, newline="") as handle:
        w = csv.DictWriter(handle, fieldnames=header, restval="", lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow(r | {"time_s": f"{(r['log_time_ns'] - first) / 1e9:.9f}"})
    if out is None:
        print(f"wrote {len(rows)} rows from {', '.join(export.topics)} to {args.csv}", file=sys.stderr)
    return 0


# --------------------------------------------------------------------------- recover


def run_recover(args: argparse.Namespace) -> int:
    from pedirl_ros.bag.recover import recover

    result = recover(args.broken, args.fixed, overwrite=args.force)
    _warn(result.warnings)
    state = "complete already" if result.source_complete else "incomplete"
    print(f"{result.source} ({state}): recovered {result.message_count} messages on {result.channel_count} "
          f"channels and {result.metadata_count} metadata record(s) -> {result.output} (complete, indexed)")
    return 0


# --------------------------------------------------------------------------- layout


def run_layout(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pedirl_ros.analysis.foxglove import write_recording_layout

    output = args.output or str(Path(args.bag).with_suffix(".foxglove.json"))
    conditions, diagnostics, reader = write_recording_layout(args.bag, output, force=args.force)
    _warn(reader.warnings)
    parts = [f"{c.namespace or '/'} ({len(c.hypotheses)} hypotheses: {', '.join(c.hypotheses)})" for c in conditions]
    print(f"wrote {output}: {'; '.join(parts)}" + ("; /diagnostics" if diagnostics else ""))
    print("Foxglove: open the recording, then Layouts -> Import from file -> this file")
    return 0
