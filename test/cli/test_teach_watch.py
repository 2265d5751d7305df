"""`pedirl teach` and `pedirl watch` against planner and observer processes: what they print is the
observer's posterior (checked against the core's batch posterior of the demonstrated path), they stay in
the environment's domain, and without a planner or observer they say so in one line and exit 2."""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest

from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.world import load_world

pytestmark = pytest.mark.ros
pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from geometry_msgs.msg import PoseStamped  # noqa: E402
from support.qos import STREAM  # noqa: E402

NS = "/tw"


def _final_table(stdout: str) -> dict[str, float]:
    lines = stdout.split("final posterior after", 1)[1].splitlines()[1:]
    return {m.group(1): float(m.group(2)) for m in (re.match(r"^\s+(\S+)\s+([0-9.]+)\s", ln) for ln in lines) if m}


def test_teach_prints_the_observers_posterior_and_watch_follows(ros_node, ros_processes) -> None:
    world = load_world("exp2")
    ros_processes.start("pedirl-planner", ros_args=["-r", f"__ns:={NS}", "-p", "step_period:=0.05",
                                                    "-p", "selection:=best"])
    ros_processes.start("pedirl-observer", ros_args=["-r", f"__ns:={NS}"])
    poses = ros_node.collect(PoseStamped, f"{NS}/pose", STREAM)
    ros_node.wait_publishers(f"{NS}/pose")
    watcher = ros_processes.start("pedirl", "watch", "--ns", NS.strip("/"), "--count", "3")
    ros_node.spin_until(lambda: "watching" in watcher.output()[0], what="pedirl watch to find the observer")
    teacher = ros_processes.start("pedirl", "teach", "oxo", "--ns", NS)
    assert teacher.wait(120) == 0, teacher.output()
    assert watcher.wait(60) == 0, watcher.output()
    stdout, _stderr = teacher.output()
    head = stdout.splitlines()[0]
    n_steps = int(re.search(r"(\d+) steps", head).group(1))
    assert "showing demonstration of oxo" in head and f"namespace {NS}" in head
    steps = re.findall(r"^step\s+(\d+): best (\S+) ([0-9.]+)  P\(oxo\) ([0-9.]+)", stdout, flags=re.M)
    assert [int(s[0]) for s in steps] == list(range(1, n_steps + 1))

    # the printed numbers are the observer's: the core's batch posterior of the path the planner showed
    ros_node.spin_until(lambda: len(poses) >= n_steps + 1, what="the demonstration's poses")
    cells = [(math.floor(p.pose.position.x), math.floor(p.pose.position.y)) for p in poses[:n_steps + 1]]
    states = np.array([world.state(c) for c in cells])
    actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
    log_pi = doing_log_policy(value_iteration(world), 2.0)
    posterior = np.exp(batch_log_posterior(log_pi, states[:-1], actions, log_prior_from(None, world.n_hypotheses)))
    oxo = world.hypothesis_index("oxo")
    assert float(steps[-1][3]) == pytest.approx(posterior[oxo], abs=6e-4)
    final = _final_table(stdout)
    assert set(final) == set(world.hypotheses)
    for h, p in final.items():
        assert p == pytest.approx(posterior[world.hypothesis_index(h)], abs=6e-4), h
    assert "<- taught" in [ln for ln in stdout.splitlines() if ln.strip().startswith("oxo ")][-1]

    watched = watcher.output()[0]
    assert len(re.findall(r"^episode 1 step \d+:$", watched, flags=re.M)) == 3
    assert all(h in watched for h in world.hypotheses)


def test_unknown_reward_is_one_line(ros_node, ros_processes) -> None:
    ros_processes.start("pedirl-planner", ros_args=["-r", f"__ns:={NS}"])
    ros_node.wait_publishers(f"{NS}/hypotheses")
    teacher = ros_processes.start("pedirl", "teach", "nope", "--ns", NS, "--timeout", "60")
    assert teacher.wait(90) == 2
    err = teacher.output()[1].strip().splitlines()
    assert len(err) == 1 and "'nope' is not a hypothesis" in err[0] and "valid: ooo, oox" in err[0]


def test_no_planner_or_observer_in_this_domain_is_one_line_and_exit_2(ros_env, ros_node, ros_processes) -> None:
    """A planner runs under /tw, but in another domain than the commands': they must not see it."""
    other = dict(ros_env.env, ROS_DOMAIN_ID=str((ros_env.domain_id % 100) + 101))
    ros_processes.start("pedirl-planner", ros_args=["-r", f"__ns:={NS}"], env=other)
    ros_processes.start("pedirl-observer", ros_args=["-r", f"__ns:={NS}"], env=other)
    cases = [(["teach", "oxo", "--ns", NS, "--timeout", "3"], "no planner on /tw/reward within 3 s"),
             (["watch", "--ns", NS, "--timeout", "3"], "no observer publishing /tw/belief within 3 s")]
    for argv, expected in cases:
        proc = ros_processes.start("pedirl", *argv)
        assert proc.wait(60) == 2, proc.output()
        err = proc.output()[1].strip().splitlines()
        assert len(err) == 1 and expected in err[0], err
        assert f"ROS_DOMAIN_ID={ros_env.domain_id}" in err[0] and "discovery LOCALHOST" in err[0]


@pytest.mark.parametrize("namespace", ["bad ns", "show/../x", "1robot", "a//b", "show-1"])
def test_a_namespace_ros_cannot_name_is_one_line_and_exit_2(capsys, namespace) -> None:
    """Refused before joining the ROS graph (it used to end in rclpy's InvalidTopicNameException traceback)."""
    from pedirl_ros.cli.main import main
    from pedirl_ros.nodes.client import topic_prefix

    for argv in (["teach", "oxo", "--ns", namespace, "--timeout", "1"], ["watch", "--ns", namespace, "--timeout", "1"]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"--ns: {namespace!r} is not a ROS namespace" in err, err
    assert topic_prefix("/lab/robot_1/") == "/lab/robot_1/" and topic_prefix("") == topic_prefix("/") == "/"
