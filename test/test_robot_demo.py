"""`pedirl-demo --robot sim` end to end, then `pedirl analyze` on its recording.

Planner, simulated robot (pedirl-sim, Odometry over best-effort QoS) and observer (watching `odom`) per
mode, plus the recorder: every final belief must equal the discrete episode's (the observer on the planned
cells), and the offline analysis of the robot's recorded odometry must reproduce the online beliefs exactly.
"""

from __future__ import annotations

import csv
import itertools
import math

import numpy as np
import pytest

from pedirl_ros.cli.main import main as pedirl
from pedirl_ros.core.observation import ObserverConfig, ObserverModel
from pedirl_ros.core.world import load_world
from pedirl_ros.demo import DEMO_LAMBDA

pytestmark = pytest.mark.ros
pytest.importorskip("rclpy", reason="the demo needs the ros extra (pip install -e '.[ros]')")


def _planned_and_odometry(path):
    """Per namespace: the planned cells of each episode (trajectory) and the number of odometry messages."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    planned: dict[str, list[list[tuple[int, int]]]] = {}
    odom: dict[str, int] = {}
    with open(path, "rb") as f:
        for _s, channel, _m, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            ns, _, leaf = channel.topic.strip("/").rpartition("/")
            if leaf == "trajectory":
                planned.setdefault(ns, []).append([(math.floor(p.position.x), math.floor(p.position.y))
                                                   for p in msg.poses])
            elif leaf == "odom":
                odom[ns] = odom.get(ns, 0) + 1
    return planned, odom


def test_sim_robot_demo_equals_the_discrete_demo_and_analyze_reproduces_it(ros_env, ros_processes, tmp_path,
                                                                           capsys) -> None:
    world = load_world("exp2")
    out = tmp_path / "run"
    demo = ros_processes.start("pedirl-demo", "--robot", "sim", "--sim-speed", "5", "--step-period", "0.02",
                               "--output", str(out), "--domain-id", str(ros_env.domain_id))
    assert demo.wait(timeout=400) == 0, demo.output()
    stdout, _ = demo.output()
    assert "robot check: the simulated robot's 16 final beliefs equal the discrete demo's" in stdout, stdout
    bag = out / "demo.mcap"
    planned, odom = _planned_and_odometry(bag)
    assert min(odom.values()) > 100  # the robot's stream was recorded
    model = ObserverModel(world, ObserverConfig(temperature=DEMO_LAMBDA))  # the demo's observers
    table = {line.split()[0]: line.split() for line in stdout.splitlines() if line.split()
             and line.split()[0] in world.hypotheses and "steps" not in line}
    for column, ns in ((1, "show"), (4, "do")):
        assert len(planned[ns]) == world.n_hypotheses
        for truth, cells in zip(world.hypotheses, planned[ns], strict=True):  # asked in world order
            states = np.array([world.state(c) for c in cells])
            actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
            final = model.posterior_path(states, actions)[-1][world.hypothesis_index(truth)]
            assert int(table[truth][column]) == len(actions)
            assert float(table[truth][column + 1]) == pytest.approx(final, abs=6e-4)

    capsys.readouterr()
    analysis = tmp_path / "analysis"
    assert pedirl(["analyze", str(bag), "-o", str(analysis), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "differs from the recorded belief" not in err and "outside the pedirl contract" not in err, err
    # (a recording of the root namespace also holds any other test that shares the domain by chance)
    rows = [r for r in csv.DictReader(open(analysis / "episodes.csv")) if r["condition"] in ("show", "do")]
    assert len(rows) == 2 * world.n_hypotheses, [(r["condition"], r["episode_id"], r["hypothesis"], r["status"],
                                                   r["steps"], r["notes"][:200]) for r in rows] + [err]
    for row in rows:
        assert row["status"] == "complete"
        assert int(row["n_beliefs"]) == int(row["steps"]) > 0
        assert float(row["belief_max_diff"]) == 0.0  # the same pipeline on the same odometry: exact
