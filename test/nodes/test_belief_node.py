"""The planner node with `planner: belief`: it says so in its log and publishes the belief
planner's demonstration, on the 30 x 30 world where the exact planner cannot run."""

from __future__ import annotations

import json
import math

import pytest

from pedirl_ros.core.belief_planner import BeliefPlanner
from pedirl_ros.core.model import ModelParams
from pedirl_ros.core.world import load_world

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from geometry_msgs.msg import PoseArray  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from support.qos import LATCHED, STREAM  # noqa: E402

NS = "/belief_test"


def _demonstrate(ros_node, ros_processes, ns: str, reward: str, *params: str, timeout: float = 120):
    """A planner node in `ns` with `params` (name:=value) asked for one demonstration of `reward`: (the
    process, the episode messages, the start event), once its end event arrived."""
    args = ["-r", f"__ns:={ns}", "-p", "step_period:=0.002"] + [a for p in params for a in ("-p", p)]
    planner = ros_processes.start("pedirl-planner", ros_args=args)
    episodes = ros_node.collect(String, f"{ns}/episode", STREAM)
    publisher = ros_node.node.create_publisher(String, f"{ns}/reward", STREAM)
    ros_node.wait_subscribers(publisher)
    ros_node.wait_publishers(f"{ns}/episode")
    publisher.publish(String(data=reward))
    ros_node.spin_until(lambda: any(json.loads(m.data)["event"] == "end" for m in episodes), timeout=timeout,
                        what=f"the episode of {reward} in {ns}")
    start = next(json.loads(m.data) for m in episodes if json.loads(m.data)["event"] == "start")
    return planner, episodes, start


def test_planner_node_uses_the_belief_planner_on_grid30(ros_node, ros_processes) -> None:
    world = load_world("grid30")
    trajectories = ros_node.collect(PoseArray, f"{NS}/trajectory", LATCHED)
    planner, _episodes, start = _demonstrate(ros_node, ros_processes, NS, "oxxo", "world:=grid30",
                                             "planner:=belief", "selection:=best")
    assert start["planner"] == "belief" and start["world"] == "grid30"
    expected = BeliefPlanner(world, ModelParams()).plan("oxxo", "showing")
    cells = [(math.floor(p.position.x), math.floor(p.position.y)) for p in trajectories[-1].poses]
    assert cells == [world.cell(int(s)) for s in expected.states]
    assert start["n_steps"] == len(expected.actions)
    assert world.absorbing[world.state(cells[-1])]
    assert planner.stop() == 0
    out, err = planner.output()
    assert "planner belief" in out + err


def test_planner_node_refuses_an_unknown_planner(ros_processes) -> None:
    proc = ros_processes.start("pedirl-planner", ros_args=["-p", "planner:=magic"])
    assert proc.wait() == 2
    out, err = proc.output()
    assert "planner" in err and "exact, belief" in err and len(err.strip().splitlines()) == 1
    assert "Traceback" not in out + err


def test_planner_node_serves_a_big_world_by_default_and_refuses_a_forced_exact_one(ros_node, ros_processes) -> None:
    """office (shortest path 28) at the default l_max 9: `planner: auto` serves it (the episode event says
    belief and why); a forced `planner: exact` cannot serve it at all, so the node refuses it at load: one
    line, exit 2."""
    auto, _episodes, start = _demonstrate(ros_node, ros_processes, "/auto_office", "oox", "world:=office")
    assert start["planner"] == "belief" and start["planner_requested"] == "auto"
    assert "longer than l_max=9" in start["planner_reason"] and start["n_steps"] >= 28
    assert start["l_max"] >= start["n_steps"]  # the belief planner's l_max, where its search stopped
    assert auto.stop() == 0
    proc = ros_processes.start("pedirl-planner", ros_args=["-r", "__ns:=/forced_exact", "-p", "world:=office",
                                                          "-p", "planner:=exact"])
    assert proc.wait() == 2
    out, err = proc.output()
    assert "Traceback" not in out + err
    assert len(err.strip().splitlines()) == 1 and "planner exact" in err and "l_max=9" in err


@pytest.mark.parametrize("name", ["belief_l_max", "belief_horizon"])
def test_belief_l_max_bounds_the_demonstration_and_its_older_name_says_so(ros_node, ros_processes, name) -> None:
    """`belief_l_max` is the belief planner's l_max (reported as the episode's `l_max`); `belief_horizon`, its
    older name, does the same with one warning in the log."""
    planner, _episodes, start = _demonstrate(ros_node, ros_processes, f"/belief_{name}", "oxo", "world:=exp2",
                                             "planner:=belief", f"{name}:=7", timeout=60)
    assert start["planner"] == "belief" and start["l_max"] == 7 and 5 <= start["n_steps"] <= 7
    assert planner.stop() == 0
    out, err = planner.output()
    assert ("parameter 'belief_horizon' is deprecated: use 'belief_l_max'" in out + err) == (name == "belief_horizon")
