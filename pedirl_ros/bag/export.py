"""One topic of a recording as table rows (`pedirl bag export`): the contract's messages decoded by hand,
belief columns named by the recorded hypotheses, any other ros2msg type by mcap_ros2's dynamic decoder."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from typing import TextIO

from pedirl_ros.bag import cdr
from pedirl_ros.bag.contract import CONTRACT_TYPES, split_topic
from pedirl_ros.bag.errors import BagError
from pedirl_ros.bag.reader import BagReader, RawMessage
from pedirl_ros.bag.schemas import normalize_type
from pedirl_ros.core.safeload import try_json


@dataclass
class Export:
    """The exported rows (log_time_ns, topic, then the fields), every column in order of first appearance,
    the topics exported and how many messages could not be decoded."""

    topics: list[str]
    rows: list[dict[str, object]]
    columns: list[str]
    undecodable: int


def export_topic(reader: BagReader, wanted: str) -> Export:
    """The messages of topic `wanted`: an exact name (/show/belief) or its last part (belief: every
    namespace's). BagError when the recording has no such topic."""
    reader.find_channels()  # a killed recording has its channels inside chunks only
    topics = sorted({c.topic for c in reader.channels.values() if _matches(c.topic, wanted)})
    if not topics:
        known = ", ".join(sorted({c.topic for c in reader.channels.values()})) or "none"
        raise BagError(f"{reader.name}: no topic {wanted!r} in the recording; topics: {known}")
    hypotheses: dict[str, list[str]] = {}
    if split_topic(wanted)[1] == "belief" or any(split_topic(t)[1] == "belief" for t in topics):
        for m in reader.messages(topics=["hypotheses"]):
            if normalize_type(m.channel.schema_name, strict=False) != CONTRACT_TYPES["hypotheses"]:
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
    chosen = set(topics)
    for m in reader.messages(topics=topics):
        if m.topic not in chosen:
            continue
        try:
            row = _row(m, hypotheses, decoders)
        except BagError:
            bad += 1
            continue
        rows.append(row)
        columns.update(dict.fromkeys(row))
    return Export(topics, rows, list(columns), bad)


def write_csv(export: Export, handle: TextIO) -> None:
    """The rows as CSV: log_time_ns, time_s (seconds since the first row), then the columns."""
    first = min((r["log_time_ns"] for r in export.rows), default=0)
    header = ["log_time_ns", "time_s"] + [c for c in export.columns if c != "log_time_ns"]
    w = csv.DictWriter(handle, fieldnames=header, restval="", lineterminator="\n")
    w.writeheader()
    for r in export.rows:
        w.writerow(r | {"time_s": f"{(r['log_time_ns'] - first) / 1e9:.9f}"})


def _matches(topic: str, wanted: str) -> bool:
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
    cond, leaf = split_topic(m.topic)
    ty = normalize_type(m.channel.schema_name, strict=False)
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
