"""Topic fuzzing against running planner and observer processes.

From this test process (another OS process than the nodes): garbage and empty strings on `reward`,
NaN / inf / huge / off-grid poses, wrong frames, jumps, out-of-order stamps,
malformed `episode` and `hypotheses` JSON, and bursts of 10,000 messages. The nodes must stay up, count
every refusal by reason (diagnostics topic, estimate JSON), warn rate-limited, and then still produce the
right beliefs (the core's batch posterior) for a valid demonstration.

Network safety: LOCALHOST discovery and a random domain id from the `ros_env` fixture; bounded counts.
"""

from __future__ import annotations

import itertools
import json
import math
import time

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from geometry_msgs.msg import PoseArray, PoseStamped
from rclpy.duration import Duration
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String
from support.qos import LATCHED, STATUS

from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.world import load_world

pytestmark = pytest.mark.ros

NS = "/fz"
CELL = 0.5
"""cell_size of both nodes: not 1, so that huge coordinates overflow when divided by it."""
BURST = 10_000
STREAM = QoSProfile(depth=BURST, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


def pose(x: float, y: float, stamp_ns: int, *, frame: str = "map", z: float = 0.0, w: float = 1.0) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = float(x), float(y), float(z)
    msg.pose.orientation.w = float(w)
    return msg


def at(cell: tuple[int, int], stamp_ns: int, **kw) -> PoseStamped:
    return pose((cell[0] + 0.5) * CELL, (cell[1] + 0.5) * CELL, stamp_ns, **kw)


def parse(msg: String) -> dict:
    try:
        data = json.loads(msg.data)
    except (ValueError, RecursionError):  # the fuzz's own malformed events
        return {}
    return data if isinstance(data, dict) else {}


class Clock:
    """Strictly increasing stamps (ns), so that only the out-of-order case goes backwards."""

    def __init__(self) -> None:
        self.t = time.time_ns()

    def __call__(self) -> int:
        self.t += 1_000_000
        return self.t


def test_nodes_survive_fuzzing_and_count_refusals(ros_processes, ros_node) -> None:
    common = ["-r", f"__ns:={NS}", "-p", f"cell_size:={CELL}"]
    planner = ros_processes.start("pedirl-planner", ros_args=[*common, "-p", "step_period:=0.02",
                                                             "-p", "selection:=best"])
    # max_fill 1: every non-adjacent move is a jump (gap fills have their own tests in test_observation.py)
    observer = ros_processes.start("pedirl-observer", ros_args=[*common, "-p", "max_fill:=1"])
    node = ros_node.node
    pub_reward = node.create_publisher(String, f"{NS}/reward", STREAM)
    pub_pose = node.create_publisher(PoseStamped, f"{NS}/pose", STREAM)
    pub_episode = node.create_publisher(String, f"{NS}/episode", STREAM)
    # Garbage on `hypotheses` too: its publisher must be transient_local like the planner's.
    pub_hyp = node.create_publisher(String, f"{NS}/hypotheses", LATCHED)
    diagnostics = ros_node.collect(String, f"{NS}/status", STATUS)
    beliefs = ros_node.collect(Float64MultiArray, f"{NS}/belief", STREAM)
    estimates = ros_node.collect(String, f"{NS}/estimate", STREAM)
    episodes = ros_node.collect(String, f"{NS}/episode", STREAM)
    trajectories = ros_node.collect(PoseArray, f"{NS}/trajectory", LATCHED)
    ros_node.wait_subscribers(pub_reward)
    ros_node.wait_subscribers(pub_pose)
    ros_node.wait_subscribers(pub_episode, 2)  # observer and our own collector
    ros_node.wait_subscribers(pub_hyp)

    def diag(name: str) -> dict:
        for msg in reversed(diagnostics):
            data = json.loads(msg.data)
            if data.get("node") == f"{NS}/{name}":
                return data
        return {}

    def refused(name: str) -> dict[str, int]:
        return dict(diag(name).get("refused", {}))

    def alive() -> None:
        for proc in (planner, observer):
            if proc.popen.poll() is not None:
                raise AssertionError(f"{proc.name} exited with {proc.popen.returncode}: {proc.output()[1][-3000:]}")

    def wait_refused(name: str, expected: dict[str, int], what: str) -> None:
        def done() -> bool:
            alive()
            return refused(name) == expected

        try:
            ros_node.spin_until(done, 90.0, f"{name} refusals {expected} ({what})")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; last seen {refused(name)}") from None

    ros_node.spin_until(lambda: diag("observer") and diag("planner"), 60.0, "diagnostics of both nodes")
    clock = Clock()
    expected_obs: dict[str, int] = {}
    expected_plan: dict[str, int] = {}

    def expect(table: dict[str, int], reason: str, n: int = 1) -> None:
        table[reason] = table.get(reason, 0) + n

    # ---- stateless pose refusals
    huge = 1.7e308
    cases = [
        ("not_finite", pose(math.nan, 1.0, clock())), ("not_finite", pose(1.0, math.inf, clock())),
        ("not_finite", pose(-math.inf, -math.inf, clock())), ("not_finite", at((0, 2), clock(), z=math.nan)),
        ("not_finite", at((0, 2), clock(), w=math.inf)),
        ("off_grid", pose(-0.25, 0.25, clock())), ("off_grid", pose(0.25, 1e9, clock())),
        ("off_grid", pose(huge, huge, clock())), ("off_grid", pose(-huge, 0.25, clock())),
        ("off_grid", pose(3.2, 0.25, clock())),
        ("wrong_frame", at((0, 2), clock(), frame="odom")), ("wrong_frame", at((0, 2), clock(), frame="")),
        ("wrong_frame", at((0, 2), clock(), frame="m" * 5000)),
    ]
    for reason, msg in cases:
        pub_pose.publish(msg)
        expect(expected_obs, reason)
    wait_refused("observer", expected_obs, "stateless pose refusals")

    # ---- near-misses that are not refusals: within the entry margin of the grid's edge, dwelling
    for msg in (pose(3.05, 0.25, clock()), pose(-0.05, 0.25, clock()), at((0, 2), clock()), at((0, 2), clock())):
        pub_pose.publish(msg)
    ros_node.spin_for(0.3)
    wait_refused("observer", expected_obs, "silent near-misses")

    # ---- stateful pose refusals: each after a `start` event (without n_steps: nothing is counted)
    end = String(data=json.dumps({"event": "start", "episode": 0}))
    sequences = [
        ("jump", [at((0, 2), clock()), at((3, 2), clock())]),
        ("jump", [at((0, 2), clock()), at((1, 3), clock())]),  # diagonal
        ("after_absorbing", [at((5, 2), clock()), at((4, 2), clock())]),
    ]
    def start_event() -> None:
        """A `start` the observer holds before the poses that follow: acknowledged by its reader before any
        of them is sent (across topics DDS keeps no order; an executor round takes `episode` first)."""
        pub_episode.publish(end)
        assert pub_episode.wait_for_all_acked(Duration(seconds=30))

    for reason, msgs in sequences:
        start_event()
        for msg in msgs:
            pub_pose.publish(msg)
        expect(expected_obs, reason)
        wait_refused("observer", expected_obs, reason)
    start_event()
    t = clock()
    pub_pose.publish(at((0, 2), t))
    pub_pose.publish(at((1, 2), t - 1_000_000_000))
    expect(expected_obs, "out_of_order")
    wait_refused("observer", expected_obs, "out_of_order")

    # ---- malformed JSON on `episode` and `hypotheses`
    deep = "[" * 200_000 + "]" * 200_000  # a RecursionError in json.loads
    for text in ["", "garbage", "[1, 2]", "{}", "null", "42", '"start"', '{"event": "middle"}',
                 '{"event": [1]}', "{" * 1000, deep, '{"event": "start", "episode": NaN}',
                 '{"event": "start", "episode": Infinity}', '{"event": "start", "episode": 1e999}',
                 '{"event": "start", "episode": -Infinity}', '{"event": "start", "episode": 1.5}',
                 '{"event": "start", "episode": 1, "n_steps": 1000000000000}',
                 '{"event": "start", "episode": 1, "n_steps": -1}', '{"event": "start", "start_cell": ' + deep + "}",
                 '{"event": "start", "episode": ' + "9" * 5000 + "}"]:
        pub_episode.publish(String(data=text))
        expect(expected_obs, "bad_episode_event")
    for text in ["", "{]", '{"hypotheses": 5}', "[]", '{"hypotheses": "abc"}', '{"hypotheses": [NaN]}', deep,
                 '{"hypotheses": [' + deep + "]}", '{"hypotheses": [1, 2]}', '{"hypotheses": []}']:
        pub_hyp.publish(String(data=text))
        expect(expected_obs, "bad_hypotheses")
        # latched, depth 1: the next message would replace this one before the observer takes it
        wait_refused("observer", expected_obs, f"bad hypotheses {text[:30]!r}")

    # ---- garbage on `reward`: each refused by the planner, which names the valid hypotheses
    for text in ["", " ", "OXO", "oxo oxo", "no such reward", "\u2603\u00e9", "x" * 100_000, "\t\n", "{}"]:
        pub_reward.publish(String(data=text))
        expect(expected_plan, "unknown_hypothesis")
    wait_refused("planner", expected_plan, "garbage rewards")

    # ---- bursts of 10,000 messages on `pose` and on `reward`, each followed by a message that shows when the
    # node has taken everything before it (one topic, one writer: in order; keep-last drops only older ones)
    for i in range(BURST):
        pub_pose.publish(pose(math.nan, 0.0, clock()) if i % 2 else pose(-1.0 - i, 0.25, clock()))
    pub_pose.publish(at((0, 2), clock(), frame="odom"))
    for i in range(BURST):
        pub_reward.publish(String(data=f"garbage {i}"))
    ros_node.spin_until(lambda: refused("observer").get("wrong_frame", 0) > expected_obs["wrong_frame"], 120.0,
                        "the observer to reach the end of the pose burst")
    expect(expected_obs, "wrong_frame")
    assert observer.popen.poll() is None, observer.output()[1][-2000:]
    obs_counts = refused("observer")
    burst_pose = (obs_counts["not_finite"] - expected_obs["not_finite"]
                  + obs_counts["off_grid"] - expected_obs["off_grid"])
    # Every burst message that reached the observer was counted, none twice; the others reasons did not move.
    assert 0 < burst_pose <= BURST
    for reason, n in expected_obs.items():
        if reason not in ("not_finite", "off_grid"):
            assert obs_counts[reason] == n, reason
    # Rate-limited warnings: far fewer log lines than refusals.
    _, obs_err = observer.output()
    obs_lines = sum("refused (" in line for line in obs_err.splitlines())
    assert obs_lines < 200 < sum(obs_counts.values()), obs_lines

    # ---- then a valid demonstration: beliefs equal the core's batch posterior at every step. Its reward
    # comes after the garbage on the same topic: once it is served, the planner has taken every reward.
    n_beliefs = len(beliefs)
    pub_reward.publish(String(data="oxo"))

    def planner_events(kind: str) -> list[dict]:
        """The planner's own episode events (ours, the fuzz, carry no 'request')."""
        return [e for e in map(parse, episodes) if e.get("event") == kind and "request" in e]

    ros_node.spin_until(lambda: planner_events("end"), 120.0, "the valid episode's end")
    ros_node.spin_until(lambda: diag("planner").get("episodes", 0) >= 1, 60.0, "the planner's status after it")
    plan_counts = refused("planner")
    burst_reward = plan_counts["unknown_hypothesis"] - expected_plan["unknown_hypothesis"]
    assert 0 < burst_reward <= BURST  # every burst reward that reached the planner counted, none twice
    print(f"fuzz: burst of {BURST} poses -> {burst_pose} refusals counted; {BURST} rewards -> {burst_reward}")
    _, plan_err = planner.output()
    plan_lines = sum("refused (" in line for line in plan_err.splitlines())
    assert plan_lines < 200 < sum(plan_counts.values()), plan_lines
    assert "valid: ooo, oox, oxo" in plan_err  # the error names the valid hypotheses
    assert "Traceback" not in obs_err and "Traceback" not in plan_err
    start = planner_events("start")[0]
    ros_node.spin_until(lambda: len(beliefs) - n_beliefs >= start["n_steps"], 60.0, "every belief")
    ros_node.spin_for(0.5)
    world = load_world("exp2")
    cells = [(math.floor(p.position.x / CELL), math.floor(p.position.y / CELL)) for p in trajectories[-1].poses]
    states = np.array([world.state(c) for c in cells])
    actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
    log_pi = doing_log_policy(value_iteration(world), 2.0)
    log_prior = log_prior_from(None, world.n_hypotheses)
    got = [np.array(m.data) for m in beliefs[n_beliefs:]]
    assert len(got) == start["n_steps"] == len(actions)
    for t, belief in enumerate(got, start=1):
        expected = np.exp(batch_log_posterior(log_pi, states[:t], actions[:t], log_prior))
        np.testing.assert_allclose(belief, expected, rtol=1e-9, atol=1e-12)
    last = json.loads(estimates[-1].data)
    assert last["step"] == start["n_steps"]
    assert last["refused"] == sum(refused("observer").values())
    assert planner.popen.poll() is None and observer.popen.poll() is None
