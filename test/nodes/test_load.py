"""Load: 100 episodes back to back at a step period of 1 ms through planner, observer and
recorder processes. No belief may be missing, every belief equals the core's batch posterior, the
recording holds every pose and belief, and the resident memory of each node grows by less than 20 MB
between episode 10 and episode 100. (The 1,000-episode memory figure is benchmarks/bench_memory.py.)

Network safety: LOCALHOST discovery, a random domain id and ROS_LOG_DIR under tmp (the `ros_env` fixture).
"""

from __future__ import annotations

import itertools
import json
import math
import signal
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from geometry_msgs.msg import PoseStamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String
from support.qos import STATUS

from pedirl_ros.bag.contract import EpisodeStream
from pedirl_ros.bag.reader import BagReader
from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.world import load_world

pytestmark = pytest.mark.ros

N_EPISODES = 100
WARM = 10
MAX_GROWTH_MB = 20.0
DEEP = QoSProfile(depth=20_000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


def rss_mb(pid: int) -> float:
    """Resident set size of a process from /proc (MB)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise AssertionError(f"no VmRSS for pid {pid}")


def test_100_episodes_at_1ms_no_belief_missing(ros_processes, ros_node, tmp_path: Path) -> None:
    ns = "/ld"
    common = ["-r", f"__ns:={ns}"]
    out = tmp_path / "load.mcap"
    nodes = {
        "recorder": ros_processes.start("pedirl-recorder", ros_args=[*common, "-p", f"output:={out}"]),
        "observer": ros_processes.start("pedirl-observer", ros_args=common),
        "planner": ros_processes.start("pedirl-planner", ros_args=[*common, "-p", "step_period:=0.001",
                                                                   "-p", "selection:=sample", "-p", "seed:=11"]),
    }
    node = ros_node.node
    episodes = ros_node.collect(String, f"{ns}/episode", DEEP)
    beliefs = ros_node.collect(Float64MultiArray, f"{ns}/belief", DEEP)
    estimates = ros_node.collect(String, f"{ns}/estimate", DEEP)
    poses = ros_node.collect(PoseStamped, f"{ns}/pose", DEEP)
    diagnostics = ros_node.collect(String, f"{ns}/status", STATUS)
    reward = node.create_publisher(String, f"{ns}/reward", DEEP)

    def alive() -> bool:
        for name, proc in nodes.items():
            assert proc.popen.poll() is None, f"{name} exited: {proc.output()[1][-2000:]}"
        return True

    def subscribed(topic: str, who: str) -> bool:
        return who in {i.node_name for i in node.get_subscriptions_info_by_topic(f"{ns}/{topic}")}

    def observer_sees_planner() -> bool:
        for msg in diagnostics:
            data = json.loads(msg.data)
            if data.get("node") == f"{ns}/observer" and data.get("planner_hypotheses"):
                return True
        return False

    ros_node.wait_subscribers(reward, 2)  # the planner and the recorder (it records `reward` too)
    ros_node.spin_until(lambda: alive() and all(subscribed(t, "recorder") for t in ("pose", "belief", "episode"))
                        and subscribed("pose", "observer") and observer_sees_planner(), 120.0,
                        "observer and recorder to discover the planner")
    ros_node.spin_for(1.0)  # margin for the remaining endpoint matches (see test_crash.py)
    world = load_world("exp2")

    def ends() -> list[dict]:
        return [e for e in map(lambda m: json.loads(m.data), episodes) if e["event"] == "end"]

    def run(n_total: int) -> None:
        def done() -> bool:
            alive()
            finished = ends()
            return len(finished) >= n_total and len(beliefs) >= sum(e["n_steps"] for e in finished)

        try:
            ros_node.spin_until(done, 300.0, f"{n_total} episodes and all their beliefs")
        except AssertionError as exc:
            last = [m.data for m in diagnostics if f'"{ns}/observer"' in m.data][-1:]
            raise AssertionError(f"{exc}: {len(ends())} ended, {len(beliefs)} beliefs; observer {last}; "
                                 f"{nodes['observer'].output()[1][-1500:]}") from None
        ros_node.spin_for(0.5)

    for k in range(WARM):
        reward.publish(String(data=world.hypotheses[k % world.n_hypotheses]))
    run(WARM)
    rss_warm = {name: rss_mb(proc.popen.pid) for name, proc in nodes.items()}
    for k in range(WARM, N_EPISODES):
        reward.publish(String(data=world.hypotheses[k % world.n_hypotheses]))
    run(N_EPISODES)
    rss_end = {name: rss_mb(proc.popen.pid) for name, proc in nodes.items()}

    # No belief missing, none extra; each episode's beliefs are the batch posterior of its own poses.
    finished = ends()
    n_steps = [e["n_steps"] for e in finished]
    assert [e["episode"] for e in finished] == list(range(1, N_EPISODES + 1))
    assert len(beliefs) == sum(n_steps) == len(estimates)
    assert len(poses) == sum(n + 1 for n in n_steps)
    log_pi = doing_log_policy(value_iteration(world), 2.0)
    log_prior = log_prior_from(None, world.n_hypotheses)
    offset_pose = offset_belief = 0
    for k, n in enumerate(n_steps):
        cells = [(math.floor(p.pose.position.x), math.floor(p.pose.position.y))
                 for p in poses[offset_pose: offset_pose + n + 1]]
        states = np.array([world.state(c) for c in cells])
        actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
        assert cells[0] == world.cell(world.start)
        for t in range(1, n + 1):
            expected = np.exp(batch_log_posterior(log_pi, states[:t], actions[:t], log_prior))
            np.testing.assert_allclose(beliefs[offset_belief + t - 1].data, expected, rtol=0, atol=1e-9)
        steps = [json.loads(m.data) for m in estimates[offset_belief: offset_belief + n]]
        assert [s["step"] for s in steps] == list(range(1, n + 1))
        assert {s["episode"] for s in steps} == {k + 1}
        offset_pose += n + 1
        offset_belief += n

    assert nodes["recorder"].stop(signal.SIGINT, 60) == 0
    reader = BagReader(out)
    assert reader.complete
    counts: dict[str, int] = {}
    for m in reader.messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
    assert counts[f"{ns}/pose"] == len(poses) and counts[f"{ns}/belief"] == len(beliefs)
    # Read back as `pedirl analyze` reads it: every episode has its own beliefs, in order, although at 1 ms
    # per step the observer's output of an episode is often recorded after the next episodes began.
    rebuilt = list(EpisodeStream(BagReader(out)))
    assert [e.episode_id for e in rebuilt] == [str(k) for k in range(1, N_EPISODES + 1)]
    offset_belief = 0
    for episode, n in zip(rebuilt, n_steps, strict=True):
        np.testing.assert_array_equal(episode.belief, [m.data for m in beliefs[offset_belief: offset_belief + n]])
        assert episode.belief_steps.tolist() == list(range(1, n + 1))
        offset_belief += n

    observer_diag = [d for d in (json.loads(m.data) for m in diagnostics) if d.get("node") == f"{ns}/observer"][-1]
    print(f"load: {N_EPISODES} episodes, {sum(n_steps)} steps at 1 ms; observer held {observer_diag['reordered']} "
          f"messages out of turn, resynced {observer_diag['resynced']}; RSS (MB) after {WARM} / {N_EPISODES}: "
          + ", ".join(f"{k} {rss_warm[k]:.1f} / {rss_end[k]:.1f}" for k in nodes))
    assert observer_diag["resynced"] == 0  # nothing was lost on the way
    for name in nodes:
        assert rss_end[name] - rss_warm[name] < MAX_GROWTH_MB, (name, rss_warm[name], rss_end[name])
