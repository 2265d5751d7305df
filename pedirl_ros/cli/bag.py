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
from pedirl_ros.bag.errors import BagError

if TYPE_CHECKING:
    from pedirl_ros.bag.reader import BagInfo, RawMessage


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


def _matches(topic: str, wanted: str) -> bool:
    from pedirl_ros.bag.contract import split_topic
    return topic == wanted or topic.strip("/") == wanted.strip("/") or split_topic(topic)[1] == wanted.strip("/")


def _generic_fields(value: object, prefix: str, out: dict[str, object]) -> None:
    """Flatten a decoded message (mcap_ros2 dynamic object) into dotted columns; lists become JSON."""
    slots = getattr(value, "__slots__", None)
    if slots:
        for name in slots:
            _generic_fields(getattr(value, name), f"{prefix}.{name}" if prefix else name, out)
    elif isinstance(value, (list, tuple)):
        out[prefix] = json.dumps([_plain(v) for v in value])
    elif isinstance(value, bytes):
        out[prefix] = value.hex()
    else:
        out[prefix] = value


def _plain(value: object) -> object:
    slots = getattr(value, "__slots__", None)
    if slots:
        return {name: _plain(getattr(value, name)) for name in slots}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (bytes, bytearray)):
        return value.hex()
    return value


def _row(m: RawMessage, hypotheses: dict[str, list[str]], decoders: dict) -> dict[str, object]:
    from pedirl_ros.bag import cdr
    from pedirl_ros.bag.contract import normalize_type, split_topic
    from pedirl_ros.core.safeload import try_json
    cond, leaf = split_topic(m.topic)
    ty = normalize_type(m.channel.schema_name)
    row: dict[str, object] = {"log_time_ns": m.log_time, "topic": m.topic}
    if ty == "std_msgs/msg/Float64MultiArray":
        arr = cdr.decode_float64_multiarray(m.data)
        names = hypotheses.get(cond) if leaf == "belief" else None
        if names is not None and len(names) == len(arr.data):
            row.update({f"p_{n}": v for n, v in zip(names, arr.data, strict=True)})
        else:
            row.update({f"data_{i}": v for i, v in enumerate(arr.data)})
        if arr.dims:
            row["label"] = arr.dims[0][0]
    elif ty == "geometry_msgs/msg/PoseStamped":
        p = cdr.decode_pose_stamped(m.data)
        row.update(p._asdict())
    elif ty == "std_msgs/msg/String":
        text = cdr.decode_string(m.data)
        payload, _problem = try_json(text)
        if isinstance(payload, dict):
            row.update({k: v if isinstance(v, (str, int, float, bool)) or v is None else json.dumps(v)
                        for k, v in payload.items()})
        else:
            row["data"] = text
    else:
        decoder = decoders.get(m.channel.id)
        if decoder is None:
            decoder = _generic_decoder(m, decoders["_schemas"])
            decoders[m.channel.id] = decoder
        _generic_fields(decoder(m.data), "", row)
    return row


def _generic_decoder(m: RawMessage, schemas: dict):
    """mcap_ros2's dynamic decoder for a channel's schema (any ros2msg type)."""
    from mcap_ros2.decoder import DecoderFactory, McapROS2DecodeError

    if m.channel.message_encoding != "cdr":
        raise BagError(f"topic {m.topic}: message encoding {m.channel.message_encoding!r} is not cdr")
    schema = schemas.get(m.channel.schema_id)
    if schema is None:
        raise BagError(f"topic {m.topic}: no schema in the file, cannot decode")
    try:
        decoder = DecoderFactory().decoder_for("cdr", schema)
    except (McapROS2DecodeError, ValueError) as exc:
        raise BagError(f"topic {m.topic}: schema {schema.name!r} cannot be parsed ({exc})") from None
    if decoder is None:
        raise BagError(f"topic {m.topic}: schema encoding {schema.encoding!r} is not ros2msg")

    def decode(data: bytes):
        try:
            return decoder(data)
        except Exception as exc:  # the dynamic decoder raises assorted errors on bad bytes
            raise BagError(f"topic {m.topic}: message cannot be decoded ({exc})") from None

    return decode


def run_export(args: argparse.Namespace) -> int:
    from pedirl_ros.bag import cdr
    from pedirl_ros.bag.contract import CONTRACT_TYPES, normalize_type, split_topic
    from pedirl_ros.bag.reader import BagReader
    from pedirl_ros.core.safeload import try_json
    from pedirl_ros.core.textfile import atomic_output, check_output_target
    if args.csv != "-":
        check_output_target(args.csv)  # before the work: a bad target fails at once
    reader = BagReader(args.bag)
    reader.find_channels()  # a killed recording has its channels inside chunks only
    topics = sorted({c.topic for c in reader.channels.values() if _matches(c.topic, args.topic)})
    if not topics:
        known = ", ".join(sorted({c.topic for c in reader.channels.values()})) or "none"
        raise BagError(f"{args.bag}: no topic {args.topic!r} in the recording; topics: {known}")
    hypotheses: dict[str, list[str]] = {}
    if split_topic(args.topic)[1] == "belief" or any(split_topic(t)[1] == "belief" for t in topics):
        for m in reader.messages(topics=["hypotheses"]):
            if normalize_type(m.channel.schema_name) != CONTRACT_TYPES["hypotheses"]:
                continue
            try:
                payload, _problem = try_json(cdr.decode_string(m.data))
                names = payload.get("hypotheses") or payload.get("names")
                if isinstance(names, list):
                    hypotheses[split_topic(m.topic)[0]] = [str(n) for n in names]
            except (AttributeError, BagError):
                continue
    decoders: dict = {"_schemas": reader.schemas}
    rows: list[dict[str, object]] = []
    columns: dict[str, None] = {}
    bad = 0
    wanted = set(topics)
    for m in reader.messages(topics=topics):
        if m.topic not in wanted:
            continue
        try:
            row = _row(m, hypotheses, decoders)
        except BagError:
            bad += 1
            continue
        rows.append(row)
        columns.update(dict.fromkeys(row))
    _warn(reader.warnings)
    if bad:
        _warn([f"{args.bag}: {bad} message(s) could not be decoded and are not in the CSV"])
    first = min((r["log_time_ns"] for r in rows), default=0)
    header = ["log_time_ns", "time_s"] + [c for c in columns if c != "log_time_ns"]
    out = sys.stdout if args.csv == "-" else None
    with contextlib.nullcontext(out) if out is not None else atomic_output(args.csv, newline="") as handle:
        w = csv.DictWriter(handle, fieldnames=header, restval="", lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow(r | {"time_s": f"{(r['log_time_ns'] - first) / 1e9:.9f}"})
    if out is None:
        print(f"wrote {len(rows)} rows from {', '.join(topics)} to {args.csv}", file=sys.stderr)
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
