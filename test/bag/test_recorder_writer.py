"""The MCAP writer (pedirl_ros.bag.writer) without ROS running: format, schemas, chunking, crash safety."""

from __future__ import annotations

import struct
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from support import complete_chunk_messages

from pedirl_ros.bag import schemas
from pedirl_ros.bag.errors import BagError
from pedirl_ros.bag.writer import BagWriter, qos_profiles_yaml


def _string_cdr(text: str) -> bytes:
    """std_msgs/String in CDR (little endian), built by hand: encapsulation, length incl. NUL, bytes, pad."""
    payload = text.encode() + b"\x00"
    body = struct.pack("<I", len(payload)) + payload
    return b"\x00\x01\x00\x00" + body + b"\x00" * (-len(body) % 4)


QOS = qos_profiles_yaml([{"history": "keep_last", "depth": 1, "durability": "transient_local"}])


def test_file_opens_in_rosbags_and_mcap_ros2(tmp_path: Path) -> None:
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    path = tmp_path / "run.mcap"
    with BagWriter(path, "lz4") as bag:
        cid = bag.add_channel("/show/reward", "std_msgs/String", QOS)
        assert bag.add_channel("/show/reward", "std_msgs/msg/String", QOS) == cid
        for i in range(50):
            bag.write(cid, 1_000 + i, _string_cdr(f"hyp{i}"))
        bag.add_metadata("pedirl", {"world": "exp2", "lambda": 2.0})
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        decoded = [m.data for _, _, _, m in reader.iter_decoded_messages()]
        assert decoded == [f"hyp{i}" for i in range(50)]
        summary = reader.get_summary()
        schema = next(iter(summary.schemas.values()))
        assert (schema.name, schema.encoding) == ("std_msgs/msg/String", "ros2msg")
        channel = next(iter(summary.channels.values()))
        assert channel.message_encoding == "cdr"
        assert "transient_local" in channel.metadata["offered_qos_profiles"]
        assert [(m.name, m.metadata) for m in reader.iter_metadata() if m.name != "rosbag2"] == [
            ("pedirl", {"world": "exp2", "lambda": "2.0"})
        ]
    with AnyReader([path]) as reader:
        texts = [reader.deserialize(raw, conn.msgtype).data for conn, _, raw in reader.messages()]
        assert texts == [f"hyp{i}" for i in range(50)]
        (conn,) = reader.connections
        assert conn.ext.offered_qos_profiles[0].depth == 1


def test_complete_definition_lists_each_dependency_once_after_delimiter() -> None:
    """rosbag2's order: per file its dependencies sorted by name as written, depth first, each once."""
    text = schemas.complete_definition("geometry_msgs/msg/PoseArray", installed=False)
    names = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    assert names == ["geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion", "std_msgs/Header",
                     "builtin_interfaces/Time"]
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("MSG: "):
            assert lines[i - 1] == "=" * 80 and lines[i - 2] == ""


@pytest.mark.skipif(any(schemas._installed_text(schemas.normalize_type(t)) is None for t in schemas.NODE_TYPES),
                    reason="no installed ROS 2 message files to compare the snapshot with")
@pytest.mark.parametrize("type_name", schemas.NODE_TYPES)
def test_snapshot_matches_installed_definitions(type_name: str) -> None:
    assert schemas.complete_definition(type_name, installed=False) == schemas.complete_definition(type_name)


def test_unknown_type_and_bad_arguments_give_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(schemas.SchemaError, match="no definition for nope_msgs/msg/Thing"):
        schemas.complete_definition("nope_msgs/Thing")
    with pytest.raises(schemas.SchemaError, match="expected 'pkg/msg/Type'"):
        schemas.normalize_type("String")
    with pytest.raises(schemas.SchemaError, match="expected 'pkg/msg/Type'"):
        schemas.complete_definition("std-msgs/msg/String")
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "a.mcap", "gzip")
    (tmp_path / "b.mcap").write_bytes(b"")
    with pytest.raises(BagError, match="already exists"):
        BagWriter(tmp_path / "b.mcap")
    with BagWriter(tmp_path / "c.mcap") as bag:
        with pytest.raises(BagError, match="absolute"):
            bag.add_channel("pose", "std_msgs/msg/String")
        with pytest.raises(BagError, match="not registered"):
            bag.write(7, 0, b"")


def test_chunks_close_by_time_and_reach_the_file_before_close(tmp_path: Path) -> None:
    path = tmp_path / "live.mcap"
    bag = BagWriter(path, "zstd", chunk_size=10**9, flush_interval_ns=50_000_000)
    cid = bag.add_channel("/pose", "std_msgs/msg/String")
    for i in range(20):
        bag.write(cid, i, _string_cdr("x" * 10))
    time.sleep(0.06)
    assert bag.flush_if_due()
    # Not closed: no summary yet, but everything written so far is in complete chunks on disk.
    assert complete_chunk_messages(path.read_bytes()) == 20
    bag.write(cid, 100, _string_cdr("late"))
    bag.close()
    bag.close()
    with path.open("rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == 21


def test_chunks_close_by_size(tmp_path: Path) -> None:
    path = tmp_path / "size.mcap"
    with BagWriter(path, "none", chunk_size=1_000, flush_interval_ns=10**12) as bag:
        cid = bag.add_channel("/pose", "std_msgs/msg/String")
        for i in range(100):
            bag.write(cid, i, _string_cdr("y" * 60))
        assert bag.chunk_count >= 6
        assert complete_chunk_messages(path.read_bytes()) >= 90
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
        assert summary.statistics.message_count == 100
        assert len(summary.chunk_indexes) == bag.chunk_count


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_fast_message_path_writes_the_same_bytes_as_mcaps_add_message(tmp_path: Path, compression: str) -> None:
    """BagWriter appends messages to the open chunk itself (not through mcap's Writer.add_message); the file
    must be byte-identical to the one add_message makes: two channels, log times out of order, a publish
    time given or not, empty and odd-sized payloads, chunks closed by size and by flush."""
    payloads = [_string_cdr("p" * (i % 37)) for i in range(400)] + [b"", b"\x00\x01\x00\x00\x07"]
    files = []
    for fast in (True, False):
        path = tmp_path / ("fast" if fast else "mcap") / "run.mcap"  # the name is in the rosbag2 record
        path.parent.mkdir()
        with BagWriter(path, compression, chunk_size=4_000, flush_interval_ns=10**12) as bag:
            assert (bag._fast is not None) is True  # the pinned mcap: the fast path is in use
            if not fast:
                bag._fast = None
            a = bag.add_channel("/a", "std_msgs/msg/String", QOS)
            b = bag.add_channel("/b", "std_msgs/msg/String")
            for i, data in enumerate(payloads):
                log = 1_000_000 + (i * 7919) % 1000  # not in order
                bag.write(a if i % 3 else b, log, data, None if i % 2 else log - 5)
                if i == 200:
                    bag.flush()
            bag.add_metadata("pedirl", {"run": "same"})
            chunks = bag.chunk_count
        files.append(path.read_bytes())
        assert chunks >= 5
    assert files[0] == files[1]
    with (tmp_path / "fast" / "run.mcap").open("rb") as f:
        reader = make_reader(f)
        assert [m.data for _, _, m in reader.iter_messages(log_time_order=False)] == payloads
        assert reader.get_summary().statistics.message_count == len(payloads)
