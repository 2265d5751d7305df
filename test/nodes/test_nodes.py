"""Planner and observer as separate OS processes, driven and checked from an rclpy node in the test."""

from __future__ import annotations

import itertools
import json
import math
import signal

import numpy as np
import pytest

from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.world import load_world

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseArray, PoseStamped  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from support.qos import LATCHED, STATUS, STREAM  # noqa: E402

NS = "/t"


def _subscribers(ros_node, topic: str) -> set[str]:
    return {i.node_name for i in ros_node.node.get_subscriptions_info_by_topic(topic)}


def _cells(poses: list[PoseStamped]) -> list[tuple[int, int]]:
    return [(math.floor(p.pose.position.x), math.floor(p.pose.position.y)) for p in poses]


def _expected_beliefs(world, cells: list[tuple[int, int]], temperature: float = 2.0) -> np.ndarray:
    """Batch posterior after each action of the path (float[n_steps, n_hypotheses]), from the core."""
    log_pi = doing_log_policy(value_iteration(world), temperature)
    states = np.array([world.state(c) for c in cells])
    actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
    log_prior = log_prior_from(None, world.n_hypotheses)
    return np.array([np.exp(batch_log_posterior(log_pi, states[:t], actions[:t], log_prior))
                     for t in range(1, len(states))])


def _node_statuses(arrays: list[DiagnosticArray], name: str) -> list[DiagnosticStatus]:
    """Every DiagnosticStatus named `name` (a node's full name) received on /diagnostics, oldest first."""
    return [s for a in arrays for s in a.status if s.name == name]


def _values(status: DiagnosticStatus) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def _episodes(received: list[String]) -> list[dict]:
    return [json.loads(m.data) for m in received]


def _set_parameter(ros_node, node_name: str, name: str, value):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(ros_node.node, node_name)
    ros_node.spin_until(lambda: client.services_are_ready(), what=f"the parameter services of {node_name}")
    future = client.set_parameters([Parameter(name, value=value)])
    ros_node.spin_until(future.done, what=f"setting {name}")
    return future.result().results[0]


def _warm_up(ros_node, reward, episodes: list, estimates: list, attempts: int = 5) -> None:
    """Demonstrate until the observer has followed one whole episode (its start event and every step)."""
    for _ in range(attempts):
        n_before = sum(e["event"] == "end" for e in _episodes(episodes))
        reward.publish(String(data="ooo"))
        ros_node.spin_until(lambda n=n_before: sum(e["event"] == "end" for e in _episodes(episodes)) > n,
                            what="a warm-up episode")
        end = [e for e in _episodes(episodes) if e["event"] == "end"][-1]

        def followed(end=end) -> bool:
            return any(m["episode"] == end["episode"] and m["step"] == end["n_steps"]
                       for m in map(lambda x: json.loads(x.data), estimates))

        try:
            ros_node.spin_until(followed, 10.0, "the observer to follow the warm-up episode")
            return
        except AssertionError:
            continue
    raise AssertionError(f"the observer did not follow any of {attempts} warm-up episodes")


def test_observer_in_another_process_equals_batch_posterior(ros_node, ros_processes) -> None:
    world = load_world("exp2")
    planner = ros_processes.start("pedirl-planner", ros_args=[
        "-r", f"__ns:={NS}", "-p", "step_period:=0.01", "-p", "selection:=sample", "-p", "seed:=7"])
    observer = ros_processes.start("pedirl-observer", ros_args=["-r", f"__ns:={NS}"])
    poses = ros_node.collect(PoseStamped, f"{NS}/pose", STREAM)
    beliefs = ros_node.collect(Float64MultiArray, f"{NS}/belief", STREAM)
    estimates = ros_node.collect(String, f"{NS}/estimate", STREAM)
    episodes = ros_node.collect(String, f"{NS}/episode", STREAM)
    reward = ros_node.node.create_publisher(String, f"{NS}/reward", STREAM)
    ros_node.spin_until(lambda: "observer" in _subscribers(ros_node, f"{NS}/pose")
                        and "observer" in _subscribers(ros_node, f"{NS}/episode")
                        and reward.get_subscription_count() >= 1, what="planner and observer to match")
    for topic in ("pose", "episode"):
        ros_node.wait_matched(f"{NS}/{topic}")  # the planner's
    for topic in ("belief", "estimate"):
        ros_node.wait_matched(f"{NS}/{topic}")  # the observer's
    # The test sees both nodes, but not whether the observer's readers have matched the planner's writers
    # yet (discovery is per pair): warm up until the observer has followed one whole episode.
    _warm_up(ros_node, reward, episodes, estimates)
    ros_node.spin_for(0.2)
    for received in (poses, beliefs, estimates, episodes):
        received.clear()

    requests = ["oxo", "xxx", "ooo"]
    for name in requests[:2]:
        reward.publish(String(data=name))
    ros_node.spin_until(lambda: sum(e["event"] == "end" for e in _episodes(episodes)) == 2, what="2 episodes")
    # mode is changeable at run time; a bad value is refused with the reason
    bad = _set_parameter(ros_node, f"{NS}/planner", "mode", "teaching")
    assert not bad.successful and "showing, doing" in bad.reason
    assert _set_parameter(ros_node, f"{NS}/planner", "mode", "doing").successful
    reward.publish(String(data=requests[2]))
    ros_node.spin_until(lambda: sum(e["event"] == "end" for e in _episodes(episodes)) == 3, what="3rd episode")
    events = _episodes(episodes)
    n_steps = [e["n_steps"] for e in events if e["event"] == "start"]
    episode_ids = [e["episode"] for e in events if e["event"] == "start"]
    try:
        ros_node.spin_until(lambda: len(beliefs) >= sum(n_steps) and len(estimates) >= sum(n_steps),
                            what=f"{sum(n_steps)} beliefs")
    except AssertionError as exc:
        raise AssertionError(f"{exc}: got {len(beliefs)} beliefs, {len(estimates)} estimates, "
                             f"{len(poses)} poses; observer said: {observer.output()[1][-3000:]}") from None
    assert len(beliefs) == len(estimates) == sum(n_steps)
    assert [e["mode"] for e in events if e["event"] == "start"] == ["showing", "showing", "doing"]
    # the observer is never told the answer during an episode; the end event carries it, for recordings
    assert all("hypothesis" not in e and "reward" not in e for e in events if e["event"] == "start")
    assert [e["hypothesis"] for e in events if e["event"] == "end"] == list(requests[:3])

    offset_pose, offset_belief = 0, 0
    for k, n in enumerate(n_steps):
        cells = _cells(poses[offset_pose: offset_pose + n + 1])
        assert cells[0] == world.cell(world.start)
        expected = _expected_beliefs(world, cells)
        got = np.array([b.data for b in beliefs[offset_belief: offset_belief + n]])
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
        steps = [json.loads(m.data) for m in estimates[offset_belief: offset_belief + n]]
        assert [s["step"] for s in steps] == list(range(1, n + 1))
        assert {s["episode"] for s in steps} == {episode_ids[k]}
        assert steps[-1]["hypothesis"] == world.hypotheses[int(np.argmax(expected[-1]))]
        offset_pose += n + 1
        offset_belief += n
    assert beliefs[0].layout.dim[0].label == "hypothesis" and beliefs[0].layout.dim[0].size == world.n_hypotheses
    assert planner.stop() == 0 and observer.stop() == 0


def test_late_observer_gets_hypotheses_and_last_trajectory(ros_node, ros_processes) -> None:
    world = load_world("exp2")
    ros_processes.start("pedirl-planner", ros_args=["-r", f"__ns:={NS}", "-p", "step_period:=0.01",
                                                   "-p", "selection:=best"])
    episodes = ros_node.collect(String, f"{NS}/episode", STREAM)
    reward = ros_node.node.create_publisher(String, f"{NS}/reward", STREAM)
    ros_node.wait_subscribers(reward)
    ros_node.wait_matched(f"{NS}/episode")
    reward.publish(String(data="xox"))
    ros_node.spin_until(lambda: any(e["event"] == "end" for e in _episodes(episodes)), what="the episode")
    n_steps = _episodes(episodes)[0]["n_steps"]

    # Started after the episode: the transient_local topics still reach it.
    observer = ros_processes.start("pedirl-observer", ros_args=["-r", f"__ns:={NS}"])
    diagnostics = ros_node.collect(String, f"{NS}/status", STATUS)
    trajectory = ros_node.collect(PoseArray, f"{NS}/trajectory", LATCHED)

    def observer_has_both() -> bool:
        for msg in diagnostics:
            d = json.loads(msg.data)
            if d["node"].endswith("observer") and d["planner_hypotheses"] and d["last_trajectory_poses"]:
                return True
        return False

    ros_node.spin_until(observer_has_both, what="the late observer's diagnostics")
    d = next(json.loads(m.data) for m in reversed(diagnostics)
             if json.loads(m.data)["node"].endswith("observer") and json.loads(m.data)["last_trajectory_poses"])
    assert d["planner_hypotheses"] == list(world.hypotheses)
    assert d["last_trajectory_poses"] == n_steps + 1
    ros_node.spin_until(lambda: len(trajectory) >= 1, what="the latched trajectory")
    assert len(trajectory[-1].poses) == n_steps + 1
    assert observer.stop(signal.SIGTERM) == 0  # SIGTERM is a clean shutdown too


def _pose(x: float, y: float, frame: str = "map", sec: int = 1) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec = sec
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.w = 1.0
    return msg


def test_observer_refuses_bad_poses_counts_them_and_keeps_going(ros_node, ros_processes) -> None:
    world = load_world("exp2")
    observer = ros_processes.start("pedirl-observer", ros_args=["-r", f"__ns:={NS}"])
    pub_episode = ros_node.node.create_publisher(String, f"{NS}/episode", STREAM)
    pub_pose = ros_node.node.create_publisher(PoseStamped, f"{NS}/pose", STREAM)
    beliefs = ros_node.collect(Float64MultiArray, f"{NS}/belief", STREAM)
    estimates = ros_node.collect(String, f"{NS}/estimate", STREAM)
    diagnostics = ros_node.collect(String, f"{NS}/status", STATUS)
    arrays = ros_node.collect(DiagnosticArray, "/diagnostics", STREAM)
    ros_node.wait_subscribers(pub_episode)
    ros_node.wait_subscribers(pub_pose)
    for topic in ("belief", "estimate", "status"):
        ros_node.wait_matched(f"{NS}/{topic}")

    def latest() -> dict:
        return json.loads(diagnostics[-1].data) if diagnostics else {}

    pub_episode.publish(String(data=json.dumps({"event": "start", "episode": 5})))
    ros_node.spin_until(lambda: latest().get("episode") == 5, what="the observer to start episode 5")
    sx, sy = world.cell(world.start)
    sequence = [
        _pose(sx + 0.5, sy + 0.5),              # start cell: accepted
        _pose(float("nan"), 1.0),               # not_finite
        _pose(float("inf"), 1.0),               # not_finite
        _pose(-3.0, 1.5),                       # off_grid
        _pose(sx + 1.5, sy + 0.5 + 0.4),        # 0.1 inside the next cell: the hysteresis band, silent
        _pose(sx + 0.5, sy + 0.5),              # dwelling in the start cell, silent
        _pose(sx + 1.5, sy + 0.5, frame="odom"),  # wrong_frame
        _pose(sx + 1.5, sy + 0.5, sec=0),       # out_of_order
        _pose(sx + 1.5, sy + 0.5, sec=2),       # valid move right
    ]
    sequence[2].pose.orientation.w = float("nan")  # not_finite (orientation)
    sequence[2].pose.position.x = sx + 0.5
    for msg in sequence:
        pub_pose.publish(msg)
    expected_refusals = {"not_finite": 2, "off_grid": 1, "wrong_frame": 1, "out_of_order": 1}
    ros_node.spin_until(lambda: latest().get("refused") == expected_refusals and len(beliefs) == 1,
                        what=f"refusals {expected_refusals}")
    expected = _expected_beliefs(world, [(sx, sy), (sx + 1, sy)])
    np.testing.assert_allclose(beliefs[0].data, expected[0], rtol=0, atol=1e-9)
    assert json.loads(estimates[0].data)["refused"] == sum(expected_refusals.values())
    # the same counts, as key-values of the observer's one status on /diagnostics, level WARN
    want = {f"refused.{reason}": str(n) for reason, n in expected_refusals.items()}

    def counted() -> bool:
        last = _node_statuses(arrays, f"{NS}/observer")[-1:]
        return bool(last) and all(_values(last[0]).get(k) == v for k, v in want.items())

    ros_node.spin_until(counted, what=f"/diagnostics to report {want}")
    status = _node_statuses(arrays, f"{NS}/observer")[-1]
    assert status.level == DiagnosticStatus.WARN and "out_of_order (1)" in status.message
    assert _values(status)["refused"] == str(sum(expected_refusals.values()))
    assert _values(status)["config.world"] == "exp2" and _values(status)["matched.pose"] == "1"
    assert latest()["level"] == "WARN" and latest()["message"] == status.message
    assert all(len(a.status) == 1 for a in arrays)
    # garbage on `episode` is refused too, and the node is still up
    pub_episode.publish(String(data="{not json"))
    ros_node.spin_until(lambda: latest().get("refused", {}).get("bad_episode_event") == 1)
    assert observer.popen.poll() is None
    assert observer.stop() == 0
    _, err = observer.output()
    for reason in ("not_finite", "off_grid", "wrong_frame", "out_of_order"):
        assert f"refused ({reason})" in err
    assert "off the 6x5 grid" in err
    assert "repeated" not in err and "off_center" not in err  # dwelling and the band are silent


def test_planner_refuses_unknown_hypothesis_and_keeps_running(ros_node, ros_processes) -> None:
    world = load_world("exp2")
    planner = ros_processes.start("pedirl-planner", ros_args=["-r", f"__ns:={NS}", "-p", "step_period:=0.01"])
    episodes = ros_node.collect(String, f"{NS}/episode", STREAM)
    poses = ros_node.collect(PoseStamped, f"{NS}/pose", STREAM)
    diagnostics = ros_node.collect(String, f"{NS}/status", STATUS)
    arrays = ros_node.collect(DiagnosticArray, "/diagnostics", STREAM)
    reward = ros_node.node.create_publisher(String, f"{NS}/reward", STREAM)
    ros_node.wait_subscribers(reward)
    for topic in ("episode", "pose", "status"):
        ros_node.wait_matched(f"{NS}/{topic}")
    ros_node.spin_until(lambda: _node_statuses(arrays, f"{NS}/planner"), what="the planner's /diagnostics")
    first = _node_statuses(arrays, f"{NS}/planner")[0]
    assert first.level == DiagnosticStatus.OK and first.message == "ok" and _values(first)["refused"] == "0"
    for garbage in ("nope", "", "\x00\xff" * 100):
        reward.publish(String(data=garbage))

    def refused() -> int:
        return json.loads(diagnostics[-1].data)["refused"].get("unknown_hypothesis", 0) if diagnostics else 0

    ros_node.spin_until(lambda: refused() == 3, what="3 refused rewards")
    ros_node.spin_for(0.3)
    assert episodes == [] and poses == []
    assert json.loads(diagnostics[-1].data)["level"] == "WARN"
    ros_node.spin_until(lambda: any(_values(s).get("refused.unknown_hypothesis") == "3"
                                    for s in _node_statuses(arrays, f"{NS}/planner")),
                        what="the planner's /diagnostics status to count 3 refusals")
    last = _node_statuses(arrays, f"{NS}/planner")[-1]
    assert last.level == DiagnosticStatus.WARN and "unknown_hypothesis (3)" in last.message
    assert last.hardware_id == "pedirl_ros" and _values(last)["world"] == "exp2"
    reward.publish(String(data="oox"))
    ros_node.spin_until(lambda: any(json.loads(m.data)["event"] == "end" for m in episodes), what="an episode")
    assert planner.stop(signal.SIGTERM) == 0
    _, err = planner.output()
    assert "'nope' is not a hypothesis of world exp2; valid: " + ", ".join(world.hypotheses) in err


@pytest.mark.parametrize("script", ["pedirl-planner", "pedirl-observer"])
def test_broken_world_parameter_exits_with_one_line(ros_processes, tmp_path, script) -> None:
    broken = tmp_path / "broken.yaml"
    broken.write_text("name: broken\ngrid: |\n  . y\n  . . .\nlegend: {'.': white, y: {absorbing: true}}\n")
    for world, needle in ((str(broken), "ragged row"), ("no_such_world", "unknown world 'no_such_world'")):
        proc = ros_processes.start(script, ros_args=["-p", f"world:={world}"])
        assert proc.wait() == 2
        _, err = proc.output()
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1, err
        assert needle in lines[0] and "world" in lines[0]
        assert "Traceback" not in err


def test_parameter_out_of_range_exits_with_one_line(ros_processes) -> None:
    proc = ros_processes.start("pedirl-planner", ros_args=["-p", "lambda:=-1.0"])
    assert proc.wait() == 2
    _, err = proc.output()
    assert "lambda" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_sim_reports_ignored_plans_on_diagnostics(ros_node, ros_processes) -> None:
    """The simulated robot's health: OK, then WARN with refused.empty_plan after an empty plan."""
    from nav_msgs.msg import Path

    sim = ros_processes.start("pedirl-sim", ros_args=["-r", f"__ns:={NS}"])
    arrays = ros_node.collect(DiagnosticArray, "/diagnostics", STREAM)
    plan = ros_node.node.create_publisher(Path, f"{NS}/plan", LATCHED)
    ros_node.spin_until(lambda: _node_statuses(arrays, f"{NS}/sim"), what="the sim's /diagnostics")
    first = _node_statuses(arrays, f"{NS}/sim")[0]
    assert first.level == DiagnosticStatus.OK and _values(first)["plans"] == "0"
    ros_node.wait_subscribers(plan)
    plan.publish(Path())
    ros_node.spin_until(lambda: any(_values(s).get("refused.empty_plan") == "1"
                                    for s in _node_statuses(arrays, f"{NS}/sim")), what="the refused plan")
    assert _node_statuses(arrays, f"{NS}/sim")[-1].level == DiagnosticStatus.WARN
    assert sim.stop() == 0
