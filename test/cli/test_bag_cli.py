"""`pedirl bag info | export | recover` from the command line."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from pedirl_ros.bag import cdr
from pedirl_ros.bag.reader import BagReader
from pedirl_ros.bag.synthetic import write_synthetic
from pedirl_ros.cli.main import main
from pedirl_ros.core.world import load_world


@pytest.fixture
def run_bag(tmp_path: Path) -> Path:
    path = tmp_path / "run.mcap"
    write_synthetic(path, load_world("exp2"), 6, np.random.default_rng(21), chunk_size=2000)
    return path


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_info_lists_topics_counts_and_configuration(run_bag: Path, capsys) -> None:
    code, out, err = _run(capsys, "bag", "info", str(run_bag))
    assert code == 0 and err == ""
    with open(run_bag, "rb") as f:
        summary = make_reader(f).get_summary()
    counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
    lines = out.splitlines()
    for topic, n in counts.items():
        row = next(line.split() for line in lines if line.startswith(topic + " "))
        assert row[1] == summary.schemas[next(c.schema_id for c in summary.channels.values()
                                              if c.topic == topic)].name
        assert int(row[2]) == n
    assert f"Messages:      {summary.statistics.message_count}" in out
    duration = (summary.statistics.message_end_time - summary.statistics.message_start_time) / 1e9
    assert f"Duration:      {duration:.3f} s" in out
    assert "Complete:      yes" in out
    assert any(line.split()[:2] == ["world", "exp2"] for line in lines)  # the metadata record
    code, out, _ = _run(capsys, "bag", "info", str(run_bag), "--json")
    data = json.loads(out)
    assert data["message_count"] == summary.statistics.message_count and data["metadata"]["pedirl"]["world"] == "exp2"
    rates = {t["topic"]: t["frequency_hz"] for t in data["topics"]}
    pose_times = [m.log_time for m in BagReader(run_bag).messages(topics=["/show/pose"])]
    assert rates["/show/pose"] == pytest.approx((len(pose_times) - 1) / ((pose_times[-1] - pose_times[0]) / 1e9))


def test_info_on_a_killed_recording_warns(tmp_path: Path, capsys) -> None:
    path = tmp_path / "killed.mcap"
    write_synthetic(path, load_world("exp2"), 4, np.random.default_rng(22), close=False)
    code, out, err = _run(capsys, "bag", "info", str(path))
    assert code == 0
    assert "Complete:      NO" in out
    assert err.startswith("pedirl bag: warning: ") and "no summary section or footer" in err


@pytest.mark.parametrize("content", [b"", b"\x00\x01 not an mcap"])
def test_bad_file_is_one_line_exit_2(tmp_path: Path, capsys, content: bytes) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    for argv in (["bag", "info", str(bad)], ["bag", "export", str(bad), "--topic", "belief", "--csv", "-"],
                 ["bag", "recover", str(bad), str(tmp_path / "fixed.mcap")]):
        code, out, err = _run(capsys, *argv)
        assert code == 2 and out == ""
        assert len(err.strip().splitlines()) == 1 and str(bad) in err and "Traceback" not in err
    assert not (tmp_path / "fixed.mcap").exists()


def test_export_belief_one_column_per_hypothesis(run_bag: Path, tmp_path: Path, capsys) -> None:
    world = load_world("exp2")
    target = tmp_path / "belief.csv"
    code, _, err = _run(capsys, "bag", "export", str(run_bag), "--topic", "belief", "--csv", str(target))
    assert code == 0 and "wrote" in err
    with open(target, newline="") as f:
        rows = list(csv.DictReader(f))
    expected = [(m.topic, m.log_time, cdr.decode_float64_multiarray(m.data).data)
                for m in BagReader(run_bag).messages(topics=["belief"])]
    assert len(rows) == len(expected) > 0
    assert list(rows[0])[:3] == ["log_time_ns", "time_s", "topic"]
    for row, (topic, t, data) in zip(rows, expected, strict=True):
        assert row["topic"] == topic and int(row["log_time_ns"]) == t
        assert [float(row[f"p_{h}"]) for h in world.hypotheses] == list(data)
    assert float(rows[0]["time_s"]) == 0.0


def test_export_strings_poses_and_generic(run_bag: Path, capsys) -> None:
    code, out, _ = _run(capsys, "bag", "export", str(run_bag), "--topic", "/show/episode", "--csv", "-")
    assert code == 0
    rows = list(csv.DictReader(io.StringIO(out)))
    assert [r["event"] for r in rows[:2]] == ["start", "end"] and rows[0]["mode"] == "showing"
    code, out, _ = _run(capsys, "bag", "export", str(run_bag), "--topic", "/do/pose", "--csv", "-")
    rows = list(csv.DictReader(io.StringIO(out)))
    assert rows[0]["frame_id"] == "map" and float(rows[0]["x"]) == 0.5 and float(rows[0]["y"]) == 2.5
    # PoseArray has no hand-written flattening: mcap_ros2's generic decoder is used.
    code, out, _ = _run(capsys, "bag", "export", str(run_bag), "--topic", "/show/trajectory", "--csv", "-")
    rows = list(csv.DictReader(io.StringIO(out)))
    assert code == 0 and rows and rows[0]["header.frame_id"] == "map"
    assert json.loads(rows[0]["poses"])[0]["position"]["x"] == 0.5


def test_export_unknown_topic_names_the_topics(run_bag: Path, capsys) -> None:
    code, _, err = _run(capsys, "bag", "export", str(run_bag), "--topic", "nope", "--csv", "-")
    assert code == 2 and "no topic 'nope'" in err and "/show/belief" in err


def test_recover_cli(tmp_path: Path, capsys) -> None:
    source = tmp_path / "source.mcap"
    write_synthetic(source, load_world("exp2"), 8, np.random.default_rng(23), chunk_size=1500, close=False)
    data = source.read_bytes()
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(data[: len(data) * 2 // 3])
    fixed = tmp_path / "fixed.mcap"
    n = sum(1 for _ in BagReader(broken).messages())
    code, out, err = _run(capsys, "bag", "recover", str(broken), str(fixed))
    assert code == 0 and f"recovered {n} messages" in out and "ends inside a record" in err
    code, out, _ = _run(capsys, "bag", "info", str(fixed))
    assert "Complete:      yes" in out and f"Messages:      {n}" in out
    code, _, err = _run(capsys, "bag", "recover", str(broken), str(fixed))
    assert code == 2 and "already exists" in err


def _panels(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"} and node["direction"] in ("row", "column")
    return _panels(node["first"]) + _panels(node["second"])


def test_foxglove_layout_matches_the_topic_contract() -> None:
    """config/foxglove/pedirl.json: every panel of the mosaic is configured, and every topic it shows is
    a contract topic of the demo's namespaces with the field the panel reads."""
    from pedirl_ros.bag.contract import CONTRACT_TYPES

    layout = json.loads((Path(__file__).parents[2] / "config" / "foxglove" / "pedirl.json").read_text())
    panels = _panels(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])
    kinds = {p.split("!")[0] for p in panels}
    assert kinds == {"3D", "Plot", "RawMessages", "DiagnosticSummary"}
    world = load_world("exp2")
    for name, config in layout["configById"].items():
        if name.startswith("3D!"):
            assert config["followTf"] == "map"
            leaves = {t.rsplit("/", 1)[1] for t in config["topics"]}
            assert leaves == {"world_markers", "pose", "trajectory", "plan"}
            topics = list(config["topics"])
        elif name.startswith("Plot!"):
            paths = [p["value"] for p in config["paths"]]
            ns = paths[0].split("/")[1]
            assert paths == [f"/{ns}/belief.data[{i}]" for i in range(world.n_hypotheses)]
            assert [p["label"] for p in config["paths"]] == list(world.hypotheses)  # the belief order
            topics = [p.split(".")[0] for p in paths]
        elif name.startswith("DiagnosticSummary!"):
            assert config["topicToRender"] == "/diagnostics"
            continue
        else:
            topics = [config["topicPath"]]
            assert topics[0].endswith("/estimate")
        for topic in topics:
            ns, leaf = topic.strip("/").split("/")
            assert ns in ("show", "do") and leaf in CONTRACT_TYPES
