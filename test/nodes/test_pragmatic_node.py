"""The observer node with `model: pragmatic`: its beliefs are the core PragmaticObserver's, step by
step, for the demonstrations a planner process shows; a bad model name is refused with one line."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.pragmatic import PragmaticObserver
from pedirl_ros.core.world import load_world

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from geometry_msgs.msg import PoseStamped  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from support.qos import STATUS, STREAM  # noqa: E402

NS = "/pragmatic_test"


def test_pragmatic_observer_node_equals_the_core(ros_node, ros_processes) -> None:
    world = load_world("exp2")
    ros_processes.start("pedirl-planner", ros_args=[
        "-r", f"__ns:={NS}", "-p", "step_period:=0.01", "-p", "selection:=best", "-p", "l_max:=9"])
    observer = ros_processes.start("pedirl-observer", ros_args=[
        "-r", f"__ns:={NS}", "-p", "model:=pragmatic", "-p", "l_max:=9"])
    poses = ros_node.collect(PoseStamped, f"{NS}/pose", STREAM)
    beliefs = ros_node.collect(Float64MultiArray, f"{NS}/belief", STREAM)
    estimates = ros_node.collect(String, f"{NS}/estimate", STREAM)
    episodes = ros_node.collect(String, f"{NS}/episode", STREAM)
    diagnostics = ros_node.collect(String, f"{NS}/status", STATUS)
    reward = ros_node.node.create_publisher(String, f"{NS}/reward", STREAM)

    def status(node: str) -> dict:
        found = [json.loads(m.data) for m in diagnostics if json.loads(m.data).get("node") == f"{NS}/{node}"]
        return found[-1] if found else {}

    def ready() -> bool:
        """Our reward reaches the planner; the planner's pose and episode writers have matched this test and the
        observer, the observer's belief and estimate writers this test (volatile: earlier messages are lost)."""
        planner, watcher = status("planner").get("subscribers", {}), status("observer").get("subscribers", {})
        return (reward.get_subscription_count() >= 1 and planner.get("pose", 0) >= 2 and planner.get("episode", 0) >= 2
                and watcher.get("belief", 0) >= 1 and watcher.get("estimate", 0) >= 1)

    ros_node.spin_until(ready, what="planner and observer matched")
    reward.publish(String(data="oxx"))
    ros_node.spin_until(lambda: any(json.loads(m.data)["event"] == "end" for m in episodes), what="the episode")
    start = next(json.loads(m.data) for m in episodes if json.loads(m.data)["event"] == "start")
    n = start["n_steps"]
    ros_node.spin_until(lambda: len(beliefs) == n and len(estimates) == n, what=f"{n} beliefs")

    core = PragmaticObserver(build_model(world, ModelParams(l_max=9)))
    states = [world.state((math.floor(p.pose.position.x), math.floor(p.pose.position.y))) for p in poses[: n + 1]]
    for t in range(n):
        core.update(states[t], world.action_between(states[t], states[t + 1]))
        np.testing.assert_allclose(beliefs[t].data, core.posterior, rtol=0, atol=1e-9)
    assert core.on_tree
    last = json.loads(estimates[-1].data)
    assert last["model"] == "pragmatic" and last["on_tree"] is True
    ros_node.spin_until(lambda: any(json.loads(m.data).get("config", {}).get("model") == "pragmatic"
                                    for m in diagnostics), what="the observer's diagnostics")
    assert observer.stop() == 0
    out, err = observer.output()
    assert "observer model pragmatic" in out + err


def test_observer_node_refuses_an_unknown_model(ros_processes) -> None:
    proc = ros_processes.start("pedirl-observer", ros_args=["-p", "model:=savvy"])
    assert proc.wait() == 2
    _, err = proc.output()
    assert "model" in err and "literal, pragmatic" in err and len(err.strip().splitlines()) == 1
