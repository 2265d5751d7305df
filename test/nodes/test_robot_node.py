"""The observer node watching a robot: Odometry at 50 Hz over best-effort QoS, robot-driven episodes, ~/reset.

A robot's odometry (continuous motion with rounded corners, noise, dwelling at both ends) is published from
this test process; with no planner the observer starts the episode at the first accepted pose, ends it in
the goal, and its final belief must equal the discrete episode's (core.observation.ObserverModel on the
same cells). Then `~/reset` (std_srvs/Trigger) starts a second episode on another path.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

import itertools
import signal

from nav_msgs.msg import Odometry
from rcl_interfaces.srv import GetParameters
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger
from support.motion import render
from support.qos import LATCHED, STATUS, STREAM

from pedirl_ros.core.observation import ObserverConfig, ObserverModel
from pedirl_ros.core.world import GridFrame, load_world

pytestmark = pytest.mark.ros

NS = "/rb"
RATE_HZ = 50.0
SENSOR = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT)
GRID = GridFrame(0.5, 2.0, -1.0, 0.3)
"""Not the default placement: 0.5 m cells, the grid's corner at (2, -1) m, turned by 0.3 rad."""

FIRST = [(0, 2), (1, 2), (1, 3), (2, 3), (3, 3), (4, 3), (4, 2), (5, 2)]
SECOND = [(0, 2), (0, 1), (0, 0), (1, 0), (2, 0), (3, 0), (4, 0), (4, 1), (5, 1), (5, 2)]


def odometry(x: float, y: float, stamp_ns: int) -> Odometry:
    msg = Odometry()
    msg.header.frame_id = "map"
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.child_frame_id = "base_link"
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    msg.pose.pose.orientation.w = 1.0
    msg.pose.covariance = [0.0009 if i in (0, 7) else 0.0 for i in range(36)]
    return msg


def discrete_final(world, cells) -> np.ndarray:
    model = ObserverModel(world, ObserverConfig())
    states = np.array([world.state(c) for c in cells])
    actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
    return model.posterior_path(states, actions)[-1]


def test_odometry_stream_ends_with_the_discrete_belief_and_reset_starts_anew(ros_node, ros_processes) -> None:
    world = load_world("exp2")
    observer = ros_processes.start("pedirl-observer", ros_args=[
        "-r", f"__ns:={NS}", "-p", "pose_type:=odometry", "-p", "pose_qos:=best_effort",
        "-p", f"cell_size:={GRID.cell_size}", "-p", f"grid_origin:=[{GRID.origin_x}, {GRID.origin_y}, {GRID.yaw}]"])
    node = ros_node.node
    pub = node.create_publisher(Odometry, f"{NS}/pose", SENSOR)
    beliefs = ros_node.collect(Float64MultiArray, f"{NS}/belief", STREAM)
    estimates = ros_node.collect(String, f"{NS}/estimate", STREAM)
    events = ros_node.collect(String, f"{NS}/observed_episode", LATCHED)
    status = ros_node.collect(String, f"{NS}/status", STATUS)
    reset = node.create_client(Trigger, f"{NS}/observer/reset")
    ros_node.wait_subscribers(pub)
    for topic in ("belief", "estimate", "observed_episode", "status"):
        ros_node.wait_matched(f"{NS}/{topic}")
    # Both sides of each match: a reliable volatile message written before the observer's writer has matched
    # this node's reader never reaches it, and the writer's side can complete a few 100 ms after ours.
    ros_node.spin_until(lambda: status and all(json.loads(status[-1].data)["subscribers"].get(t, 0) >= 1
                                               for t in ("belief", "estimate", "observed_episode")),
                        what="the observer's writers to match this node")
    ros_node.spin_until(lambda: reset.service_is_ready(), what="the ~/reset service")
    rng = np.random.default_rng(7)
    clock = [1_000_000_000]

    def drive(cells) -> None:
        # 1.5 cells per second at 50 Hz, corners rounded by 0.3 cell, noise up to 0.12 cell (6 cm)
        points = render(cells, GRID, spacing=0.03, radius=0.3, noise=0.12, drop=0.0, rng=rng, dwell=25,
                        rate=RATE_HZ)
        for x, y, _ in points:
            clock[0] += int(1e9 / RATE_HZ)
            pub.publish(odometry(x, y, clock[0]))
            ros_node.spin_for(1.0 / RATE_HZ)

    def refused() -> dict:
        return json.loads(status[-1].data).get("refused", {}) if status else {}

    drive(FIRST)
    n_first = len(FIRST) - 1
    ros_node.spin_until(lambda: estimates and json.loads(estimates[-1].data).get("ended"), 30.0,
                        "the observer to see the goal")
    got = [json.loads(m.data) for m in estimates]
    # Best effort on one host loses nothing here; had it lost a position, the fill would cover it.
    assert [e["cell"] for e in got] == [list(c) for c in FIRST[1:]]
    assert [e["step"] for e in got] == list(range(1, n_first + 1))
    assert {e["episode"] for e in got} == {1} and got[0]["source"] == "robot"
    np.testing.assert_allclose(beliefs[-1].data, discrete_final(world, FIRST), rtol=0, atol=1e-12)
    first_event = json.loads(events[0].data)
    assert (first_event["event"], first_event["episode"], first_event["why"]) == ("start", 1, "first position")
    # a subscriber that joins once the episode runs still gets its start (latched)
    late: list = []
    node.create_subscription(String, f"{NS}/observed_episode", late.append, LATCHED)
    ros_node.spin_until(lambda: late, what="the start event for a late subscriber")
    assert late[0].data == events[0].data
    ros_node.spin_for(0.5)
    assert refused() == {}  # dwelling, noise and corners: not one refusal

    # leaving the goal after the episode ended is refused (counted), then ~/reset starts episode 2
    drive([(5, 2), (5, 1)])
    ros_node.spin_until(lambda: refused().get("after_absorbing", 0) >= 1, 30.0, "an after_absorbing refusal")
    future = reset.call_async(Trigger.Request())
    ros_node.spin_until(future.done, what="the reset reply")
    assert future.result().success
    ros_node.spin_until(lambda: len(events) >= 2, what="the reset's start event")
    assert json.loads(events[-1].data)["why"] == "reset"
    n_before = len(estimates)
    drive(SECOND)
    ros_node.spin_until(lambda: len(estimates) > n_before and json.loads(estimates[-1].data).get("ended"), 30.0,
                        "the second episode's goal")
    second = [json.loads(m.data) for m in estimates[n_before:]]
    assert [e["cell"] for e in second] == [list(c) for c in SECOND[1:]]
    assert {e["episode"] for e in second} == {2}
    np.testing.assert_allclose(beliefs[-1].data, discrete_final(world, SECOND), rtol=0, atol=1e-12)

    # bad odometry: each refused and counted, the node alive
    before = dict(refused())
    bad_cov = odometry(*GRID.cell_center((5, 2)), clock[0] + 10_000_000)
    bad_cov.pose.covariance[7] = float("nan")
    bad_yaw = odometry(*GRID.cell_center((5, 2)), clock[0] + 20_000_000)
    bad_yaw.pose.pose.orientation.z = float("inf")
    wrong_frame = odometry(*GRID.cell_center((5, 2)), clock[0] + 30_000_000)
    wrong_frame.header.frame_id = "odom"
    off_grid = odometry(*GRID.grid_to_point(-3.0, 1.5), clock[0] + 40_000_000)
    backwards = odometry(*GRID.cell_center((5, 2)), clock[0] - 10_000_000_000)
    for msg in (bad_cov, bad_yaw, wrong_frame, off_grid, backwards):
        pub.publish(msg)
        ros_node.spin_for(0.05)
    expected = {reason: before.get(reason, 0) + 1
                for reason in ("bad_covariance", "not_finite", "wrong_frame", "off_grid", "out_of_order")}
    ros_node.spin_until(lambda: all(refused().get(k) == v for k, v in expected.items()), 30.0,
                        f"refusals {expected}")
    # spun by the events executor: its parameter services answer, and SIGTERM ends it cleanly
    params = node.create_client(GetParameters, f"{NS}/observer/get_parameters")
    ros_node.spin_until(params.service_is_ready, what="the parameter service")
    future = params.call_async(GetParameters.Request(names=["pose_type", "pose_qos"]))
    ros_node.spin_until(future.done, what="the parameters")
    assert [v.string_value for v in future.result().values] == ["odometry", "best_effort"]
    assert observer.popen.poll() is None
    assert observer.stop(signal.SIGTERM) == 0
    assert "Traceback" not in observer.output()[1]


def test_plan_is_a_nav_path_of_cell_centres_headings_and_spaced_stamps() -> None:
    from pedirl_ros.nodes.conversions import nav_path

    world = load_world("exp2")
    cells = [(0, 2), (1, 2), (1, 3), (0, 3)]
    states = np.array([world.state(c) for c in cells])
    path = nav_path(world, states, GRID, "map", 5_000_000_000, 0.25)
    assert path.header.frame_id == "map" and len(path.poses) == len(cells)
    for k, (pose, cell) in enumerate(zip(path.poses, cells, strict=True)):
        assert (pose.pose.position.x, pose.pose.position.y) == pytest.approx(GRID.cell_center(cell))
        assert pose.header.stamp.sec * 10**9 + pose.header.stamp.nanosec == 5_000_000_000 + k * 250_000_000
    yaws = [2 * np.arctan2(p.pose.orientation.z, p.pose.orientation.w) for p in path.poses]
    # along +x, +y, -x, and the last along the move into it (-x); all turned by the grid's yaw
    expected = [0.0, np.pi / 2, np.pi, np.pi]
    for got, want in zip(yaws, expected, strict=True):
        assert np.cos(got - (want + GRID.yaw)) == pytest.approx(1.0)


def test_pre_serialized_belief_and_estimate_are_the_messages() -> None:
    """What the observer publishes as bytes deserializes (rclpy) to the messages it describes."""
    from rclpy.serialization import deserialize_message

    from pedirl_ros.nodes import conversions

    for n in (1, 3, 8):
        posterior = np.random.default_rng(n).dirichlet(np.ones(n))
        got = deserialize_message(conversions.belief_bytes(posterior.tolist()), Float64MultiArray)
        assert got == conversions.belief_array(posterior)
    payload = {"episode": 2, "source": "robot", "cell": [1, 2], "hypothesis": "ünï", "probability": 0.25}
    got = deserialize_message(conversions.json_bytes(payload), String)
    assert got == conversions.json_string(payload) and json.loads(got.data) == payload


def test_an_rclpy_without_the_events_executor_spins_with_the_default_one(monkeypatch) -> None:
    import sys

    from pedirl_ros.nodes.common import make_executor

    class RobotStreamNode:
        events_executor = True

    default = object()
    monkeypatch.setitem(sys.modules, "rclpy.experimental", None)  # import fails, as on an older rclpy
    assert make_executor(RobotStreamNode(), lambda: default) is default
    assert make_executor(object(), lambda: default) is default


def test_an_incompatible_publisher_on_a_robots_stream_is_named_in_the_log(ros_node, ros_processes) -> None:
    """The robot's stream is taken on the observer's own thread, its QoS events still by the executor: a
    best-effort Odometry publisher on a reliable `pose` gets rclpy's incompatible-QoS warning; SIGINT ends it."""
    observer = ros_processes.start("pedirl-observer", ros_args=[
        "-r", f"__ns:={NS}", "-p", "pose_type:=odometry", "-p", "pose_qos:=reliable"])
    status = ros_node.collect(String, f"{NS}/status", STATUS)
    ros_node.spin_until(lambda: bool(status), what="the observer's status")
    ros_node.node.create_publisher(Odometry, f"{NS}/pose", SENSOR)

    def warned() -> bool:
        return "offering incompatible QoS" in observer.output()[1] + observer.output()[0]

    ros_node.spin_until(warned, what="the incompatible-QoS warning")
    assert observer.stop() == 0


def test_an_amcl_pose_stream_ends_with_the_discrete_belief(ros_node, ros_processes) -> None:
    """geometry_msgs/PoseWithCovarianceStamped (amcl's `amcl_pose`) over the default reliable QoS at 20 Hz:
    the same steps and final belief as the discrete episode; a NaN covariance is refused and counted."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped

    world = load_world("exp2")
    ros_processes.start("pedirl-observer", ros_args=[
        "-r", f"__ns:={NS}", "-p", "pose_type:=pose_with_covariance",
        "-p", f"cell_size:={GRID.cell_size}", "-p", f"grid_origin:=[{GRID.origin_x}, {GRID.origin_y}, {GRID.yaw}]"])
    node = ros_node.node
    pub = node.create_publisher(PoseWithCovarianceStamped, f"{NS}/pose", 100)
    beliefs = ros_node.collect(Float64MultiArray, f"{NS}/belief", STREAM)
    estimates = ros_node.collect(String, f"{NS}/estimate", STREAM)
    status = ros_node.collect(String, f"{NS}/status", STATUS)
    diagnostics = ros_node.collect(DiagnosticArray, "/diagnostics", 100)
    ros_node.wait_subscribers(pub)
    for topic in ("belief", "estimate", "status"):
        ros_node.wait_matched(f"{NS}/{topic}")
    ros_node.spin_until(lambda: status and all(json.loads(status[-1].data)["subscribers"].get(t, 0) >= 1
                                               for t in ("belief", "estimate")),
                        what="the observer's writers to match this node")

    def amcl(x: float, y: float, stamp_ns: int) -> PoseWithCovarianceStamped:
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = "map"
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.w = 1.0
        msg.pose.covariance = [0.01 if i in (0, 7, 35) else 0.0 for i in range(36)]
        return msg

    rate, stamp = 20.0, 1_000_000_000
    points = render(FIRST, GRID, spacing=0.06, radius=0.3, noise=0.1, drop=0.0,
                    rng=np.random.default_rng(3), dwell=10, rate=rate)
    for x, y, _ in points:
        stamp += int(1e9 / rate)
        pub.publish(amcl(x, y, stamp))
        ros_node.spin_for(1.0 / rate)
    ros_node.spin_until(lambda: estimates and json.loads(estimates[-1].data).get("ended"), 30.0,
                        "the observer to see the goal")
    assert [json.loads(m.data)["cell"] for m in estimates] == [list(c) for c in FIRST[1:]]
    np.testing.assert_allclose(beliefs[-1].data, discrete_final(world, FIRST), rtol=0, atol=1e-12)
    bad = amcl(*GRID.cell_center((5, 2)), stamp + 50_000_000)
    bad.pose.covariance[35] = float("nan")
    pub.publish(bad)
    ros_node.spin_until(lambda: json.loads(status[-1].data).get("refused", {}).get("bad_covariance") == 1, 30.0,
                        "the bad_covariance refusal")
    # one health timer at 1 Hz: the /diagnostics array keeps coming, and carries the refusal
    def ours() -> list:
        return [a.status[0] for a in diagnostics if a.status and a.status[0].name == f"{NS}/observer"]

    seen = len(ours())
    ros_node.spin_until(lambda: len(ours()) >= seen + 2, 30.0, "two more DiagnosticArrays")
    last = ours()[-1]
    assert {kv.key: kv.value for kv in last.values}.get("refused.bad_covariance") == "1"
