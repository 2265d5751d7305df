"""Hostile and damaged recordings, and outputs that cannot be written: chunk bombs, CRC-0 chunks with short
or garbage records, channels only inside chunks, `bag recover` that must never eat its input, disk full,
unwritable targets and too-long names. Every case: the right result, or one line and exit 2; never a
traceback, never a truncated or temporary file left behind, bounded memory."""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from support import bag_attacks

from pedirl_ros.bag.reader import BagReader
from pedirl_ros.bag.synthetic import write_synthetic
from pedirl_ros.core.world import load_world

CORPUS = Path(__file__).parents[1] / "data" / "bags_bad"
KILLED = Path(__file__).parents[1] / "data" / "bags" / "killed.mcap"
GIB = 1 << 30


def pedirl(*argv: str, fsize: int | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    """The real command in its own process; fsize: a file-size limit (writes beyond fail like a full disk)."""
    def limit() -> None:
        if fsize is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    return subprocess.run([sys.executable, "-m", "pedirl_ros.cli.main", *argv], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit)


def one_line_exit_2(result: subprocess.CompletedProcess, expect: str = "") -> None:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert expect in lines[0], lines[0]
    assert len(lines[0]) < 800


def children_peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024


def test_corpus_is_the_generator_output() -> None:
    for name, make in bag_attacks.CORPUS.items():
        assert (CORPUS / name).read_bytes() == make(), f"{name}: rerun python test/support/bag_attacks.py"


@pytest.mark.parametrize(("name", "warning"), [
    ("chunk_short_message.mcap", "a message record of 5 bytes (at least 22)"),
    ("chunk_garbage_channel.mcap", "a channel record that does not parse"),
    ("chunk_channel_not_utf8.mcap", "a channel record that does not parse"),
    ("chunk_zero_bytes.mcap", "a record with opcode 0x00, which a chunk cannot hold"),
])
def test_crc0_chunks_with_bad_records(name: str, warning: str, tmp_path: Path) -> None:
    path = CORPUS / name
    reader = BagReader(path)
    messages = list(reader.messages())
    assert len(messages) == 1 and messages[0].topic == "/show/episode"  # the good record before the bad one
    assert any(warning in w for w in reader.warnings), reader.warnings
    info = pedirl("bag", "info", str(path))
    assert info.returncode == 0 and "Traceback" not in info.stderr and warning in info.stderr
    assert "Messages:      1" in info.stdout
    export = pedirl("bag", "export", str(path), "--topic", "episode", "--csv", str(tmp_path / "e.csv"))
    assert export.returncode == 0 and "Traceback" not in export.stderr
    assert (tmp_path / "e.csv").read_text().count("\n") == 2  # header and the one good message
    recovered = pedirl("bag", "recover", str(path), str(tmp_path / "fixed.mcap"))
    assert recovered.returncode == 0 and "recovered 1 messages" in recovered.stdout
    assert BagReader(tmp_path / "fixed.mcap").complete
    analyze = pedirl("analyze", str(path), "-o", str(tmp_path / "out"), "--no-figures")
    assert "Traceback" not in analyze.stderr and analyze.returncode in (0, 2)


def test_export_finds_channels_inside_chunks(tmp_path: Path) -> None:
    path = CORPUS / "channels_only_in_chunk.mcap"
    out = tmp_path / "belief.csv"
    result = pedirl("bag", "export", str(path), "--topic", "belief", "--csv", str(out))
    assert result.returncode == 0, result.stderr
    assert "/show/belief" in out.read_text()
    # a real killed recording (the writer's channels follow their first chunks)
    result = pedirl("bag", "export", str(KILLED), "--topic", "belief", "--csv", str(out))
    info = BagReader(KILLED).info()
    n_belief = sum(t.count for t in info.topics if t.topic.endswith("/belief"))
    assert result.returncode == 0 and n_belief > 0 and f"wrote {n_belief} rows" in result.stderr


@pytest.mark.parametrize("kind", ["zstd_truthful", "zstd_lying", "lz4_lying"])
def test_chunk_bombs(kind: str, tmp_path: Path) -> None:
    """A zstd chunk of 3 GiB of zeros in ~100 KB (claiming its size, or claiming 1 KB), an lz4 one of 80 MiB
    claiming 1 KB: decompressed at most up to the limit, skipped with a warning, memory bounded."""
    path = tmp_path / f"{kind}.mcap"
    if kind == "lz4_lying":
        path.write_bytes(bag_attacks.lz4_bomb(80 << 20))
    else:
        path.write_bytes(bag_attacks.zstd_bomb(3 * GIB, truthful=kind == "zstd_truthful"))
    assert path.stat().st_size < 5 << 20
    expect = "claims 3,221,225,472 bytes uncompressed" if kind == "zstd_truthful" else "decompresses to more than"
    for argv in (["bag", "info", str(path)], ["bag", "recover", str(path), str(tmp_path / "fixed.mcap")],
                 ["analyze", str(path), "-o", str(tmp_path / "out"), "--no-figures"]):
        result = pedirl(*argv)
        assert "Traceback" not in result.stderr and expect in result.stderr, (argv, result.stderr)
    assert children_peak_mib() < 1024


def _killed_recording(folder: Path) -> Path:
    partial = folder / "run.mcap.partial"
    write_synthetic(partial, load_world("exp2"), 6, np.random.default_rng(3), chunk_size=1500, close=False)
    return partial


def test_recover_never_writes_to_or_over_its_input(tmp_path: Path) -> None:
    partial = _killed_recording(tmp_path)
    before = partial.read_bytes()
    n = sum(1 for _ in BagReader(partial).messages())
    # the case: X.mcap.partial -> X.mcap used to write its temporary file over the input
    result = pedirl("bag", "recover", str(partial), str(tmp_path / "run.mcap"))
    assert result.returncode == 0 and f"recovered {n} messages" in result.stdout
    assert partial.read_bytes() == before
    assert sum(1 for _ in BagReader(tmp_path / "run.mcap").messages()) == n
    link = tmp_path / "link.mcap"
    link.symlink_to(partial)
    hard = tmp_path / "hard.mcap"
    os.link(partial, hard)
    for target in (partial, link, hard, tmp_path / "." / partial.name):
        one_line_exit_2(pedirl("bag", "recover", str(partial), str(target), "--force"),
                        "must be a different file from the input")
    assert partial.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hard.mcap", "link.mcap", "run.mcap", "run.mcap.partial"]


def test_recover_refuses_non_regular_targets_even_with_force(tmp_path: Path) -> None:
    partial = _killed_recording(tmp_path)
    fifo = tmp_path / "fifo.mcap"
    os.mkfifo(fifo)
    folder = tmp_path / "folder.mcap"
    folder.mkdir()
    afile = tmp_path / "afile"
    afile.write_text("x")
    one_line_exit_2(pedirl("bag", "recover", str(partial), str(fifo), "--force"), "not a regular file (a FIFO)")
    one_line_exit_2(pedirl("bag", "recover", str(partial), str(folder), "--force"), "is a directory")
    one_line_exit_2(pedirl("bag", "recover", str(partial), str(afile / "x.mcap")), "afile is not a folder")
    one_line_exit_2(pedirl("bag", "recover", str(partial), str(tmp_path / "nope" / "x.mcap")), "no folder")
    assert fifo.exists() and not fifo.is_file() and folder.is_dir() and afile.read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "fifo.mcap", "folder.mcap", "run.mcap.partial"]


@pytest.mark.parametrize("command", ["recover", "export", "analyze", "metrics"])
def test_disk_full_leaves_nothing(command: str, tmp_path: Path) -> None:
    """Writes beyond a file-size limit fail as on a full disk: one line, exit 2, no truncated file, no
    temporary file."""
    src = tmp_path / "in"
    src.mkdir()
    partial = _killed_recording(src)
    out = tmp_path / "out"
    out.mkdir()
    demos = Path(__file__).parents[1] / "data" / "demos" / "goal_included.jsonl"
    argv = {
        "recover": ["bag", "recover", str(partial), str(out / "fixed.mcap")],
        "export": ["bag", "export", str(partial), "--topic", "pose", "--csv", str(out / "pose.csv")],
        "analyze": ["analyze", str(partial), "-o", str(out), "--no-figures"],
        "metrics": ["metrics", str(demos), "--csv", str(out / "m.csv")],
    }[command]
    result = pedirl(*argv, fsize=100)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert "cannot write: File too large" in last, result.stderr
    assert [p.name for p in out.iterdir()] == [], "no truncated or temporary file"


def test_too_long_names_and_folders_that_are_files(tmp_path: Path) -> None:
    partial = _killed_recording(tmp_path)
    long = tmp_path / ("x" * 300 + ".csv")
    one_line_exit_2(pedirl("bag", "export", str(partial), "--topic", "pose", "--csv", str(long)),
                    "file name too long")
    afile = tmp_path / "afile"
    afile.write_text("x")
    one_line_exit_2(pedirl("bag", "export", str(partial), "--topic", "pose", "--csv", str(afile / "x.csv")),
                    "is not a folder")
    one_line_exit_2(pedirl("sample", "--out", str(afile / "x.jsonl")), "is not a folder")
    one_line_exit_2(pedirl("analyze", str(partial), "-o", str(afile / "out")), "is not a folder")
    one_line_exit_2(pedirl("reproduce", "exp1", "-o", str(afile / "out")), "is not a folder")


def test_analyze_a_recording_with_a_250_character_namespace(tmp_path: Path) -> None:
    ns = "n" * 250
    path = tmp_path / "long.mcap"
    write_synthetic(path, load_world("exp2"), 2, np.random.default_rng(4), conditions=[(ns, "showing")])
    result = pedirl("analyze", str(path), "-o", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    figures = list((tmp_path / "out" / "figures").iterdir())
    assert len(figures) == 2 and all(len(f.name) < 200 for f in figures)


def test_deep_json_inside_a_recording(tmp_path: Path) -> None:
    """100,000-deep JSON recorded on `episode` and `hypotheses`: skipped with a note, never a RecursionError."""
    deep = "[" * 100_000 + "]" * 100_000
    top = (bag_attacks.schema_record() + bag_attacks.channel_record(1, "/show/episode")
           + bag_attacks.channel_record(2, "/show/hypotheses"))
    records = (bag_attacks.message_record(2, 10, '{"hypotheses": ' + deep + "}")
               + bag_attacks.message_record(1, 20, deep) + bag_attacks.message_record(1, 30, '{"event": ' + deep + "}"))
    path = tmp_path / "deep.mcap"
    path.write_bytes(bag_attacks.mcap_file(bag_attacks.chunk_record(records), top=top))
    for argv in (["bag", "export", str(path), "--topic", "episode", "--csv", str(tmp_path / "e.csv")],
                 ["bag", "export", str(path), "--topic", "hypotheses", "--csv", str(tmp_path / "h.csv")],
                 ["analyze", str(path), "-o", str(tmp_path / "out"), "--no-figures", "--world", "exp2"]):
        result = pedirl(*argv)
        assert result.returncode == 0 and "Traceback" not in result.stderr, (argv, result.stderr[-2000:])
    assert (tmp_path / "e.csv").read_text().count("\n") == 3
