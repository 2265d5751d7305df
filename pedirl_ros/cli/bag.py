"""`pedirl bag info | export | recover | layout`: look into a recording without ROS."""

from __future__ import annotations

import argparse
import contextlib
import json
import sys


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


def run_info(args: argparse.Namespace) -> int:
    from pedirl_ros.analysis.bag_info import info_json, info_text
    from pedirl_ros.bag.reader import BagReader

    info = BagReader(args.bag).info()
    _warn(info.warnings)
    print(json.dumps(info_json(info), indent=2) if args.json else info_text(info))
    return 0


# --------------------------------------------------------------------------- export


def run_export(args: argparse.Namespace) -> int:
    from pedirl_ros.bag.export import export_topic, write_csv
    from pedirl_ros.bag.reader import BagReader
    from pedirl_ros.core.textfile import atomic_output, check_output_target
    if args.csv != "-":
        check_output_target(args.csv)  # before the work: a bad target fails at once
    reader = BagReader(args.bag)
    export = export_topic(reader, args.topic)
    _warn(reader.warnings)
    if export.undecodable:
        _warn([f"{args.bag}: {export.undecodable} message(s) could not be decoded and are not in the CSV"])
    out = sys.stdout if args.csv == "-" else None
    with contextlib.nullcontext(out) if out is not None else atomic_output(args.csv, newline="") as handle:
        write_csv(export, handle)
    if out is None:
        print(f"wrote {len(export.rows)} rows from {', '.join(export.topics)} to {args.csv}", file=sys.stderr)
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
