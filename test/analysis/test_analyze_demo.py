"""`pedirl analyze` and `pedirl bag` on a recording made by the real multi-process demo (`pedirl-demo`)."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from pedirl_ros.cli.main import main
from pedirl_ros.core.legibility import legibility, steps_to_threshold
from pedirl_ros.core.world import load_world

pytestmark = pytest.mark.ros
pytest.importorskip("rclpy", reason="the demo needs the ros extra (pip install -e '.[ros]')")


@pytest.fixture
def demo_bag(ros_env, ros_processes, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    demo = ros_processes.start("pedirl-demo", "--output", str(out), "--step-period", "0.04",
                               "--domain-id", str(ros_env.domain_id))
    assert demo.wait(timeout=400) == 0, demo.output()
    return out / "demo.mcap"


def _recorded_beliefs(path: Path) -> dict[tuple[str, int], list[list[float]]]:
    """(namespace, episode) -> the belief messages of that episode, by mcap_ros2's decoder (independent
    of the project's reader), matched to episodes through `estimate`."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    beliefs: dict[str, list[list[float]]] = {}
    estimates: dict[str, list[dict]] = {}
    with open(path, "rb") as f:
        for _schema, channel, _message, msg in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages(topics=[f"/{ns}/{t}" for ns in ("show", "do") for t in ("belief", "estimate")],
                                       log_time_order=True):
            ns, _, name = channel.topic.strip("/").rpartition("/")
            if name == "belief":
                beliefs.setdefault(ns, []).append(list(msg.data))
            else:
                estimates.setdefault(ns, []).append(json.loads(msg.data))
    out: dict[tuple[str, int], list[list[float]]] = {}
    for ns in beliefs:
        for b, e in zip(beliefs[ns], estimates[ns], strict=True):
            out.setdefault((ns, e["episode"]), []).append(b)
    return out


def _episode_cells(path: Path, ns: str, episode: int) -> list[tuple[int, int]]:
    """The cells of one episode, from the poses between its start and end events (mcap_ros2's decoder)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    cells, inside = [], False
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, channel, _m, msg in reader.iter_decoded_messages(topics=[f"/{ns}/episode", f"/{ns}/pose"],
                                                                 log_time_order=True):
            if channel.topic.endswith("/episode"):
                event = json.loads(msg.data)
                if event["episode"] == episode:
                    inside = event["event"] == "start"
            elif inside:
                cells.append((math.floor(msg.pose.position.x), math.floor(msg.pose.position.y)))
    return cells


def _by_hand(world, row: dict, cells: list[tuple[int, int]], p_true: np.ndarray) -> None:
    """Legibility, steps to 0.8 and relative cost of one episode computed here, not with the package."""
    from support.brute_force import q_values

    n = len(p_true)
    weights = [n - t for t in range(1, n + 1)]
    assert float(row["legibility"]) == pytest.approx(sum(w * p for w, p in zip(weights, p_true, strict=True))
                                                     / sum(weights), abs=1e-9)
    first = None
    for t in range(n, 0, -1):  # walk back from the end while P(R*) stays >= 0.8
        if p_true[t - 1] < 0.8:
            break
        first = t
    assert row["steps_to_0.8"] == ("never" if first is None else str(first))
    h = world.hypothesis_index(row["hypothesis"])
    reward = {c: float(world.feature_reward[h][world.state_feature[world.state(c)]]) for c in cells}
    achieved = sum(world.discount ** k * reward[c] for k, c in enumerate(cells[1:]))
    q = q_values(world, h, world.discount)
    optimal = max(v for (c, _a), v in q.items() if c == cells[0])
    assert float(row["relative_cost"]) == pytest.approx((optimal - achieved) / abs(optimal), abs=1e-9)
    # Shortest path to an absorbing cell, breadth-first over the grid's free cells.
    frontier, seen, depth = [cells[0]], {cells[0]}, 0
    while not any(world.absorbing[world.state(c)] for c in frontier):
        depth += 1
        frontier = [n for x, y in frontier for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1))
                    if world.has_cell(n) and n not in seen and not seen.add(n)]
    assert float(row["length_ratio"]) == pytest.approx((len(cells) - 1) / depth)


def test_analyze_a_demo_recording(demo_bag: Path, tmp_path: Path, capsys) -> None:
    world = load_world("exp2")
    out = tmp_path / "analysis"
    code = main(["analyze", str(demo_bag), "--output", str(out), "--no-figures"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "differs from the recorded belief" not in captured.err
    with open(out / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    # Every episode found, with its condition, mode and the reward that started it.
    assert len(rows) == 2 * world.n_hypotheses
    for condition, mode in (("show", "showing"), ("do", "doing")):
        mine = [r for r in rows if r["condition"] == condition]
        assert sorted(r["hypothesis"] for r in mine) == sorted(world.hypotheses)
        assert {r["mode"] for r in mine} == {mode} and {r["status"] for r in mine} == {"complete"}
    recorded = _recorded_beliefs(demo_bag)
    for r in rows:
        # Offline (re-run from the poses with the recorded configuration) = online (the observer node).
        assert float(r["belief_max_diff"]) < 1e-9, r
        beliefs = np.array(recorded[(r["condition"], int(r["episode_id"]))])
        assert len(beliefs) == int(r["steps"]) == int(r["n_beliefs"])
        p_true = beliefs[:, world.hypothesis_index(r["hypothesis"])]
        assert float(r["final_p_true"]) == pytest.approx(p_true[-1], abs=1e-9)
        assert float(r["legibility"]) == pytest.approx(legibility(p_true), abs=1e-9)
        first = steps_to_threshold(p_true, 0.8)
        assert r["steps_to_0.8"] == ("never" if first is None else str(first))
    # By hand on the shortest episode.
    short = min(rows, key=lambda r: (int(r["steps"]), r["condition"], int(r["episode_id"])))
    cells = _episode_cells(demo_bag, short["condition"], int(short["episode_id"]))
    assert len(cells) == int(short["steps"]) + 1
    p_true = np.array(recorded[(short["condition"], int(short["episode_id"]))])[
        :, world.hypothesis_index(short["hypothesis"])]
    _by_hand(world, short, cells, p_true)
    summary = (out / "summary.md").read_text()
    assert "| measure | show | do |" in summary and "8 (8)" in summary

    # bag info and export on the same file: every contract topic, the configuration, generic decoding.
    assert main(["bag", "info", str(demo_bag)]) == 0
    info = capsys.readouterr().out
    for ns in ("show", "do"):
        for topic in ("reward", "episode", "pose", "hypotheses", "belief", "estimate", "trajectory",
                      "world_markers"):
            assert f"/{ns}/{topic} " in info
    assert "world_source" in info and "Complete:      yes" in info
    assert main(["bag", "export", str(demo_bag), "--topic", "/show/world_markers", "--csv", "-"]) == 0
    markers = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    first = json.loads(markers[0]["markers"])
    assert first[0]["action"] == 3 and first[0]["header"]["frame_id"] == "map"  # DELETEALL with a frame
