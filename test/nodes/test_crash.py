"""Crashes: the recorder killed with SIGKILL mid-run, `pedirl bag recover`, and a planner
killed and restarted while the observer and recorder keep running.

Network safety: LOCALHOST discovery, a random domain id and ROS_LOG_DIR under tmp (the `ros_env` fixture).
"""

from __future__ import annotations

import itertools
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray, PoseStamped
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from std_msgs.msg import Float64MultiArray, String
from support.qos import LATCHED, STATUS, STREAM

from pedirl_ros.bag.cdr import decode_pose_stamped
from pedirl_ros.bag.reader import BagReader
from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.world import load_world

pytestmark = pytest.mark.ros

RATE_HZ = 200
RUN_S = 4.0
EARLY_S = 1.0
"""Messages the recorder had taken more than this long before the kill must be recovered (>= 95% of them)."""


def _pose(index: int, stamp_ns: int) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = "map"
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.pose.position.x = float(index)
    msg.pose.orientation.w = 1.0
    return msg


def _killed_recording(ros_processes, ros_node, out: Path) -> tuple[dict[int, int], int]:
    """Record /cr/pose at RATE_HZ, SIGKILL the recorder mid-stream; (index -> publish ns, taken) where the
    recorder's health had reported the first `taken` poses taken at least EARLY_S before the kill."""
    recorder = ros_processes.start("pedirl-recorder", ros_args=["-r", "__ns:=/cr", "-p", f"output:={out}"])
    health = ros_node.collect(DiagnosticArray, "/diagnostics", 100)
    pub = ros_node.node.create_publisher(PoseStamped, "/cr/pose", STREAM)
    ros_node.wait_subscribers(pub)
    published: dict[int, int] = {}

    def recorded() -> int:
        """Poses the recorder reports taken (its latest health)."""
        for array in reversed(health):
            for status in array.status:
                if status.name == "/cr/recorder":
                    return int({kv.key: kv.value for kv in status.values}.get("recorded./cr/pose", 0))
        return 0

    # Publish for RUN_S; then, still publishing, until the recorder has taken all of those (it may lag on a
    # loaded machine: its promise is about what it has taken), then EARLY_S more, and kill it mid-stream.
    t0 = time.monotonic()
    taken = 0
    taken_at = None
    for index in itertools.count():
        target = t0 + index / RATE_HZ
        while time.monotonic() < target:
            ros_node.executor.spin_once(timeout_sec=max(0.0, target - time.monotonic()))
        now = time.time_ns()
        pub.publish(_pose(index, now))
        published[index] = now
        elapsed = time.monotonic() - t0
        if elapsed >= RUN_S and not taken:
            taken = index + 1
        if taken and taken_at is None and recorded() >= taken:
            taken_at = time.monotonic()
        if taken_at is not None and time.monotonic() - taken_at >= EARLY_S:
            break
        assert elapsed < RUN_S + 120, f"the recorder took {recorded()} of {taken} poses in 120 s"
    assert recorder.popen.poll() is None, recorder.output()[1][-2000:]
    recorder.popen.send_signal(signal.SIGKILL)
    recorder.popen.wait(30)
    assert recorder.popen.returncode == -signal.SIGKILL
    return published, taken


@pytest.fixture
def killed_recording(ros_processes, ros_node, tmp_path: Path):
    out = tmp_path / "killed.mcap"
    published, taken = _killed_recording(ros_processes, ros_node, out)
    return out, published, taken


def test_sigkilled_recorder_keeps_95_percent(killed_recording) -> None:
    out, published, taken = killed_recording
    reader = BagReader(out)
    assert not reader.complete  # no footer: the writer was killed
    recovered = {int(decode_pose_stamped(m.data).x) for m in reader.messages(["/cr/pose"])}
    early = set(range(taken))
    assert len(early) >= RATE_HZ * RUN_S * 0.5  # the publisher did run at about its rate
    fraction = len(early & recovered) / len(early)
    print(f"SIGKILL: {len(early & recovered)} of {len(early)} messages taken > {EARLY_S:g} s before the "
          f"kill recovered ({100 * fraction:.1f}%); {len(recovered)} of {len(published)} in all")
    assert fraction >= 0.95
    assert recovered <= set(published)  # nothing invented


def test_bag_recover_writes_a_complete_indexed_file(killed_recording, tmp_path: Path) -> None:
    out, _, _ = killed_recording
    fixed = tmp_path / "fixed.mcap"
    proc = subprocess.run([sys.executable, "-m", "pedirl_ros.cli.main", "bag", "recover", str(out), str(fixed)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    broken = sorted(int(decode_pose_stamped(m.data).x) for m in BagReader(out).messages(["/cr/pose"]))
    assert BagReader(fixed).complete
    # The mcap library's own indexed reader: summary, chunk indexes, and every message decodes.
    with fixed.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.chunk_indexes, "no chunk index: the file is not indexed"
        assert reader.get_header().profile == "ros2"
        indices = sorted(int(msg.pose.position.x)
                         for _, channel, _, msg in reader.iter_decoded_messages(topics=["/cr/pose"]))
        pose_channels = [c for c in summary.channels.values() if c.topic == "/cr/pose"]
        assert summary.statistics.channel_message_counts[pose_channels[0].id] == len(indices)
    assert indices == broken and len(indices) > 0
    # Refuses to overwrite, with one line and exit 2.
    again = subprocess.run([sys.executable, "-m", "pedirl_ros.cli.main", "bag", "recover", str(out), str(fixed)],
                           capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and len(again.stderr.splitlines()) == 1
    # A truncated copy (cut inside a chunk) still recovers everything before the cut.
    data = out.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    cut_fixed = tmp_path / "cut_fixed.mcap"
    proc = subprocess.run([sys.executable, "-m", "pedirl_ros.cli.main", "bag", "recover", str(cut),
                           str(cut_fixed)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    with cut_fixed.open("rb") as f:
        kept = [int(decode_pose_stamped(m.data).x) for _, _, m in make_reader(f).iter_messages(topics=["/cr/pose"])]
    assert 0 < len(kept) < len(indices)
    assert sorted(kept) == indices[: len(kept)]  # a prefix: what came before the cut


# --------------------------------------------------------------------------- kill and restart


def _events(msgs: list, kind: str) -> list[dict]:
    out = []
    for m in msgs:
        try:
            data = json.loads(m.data)
        except ValueError:
            continue
        if isinstance(data, dict) and data.get("event") == kind:
            out.append(data)
    return out


def test_planner_killed_and_restarted(ros_processes, ros_node, tmp_path: Path) -> None:
    ns = "/kr"
    common = ["-r", f"__ns:={ns}"]
    planner_args = [*common, "-p", "step_period:=0.02", "-p", "selection:=best"]
    out = tmp_path / "restart.mcap"
    recorder = ros_processes.start("pedirl-recorder", ros_args=[*common, "-p", f"output:={out}"])
    observer = ros_processes.start("pedirl-observer", ros_args=common)
    planner = ros_processes.start("pedirl-planner", ros_args=planner_args)
    node = ros_node.node
    pub_reward = node.create_publisher(String, f"{ns}/reward", STREAM)
    episodes = ros_node.collect(String, f"{ns}/episode", STREAM)
    beliefs = ros_node.collect(Float64MultiArray, f"{ns}/belief", STREAM)
    trajectories = ros_node.collect(PoseArray, f"{ns}/trajectory", LATCHED)
    diagnostics = ros_node.collect(String, f"{ns}/status", STATUS)
    poses_seen = ros_node.collect(PoseStamped, f"{ns}/pose", STREAM)
    health = ros_node.collect(DiagnosticArray, "/diagnostics", 100)
    world = load_world("exp2")
    log_pi = doing_log_policy(value_iteration(world), 2.0)
    log_prior = log_prior_from(None, world.n_hypotheses)

    def observer_diagnostics() -> list[dict]:
        return [d for d in map(json.loads, (m.data for m in diagnostics)) if d.get("node") == f"{ns}/observer"]

    def matched(at_least: int) -> bool:
        """The observer's own count of matched `pose` and `episode` publishers (when it reports them)."""
        last = observer_diagnostics()[-1] if observer_diagnostics() else {}
        counts = last.get("matched")
        if counts is None:
            return True
        if at_least == 0:
            return counts.get("pose", 0) == 0
        return counts.get("pose", 0) >= at_least and counts.get("episode", 0) >= at_least

    def planner_status() -> dict:
        found = [d for d in map(json.loads, (m.data for m in diagnostics)) if d.get("node") == f"{ns}/planner"]
        return found[-1] if found else {}

    def recorder_matched() -> dict[str, int]:
        """The recorder's own count of publishers matched per topic (its latest health), by leaf name."""
        for array in reversed(health):
            for status in array.status:
                if status.name == f"{ns}/recorder":
                    prefix = f"matched.{ns}/"
                    return {kv.key[len(prefix):]: int(kv.value) for kv in status.values if kv.key.startswith(prefix)}
        return {}

    def recorder_hears(count: int) -> bool:
        """The recorder has matched `count` publishers of the planner's `pose` and `episode` and the
        observer's `belief` (volatile topics: what is published before the match never reaches it)."""
        found = recorder_matched()
        return all(found.get(leaf, 0) == count for leaf in ("pose", "episode")) and found.get("belief", 0) >= 1

    def run_episode(reward: str, n_ends: int, n_observer_diagnostics: int) -> list[np.ndarray]:
        n_beliefs = len(beliefs)
        ros_node.wait_subscribers(pub_reward, 2)  # planner and recorder
        ros_node.spin_until(lambda: node.count_subscribers(f"{ns}/pose") >= 2 and
                            node.count_publishers(f"{ns}/pose") >= 1, 60.0, "pose in the graph")
        # The graph above is what THIS process discovered. That the observer has discovered the (new)
        # planner shows when it reacts to the planner's latched `hypotheses` with a new diagnostics message,
        # and reports its pose and episode readers matched.
        ros_node.spin_until(lambda: len(observer_diagnostics()) > n_observer_diagnostics and
                            observer_diagnostics()[-1]["planner_hypotheses"] and matched(1), 60.0,
                            "the observer to see the planner")
        ros_node.spin_until(lambda: recorder_hears(1), 60.0, "the recorder to match the planner and observer")
        # What counts is the publishers' side of those matches (a volatile message goes only to the readers
        # its writer has matched): the planner's pose and episode writers must have this test, the observer
        # and the recorder; the observer's belief writer this test and the recorder.
        # (A fresh planner has served no episode: the killed one's last status says 1.)
        def writers_matched() -> bool:
            planner_now = planner_status()
            return (planner_now.get("episodes") == 0
                    and all(planner_now.get("subscribers", {}).get(t, 0) >= 3 for t in ("pose", "episode"))
                    and observer_diagnostics()[-1].get("subscribers", {}).get("belief", 0) >= 2)

        ros_node.spin_until(writers_matched, 60.0, "the planner's and the observer's publishers to match")
        pub_reward.publish(String(data=reward))
        ros_node.spin_until(lambda: len(_events(episodes, "end")) >= n_ends, 120.0, f"episode {n_ends} end")
        n_steps = _events(episodes, "start")[-1]["n_steps"]
        try:
            ros_node.spin_until(lambda: len(beliefs) - n_beliefs >= n_steps, 60.0, "the episode's beliefs")
        except AssertionError as exc:
            raise AssertionError(
                f"{exc} ({reward}): {len(beliefs) - n_beliefs} of {n_steps}; observer log: "
                f"{observer.output()[1][-3000:]}; diagnostics {[d.data for d in diagnostics[-4:]]}; "
                f"poses seen by the test {len(poses_seen)}"
            ) from None
        got = [np.array(m.data) for m in beliefs[n_beliefs:]]
        assert len(got) == n_steps
        cells = [(math.floor(p.position.x), math.floor(p.position.y)) for p in trajectories[-1].poses]
        states = np.array([world.state(c) for c in cells])
        actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
        expected = np.exp(batch_log_posterior(log_pi, states[:-1], actions, log_prior))
        np.testing.assert_allclose(got[-1], expected, rtol=1e-9, atol=1e-12)
        return got

    ros_node.wait_publishers(f"{ns}/episode")
    first = run_episode("oxo", 1, 0)
    planner.popen.send_signal(signal.SIGKILL)
    planner.popen.wait(30)
    ros_node.spin_until(lambda: node.count_publishers(f"{ns}/pose") == 0, 60.0, "the dead planner to vanish")
    ros_node.spin_until(lambda: matched(0), 60.0, "the observer to drop the dead planner")
    ros_node.spin_until(lambda: recorder_hears(0), 60.0, "the recorder to drop the dead planner")
    n_diag = len(observer_diagnostics())
    planner2 = ros_processes.start("pedirl-planner", ros_args=planner_args)
    second = run_episode("xox", 2, n_diag)
    assert observer.popen.poll() is None and recorder.popen.poll() is None  # never restarted
    assert planner2.popen.poll() is None
    starts = _events(episodes, "start")
    assert [s["episode"] for s in starts] == [1, 1]  # the new planner counts from 1 again
    assert recorder.stop(signal.SIGINT, 60) == 0
    reader = BagReader(out)
    assert reader.complete
    poses = list(reader.messages([f"{ns}/pose"]))
    ends = _events(episodes, "end")
    assert len(poses) == sum(e["n_steps"] + 1 for e in ends)  # both planners' poses, all of them
    recorded_beliefs = list(reader.messages([f"{ns}/belief"]))
    assert len(recorded_beliefs) == len(first) + len(second)
