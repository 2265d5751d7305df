"""The MCAP reader: complete files, files of killed writers (no summary, cut mid-record, SIGKILL), corrupt
chunks, files that are not MCAP; and `recover`. The mcap package's own readers are the reference."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk

from pedirl_ros.bag.errors import BagError
from pedirl_ros.bag.reader import BagReader
from pedirl_ros.bag.recover import recover
from pedirl_ros.bag.synthetic import write_synthetic

DATA = Path(__file__).parents[1] / "data" / "bags"


def _reference_messages(path: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, data) of every message, by mcap's indexed reader, in log-time order."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        return [(ch.topic, m.log_time, m.data) for _s, ch, m in reader.iter_messages(log_time_order=True)]


def _ours(path: Path) -> list[tuple[str, int, bytes]]:
    return [(m.topic, m.log_time, m.data) for m in BagReader(path).messages()]


def test_complete_file_reads_like_mcap(tmp_path: Path, exp2) -> None:
    path = tmp_path / "run.mcap"
    write_synthetic(path, exp2, 12, np.random.default_rng(0), chunk_size=2048)
    reader = BagReader(path)
    assert reader.complete and reader.warnings == []
    ours = _ours(path)
    assert sorted(ours) == sorted(_reference_messages(path))
    assert [t for _topic, t, _d in ours] == sorted(t for _topic, t, _d in ours)
    info = reader.info()
    with open(path, "rb") as f:
        stats = make_reader(f).get_summary().statistics
    assert info.message_count == stats.message_count
    by_topic = {t.topic: t.count for t in info.topics}
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    for cid, n in stats.channel_message_counts.items():
        assert by_topic[summary.channels[cid].topic] == n
    assert info.start_ns == stats.message_start_time and info.end_ns == stats.message_end_time
    assert dict(info.metadata)["pedirl"]["world"] == "exp2"


def test_topic_filter_matches_every_namespace(tmp_path: Path, exp2) -> None:
    path = tmp_path / "run.mcap"
    write_synthetic(path, exp2, 6, np.random.default_rng(1))
    topics = {m.topic for m in BagReader(path).messages(topics=["belief"])}
    assert topics == {"/show/belief", "/do/belief"}
    assert {m.topic for m in BagReader(path).messages(topics=["/show/pose"])} == {"/show/pose"}


def test_writer_that_never_finished(tmp_path: Path, exp2) -> None:
    complete, killed = tmp_path / "complete.mcap", tmp_path / "killed.mcap"
    write_synthetic(complete, exp2, 10, np.random.default_rng(2), chunk_size=4096)
    write_synthetic(killed, exp2, 10, np.random.default_rng(2), chunk_size=4096, close=False)
    reader = BagReader(killed)
    assert not reader.complete
    assert len(reader.warnings) == 1 and "no summary section or footer" in reader.warnings[0]
    # Every message is in a flushed chunk: nothing is lost, only the index.
    assert _ours(killed) == _ours(complete)
    # The `rosbag2` record is written when the writer closes (as rosbag2 does): only the finished file has it.
    assert reader.metadata == [m for m in BagReader(complete).metadata if m[0] != "rosbag2"]


def _top_records(data: bytes) -> list[tuple[int, int, int]]:
    """(opcode, start, end) of each top-level record of an MCAP file's bytes (cut-off last one included)."""
    out, offset = [], 8
    while offset + 9 <= len(data):
        opcode, length = data[offset], int.from_bytes(data[offset + 1 : offset + 9], "little")
        out.append((opcode, offset, offset + 9 + length))
        offset += 9 + length
    return out


def _chunk_log_times(data: bytes, start: int, end: int) -> list[int]:
    """Log times of the messages of one chunk, by the mcap package's own chunk parser."""
    chunk = Chunk.read(ReadDataStream(io.BytesIO(data[start + 9 : end])))
    return [r.log_time for r in breakup_chunk(chunk) if isinstance(r, Message)]


@pytest.mark.parametrize("fraction", [0.3, 0.55, 0.8, 0.97])
def test_file_cut_inside_a_record(tmp_path: Path, exp2, fraction: float) -> None:
    """A writer killed while writing: the file ends mid-record. Every complete chunk is read."""
    source = tmp_path / "source.mcap"
    write_synthetic(source, exp2, 16, np.random.default_rng(3), chunk_size=3000, close=False)
    data = source.read_bytes()
    cut = int(len(data) * fraction)
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(data[:cut])
    expected = [t for opcode, start, end in _top_records(data) if opcode == 0x06 and end <= cut
                for t in _chunk_log_times(data, start, end)]
    reader = BagReader(broken)
    got = [m.log_time for m in reader.messages()]
    assert any("ends inside a record" in w for w in reader.warnings), reader.warnings
    assert len(expected) > 0 and got == expected


def test_corrupt_chunk_is_skipped_with_a_warning(tmp_path: Path, exp2) -> None:
    path = tmp_path / "run.mcap"
    write_synthetic(path, exp2, 10, np.random.default_rng(4), chunk_size=3000)
    data = bytearray(path.read_bytes())
    chunks = [(start, end) for opcode, start, end in _top_records(bytes(data)) if opcode == 0x06]
    start, end = chunks[1]
    lost = _chunk_log_times(bytes(data), start, end)
    data[end - 20] ^= 0xFF  # inside the second chunk's compressed data
    broken = tmp_path / "corrupt.mcap"
    broken.write_bytes(bytes(data))
    reader = BagReader(broken)
    got = [m.log_time for m in reader.messages()]
    assert any(f"chunk at byte {start}" in w and "skipped" in w for w in reader.warnings), reader.warnings
    full = [m.log_time for m in BagReader(path).messages()]
    assert sorted(got + lost) == sorted(full)


@pytest.mark.parametrize("name, content, words", [
    ("empty.mcap", b"", "empty file"),
    ("text.mcap", b"this is not a recording\n" * 10, "not an MCAP file"),
    ("short.mcap", b"\x89MC", "not an MCAP file"),
    ("png.mcap", b"\x89PNG\r\n\x1a\n" + bytes(100), "not an MCAP file"),
])
def test_not_mcap(tmp_path: Path, name: str, content: bytes, words: str) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(BagError, match=words) as err:
        BagReader(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_missing_file_and_folder(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="no such file"):
        BagReader(tmp_path / "nope.mcap")
    with pytest.raises(BagError, match="folder"):
        BagReader(tmp_path)


def test_magic_only_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "magic.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(BagError, match="no header record"):
        BagReader(path)


def test_committed_fixtures() -> None:
    """The small files under test/data/bags stay readable (format stability) and bad ones stay refused."""
    killed = BagReader(DATA / "killed.mcap")
    assert not killed.complete and killed.warnings
    assert len(list(killed.messages())) > 0
    for bad in ("empty.mcap", "not_mcap.mcap"):
        with pytest.raises(BagError):
            BagReader(DATA / bad)


# --------------------------------------------------------------------------- recover


def test_recover_writes_a_complete_indexed_copy(tmp_path: Path, exp2) -> None:
    complete = tmp_path / "complete.mcap"
    write_synthetic(complete, exp2, 14, np.random.default_rng(5), chunk_size=3000, close=False)
    data = complete.read_bytes()
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(data[: int(len(data) * 0.7)])
    readable = _ours(broken)
    fixed = tmp_path / "fixed.mcap"
    result = recover(broken, fixed)
    assert not result.source_complete and result.message_count == len(readable)
    # The copy is complete: mcap's indexed reader reads it through its summary, same messages.
    with open(fixed, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == len(readable)
        assert len(summary.chunk_indexes) > 0
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = summary.schemas
    assert sorted(_reference_messages(fixed)) == sorted(readable)
    src = BagReader(broken)
    for ch in src.channels.values():
        assert channels[ch.topic].metadata == ch.metadata  # offered_qos_profiles kept
        assert schemas[channels[ch.topic].schema_id].data == src.schemas[ch.schema_id].data
    fixed_reader = BagReader(fixed)
    assert fixed_reader.complete and fixed_reader.warnings == []
    assert fixed_reader.metadata == src.metadata
    assert fixed_reader.header.profile == "ros2"


def test_recover_refuses_to_overwrite(tmp_path: Path, exp2) -> None:
    src = tmp_path / "a.mcap"
    write_synthetic(src, exp2, 2, np.random.default_rng(6))
    out = tmp_path / "b.mcap"
    out.write_bytes(b"keep me")
    with pytest.raises(BagError, match="already exists"):
        recover(src, out)
    assert out.read_bytes() == b"keep me"
    with pytest.raises(BagError, match="different file"):
        recover(src, src, overwrite=True)
    recover(src, out, overwrite=True)
    assert BagReader(out).complete


_KILLED_WRITER = textwrap.dedent("""
    import sys, time
    from pedirl_ros.bag import cdr
    from pedirl_ros.bag.writer import BagWriter
    w = BagWriter(sys.argv[1], flush_interval_ns=100_000_000)
    w.add_metadata("pedirl", {"world": "exp2"})
    ch = w.add_channel("/show/reward", "std_msgs/msg/String")
    i = 0
    print("ready", flush=True)
    while True:
        w.write(ch, time.time_ns(), cdr.encode_string(str(i)))
        i += 1
        w.flush_if_due()
        time.sleep(0.001)
""")


def test_sigkilled_writer_is_read_and_recovered(tmp_path: Path) -> None:
    """A real writer process killed with SIGKILL: every message older than 1 s before the kill is read
    back, in order and without gaps, and `recover` makes a complete file of it."""
    path = tmp_path / "killed.mcap"
    script = tmp_path / "writer.py"
    script.write_text(_KILLED_WRITER)
    proc = subprocess.Popen([sys.executable, str(script), str(path)], stdout=subprocess.PIPE,
                            env=os.environ | {"PYTHONUNBUFFERED": "1"})
    try:
        assert proc.stdout.readline().strip() == b"ready"
        time.sleep(2.0)
        killed_at = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    reader = BagReader(path)
    assert not reader.complete and reader.warnings
    values = [int(m.data[8:-1].decode()) for m in reader.messages()]
    times = [m.log_time for m in reader.messages()]
    assert values == list(range(len(values)))  # no gap, in order
    assert times[-1] >= killed_at - 1_000_000_000  # nothing older than 1 s is lost
    fixed = tmp_path / "fixed.mcap"
    assert recover(path, fixed).message_count == len(values)
    with open(fixed, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == len(values)


def test_messages_come_in_log_time_order_across_chunks(tmp_path: Path) -> None:
    """A recorder writes in the order its callbacks run; receive times of two topics can interleave
    across a chunk boundary. The reader still yields log-time order."""
    from pedirl_ros.bag import cdr
    from pedirl_ros.bag.writer import BagWriter

    path = tmp_path / "overlap.mcap"
    with BagWriter(path) as w:
        a = w.add_channel("/show/pose", "geometry_msgs/msg/PoseStamped")
        b = w.add_channel("/show/episode", "std_msgs/msg/String")
        w.write(a, 10, cdr.encode_pose_stamped(10, "map", 0.5, 0.5))
        w.write(a, 30, cdr.encode_pose_stamped(30, "map", 1.5, 0.5))
        w.flush()
        w.write(b, 20, cdr.encode_string("late in the file, early in time"))
        w.write(a, 40, cdr.encode_pose_stamped(40, "map", 2.5, 0.5))
        w.flush()
        w.write(a, 50, cdr.encode_pose_stamped(50, "map", 3.5, 0.5))
    assert [m.log_time for m in BagReader(path).messages()] == [10, 20, 30, 40, 50]
    assert [m.log_time for m in BagReader(path).messages(topics=["pose"])] == [10, 30, 40, 50]
