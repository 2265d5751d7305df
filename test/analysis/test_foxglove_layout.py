"""`pedirl bag layout`: a Foxglove layout per recording (its namespaces, its world's hypotheses in belief
order, titles in `foxglovePanelTitle`), and the shipped layout is the demo's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pedirl_ros.analysis.foxglove import demo_layout, foxglove_layout, layout_json, recording_conditions
from pedirl_ros.bag import cdr
from pedirl_ros.bag.reader import BagReader
from pedirl_ros.bag.synthetic import episode_events, write_events, write_synthetic
from pedirl_ros.cli.main import main
from pedirl_ros.core.world import load_world

ROOT = Path(__file__).resolve().parents[2]
CORNER = ROOT / "test" / "data" / "bags" / "corner2x2.yaml"


def _leaves(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def _check_structure(layout: dict) -> None:
    """Every leaf of the split tree is a configured panel, and every panel is shown; titles are in the
    field Foxglove reads (no panel-specific `title`)."""
    leaves = _leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"]) and len(set(leaves)) == len(leaves)
    for panel_id, config in layout["configById"].items():
        assert "!" in panel_id and config["foxglovePanelTitle"] and "title" not in config, panel_id


def _plot(layout: dict, ns: str) -> dict:
    return layout["configById"][f"Plot!pedirl_{ns}_belief"]


def test_shipped_layout_is_the_demos() -> None:
    shipped = (ROOT / "config" / "foxglove" / "pedirl.json").read_text()
    assert shipped == layout_json(demo_layout()), "regenerate: python -m pedirl_ros.analysis.foxglove"
    _check_structure(json.loads(shipped))


def test_layout_of_a_recording_of_another_world(tmp_path: Path, capsys) -> None:
    world = load_world("exp1")
    bag = tmp_path / "run.mcap"
    write_synthetic(bag, world, 4, np.random.default_rng(3), conditions=(("teach", "showing"), ("act", "doing")))
    assert main(["bag", "layout", str(bag)]) == 0
    out = tmp_path / "run.foxglove.json"
    assert f"wrote {out}" in capsys.readouterr().out
    layout = json.loads(out.read_text())
    _check_structure(layout)
    for ns in ("teach", "act"):
        plot = _plot(layout, ns)
        assert [p["label"] for p in plot["paths"]] == list(world.hypotheses)
        assert [p["value"] for p in plot["paths"]] == [f"/{ns}/belief.data[{i}]" for i in range(world.n_hypotheses)]
        assert plot["foxglovePanelTitle"] == f"{ns}: P(R | steps so far)"
        view = layout["configById"][f"3D!pedirl_{ns}"]
        assert f"/{ns}/world_markers" in view["topics"] and f"/{ns}/pose" in view["topics"]
        assert view["cameraState"]["target"][:2] == [world.width / 2, world.height / 2]
    assert "3D!pedirl_show" not in layout["configById"]
    # an existing layout is not overwritten without --force: one line, exit 2
    assert main(["bag", "layout", str(bag)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["bag", "layout", str(bag), "--force", "-o", str(tmp_path / "x.json")]) == 0


def test_observer_only_recording_takes_names_from_the_observers_world(tmp_path: Path) -> None:
    """A robot run: no planner, so no `hypotheses`; the observer's status names its world and placement."""
    world = load_world(CORNER)
    events = episode_events("robot", 10, world=world, hypothesis="a_bad", cells=[(0, 0), (0, 1), (1, 1)],
                            beliefs=[[0.3, 0.7], [0.2, 0.8]], reward=False)
    events = [e for e in events if not e[1].endswith("/hypotheses")]
    config = {"world": str(CORNER), "cell_size": 0.5, "grid_origin": [10.0, 20.0, 0.0], "frame_id": "odom",
              "pose_topic": "/amcl_pose"}
    events.append((5, "/robot/status", "std_msgs/msg/String",
                   cdr.encode_string(json.dumps({"node": "/robot/observer", "config": config}))))
    bag = tmp_path / "robot.mcap"
    write_events(bag, events)
    conditions, diagnostics = recording_conditions(BagReader(bag))
    assert [c.namespace for c in conditions] == ["robot"] and not diagnostics
    (c,) = conditions
    assert c.hypotheses == tuple(world.hypotheses)
    assert c.view.frame == "odom" and c.view.center == (10.0 + 0.5 * world.width / 2, 20.0 + 0.5 * world.height / 2)
    view = foxglove_layout(conditions, diagnostics=False)["configById"]["3D!pedirl_robot"]
    assert "/amcl_pose" in view["topics"] and view["followTf"] == "odom"


def test_recording_without_beliefs_is_one_line(tmp_path: Path, capsys) -> None:
    bag = tmp_path / "empty.mcap"
    write_events(bag, [(1, "/x/reward", "std_msgs/msg/String", cdr.encode_string("oxo"))])
    assert main(["bag", "layout", str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no topic named belief" in err[0]
    assert not (tmp_path / "empty.foxglove.json").exists()


def test_layout_never_replaces_its_recording(tmp_path: Path, capsys) -> None:
    """`-o` naming the recording itself is refused even with --force (it replaced the recording with JSON)."""
    bag = tmp_path / "run.mcap"
    write_events(bag, [(1, "/x/reward", "std_msgs/msg/String", cdr.encode_string("oxo"))])
    before = bag.read_bytes()
    for argv in (["-o", str(bag), "--force"], ["-o", str(tmp_path / "." / "run.mcap"), "--force"]):
        assert main(["bag", "layout", str(bag), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "is the recording itself" in err[0], err
    assert bag.read_bytes() == before
