"""The recorder node in its own process: what it writes opens in independent readers and survives signals."""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path

import pytest
from support import complete_chunk_messages

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from geometry_msgs.msg import PoseStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402
from support.qos import LATCHED, STREAM  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

NS = "/r"


def _recorder_subscribed(ros_node, topics: list[str]) -> bool:
    return all("recorder" in {i.node_name for i in ros_node.node.get_subscriptions_info_by_topic(t)} for t in topics)


def _wait_in_file(ros_node, path: Path, count: int) -> None:
    """Spin until `count` messages are in complete chunks of the (still open) file."""
    ros_node.spin_until(lambda: path.exists() and complete_chunk_messages(path.read_bytes()) >= count,
                        what=f"{count} messages in {path}")


def _publish_run(ros_node, n: int) -> dict[str, int]:
    """Publish a known number of messages of every contract type; returns topic -> count."""
    pubs = {
        f"{NS}/reward": ros_node.node.create_publisher(String, f"{NS}/reward", STREAM),
        f"{NS}/pose": ros_node.node.create_publisher(PoseStamped, f"{NS}/pose", STREAM),
        f"{NS}/belief": ros_node.node.create_publisher(Float64MultiArray, f"{NS}/belief", STREAM),
    }
    ros_node.spin_until(lambda: _recorder_subscribed(ros_node, list(pubs))
                        and all(p.get_subscription_count() >= 1 for p in pubs.values()),
                        what="the recorder to subscribe")
    for i in range(n):
        pubs[f"{NS}/reward"].publish(String(data=f"h{i}"))
        pose = PoseStamped()
        pose.header.frame_id = "map"
        pose.pose.position.x = float(i)
        pubs[f"{NS}/pose"].publish(pose)
        pubs[f"{NS}/pose"].publish(pose)
        pubs[f"{NS}/belief"].publish(Float64MultiArray(data=[i / n, 1 - i / n]))
    return {f"{NS}/reward": n, f"{NS}/pose": 2 * n, f"{NS}/belief": n}


def _get_parameter(ros_node, node_name: str, name: str) -> str:
    from rcl_interfaces.srv import GetParameters

    client = ros_node.node.create_client(GetParameters, f"{node_name}/get_parameters")
    ros_node.spin_until(client.service_is_ready, what=f"{node_name}/get_parameters")
    future = client.call_async(GetParameters.Request(names=[name]))
    ros_node.spin_until(future.done, what=f"the answer of {node_name}/get_parameters")
    ros_node.node.destroy_client(client)
    return future.result().values[0].string_value


def test_recording_opens_in_rosbags_and_mcap_ros2_with_every_message(ros_node, ros_processes, tmp_path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    # A latched (transient_local) message published before the recorder exists must still be recorded.
    markers = ros_node.node.create_publisher(MarkerArray, f"{NS}/world_markers", LATCHED)
    marker = Marker(action=Marker.DELETEALL)
    marker.header.frame_id = "map"
    markers.publish(MarkerArray(markers=[marker]))
    # Outside the namespace: not recorded by default.
    other = ros_node.node.create_publisher(String, "/elsewhere/reward", STREAM)

    path = tmp_path / "rec.mcap"
    config = {"world": "exp2", "lambda": 2.0, "conditions": {"show": "showing"}}
    t0 = time.time_ns()
    recorder = ros_processes.start("pedirl-recorder", ros_args=[
        "-r", f"__ns:={NS}", "-p", f"output:={path}", "-p", "compression:=lz4",
        "-p", f"run_config:='{json.dumps(config)}'"])
    expected = _publish_run(ros_node, 200)
    other.publish(String(data="not recorded"))
    expected[f"{NS}/world_markers"] = 1
    _wait_in_file(ros_node, path, sum(expected.values()))
    # The recorder's own loop takes the messages; its services still answer (here: its parameters).
    assert _get_parameter(ros_node, f"{NS}/recorder", "compression") == "lz4"
    assert recorder.stop(signal.SIGINT) == 0
    t1 = time.time_ns()

    with AnyReader([path]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        n_health = counts.pop("/diagnostics")  # every recorder records /diagnostics, its own health included
        assert counts == expected and n_health >= 1
        decoded: dict[str, list] = {}
        for conn, stamp, raw in reader.messages():
            assert t0 <= stamp <= t1
            decoded.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
        assert [m.data for m in decoded[f"{NS}/reward"]] == [f"h{i}" for i in range(200)]
        assert [m.pose.position.x for m in decoded[f"{NS}/pose"]][::2] == [float(i) for i in range(200)]
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
        assert qos[f"{NS}/world_markers"].durability.name == "TRANSIENT_LOCAL"
        assert qos[f"{NS}/pose"].durability.name == "VOLATILE"
        assert {c.topic: c.msgtype for c in reader.connections}[f"{NS}/pose"] == "geometry_msgs/msg/PoseStamped"
        assert f"{NS}/recorder" in {s.name for m in decoded["/diagnostics"] for s in m.status}

    with path.open("rb") as f:
        mcap = make_reader(f, decoder_factories=[DecoderFactory()])
        assert mcap.get_header().profile == "ros2"
        summary = mcap.get_summary()
        assert summary.statistics.message_count == sum(expected.values()) + n_health
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert all("offered_qos_profiles" in c.metadata for c in summary.channels.values())
        # topic_type_hash: what the publishers announce, as in the installed type description (.json)
        for channel in summary.channels.values():
            pkg, _, name = summary.schemas[channel.schema_id].name.split("/")
            description = json.loads((Path(sys.prefix) / "share" / pkg / "msg" / f"{name}.json").read_text())
            hashes = {h["type_name"]: h["hash_string"] for h in description["type_hashes"]}
            assert channel.metadata["topic_type_hash"] == hashes[f"{pkg}/msg/{name}"], channel.topic
        (record,) = [m for m in mcap.iter_metadata() if m.name == "rosbag2"]
        assert f"name: {NS}/pose" in record.metadata["serialized_metadata"]
        n = sum(1 for _ in mcap.iter_decoded_messages())
        assert n == sum(expected.values()) + n_health
        (meta,) = [m for m in mcap.iter_metadata() if m.name == "pedirl"]
        assert meta.metadata["world"] == "exp2" and meta.metadata["lambda"] == "2.0"
        assert json.loads(meta.metadata["conditions"]) == {"show": "showing"}
        assert meta.metadata["pedirl_version"] and meta.metadata["recorder_namespace"] == NS


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_leaves_a_complete_indexed_file(ros_node, ros_processes, tmp_path, sig) -> None:
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    path = tmp_path / "signal.mcap"
    recorder = ros_processes.start("pedirl-recorder", ros_args=["-r", f"__ns:={NS}", "-p", f"output:={path}"])
    expected = _publish_run(ros_node, 50)
    _wait_in_file(ros_node, path, sum(expected.values()))
    assert recorder.stop(sig) == 0
    data = path.read_bytes()
    assert data.endswith(b"\x89MCAP0\r\n")  # footer magic: the file was finished
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.chunk_indexes and summary.metadata_indexes
    index_count = sum(len(i.message_index_offsets) for i in summary.chunk_indexes)
    assert index_count >= len(expected)
    with Reader(path) as reader:  # rosbags needs the summary and message indexes to count
        counts = {c.topic: c.msgcount for c in reader.connections}
    n_health = counts.pop("/diagnostics", 0)
    assert counts == expected
    assert summary.statistics.message_count == sum(expected.values()) + n_health


def test_bad_recorder_parameters_exit_with_one_line(ros_processes, tmp_path) -> None:
    existing = tmp_path / "exists.mcap"
    existing.write_bytes(b"keep me")
    cases = [
        (["-p", "compression:=gzip"], "compression"),
        (["-p", f"output:={existing}"], "already exists"),
        (["-p", f"output:={tmp_path / 'x.txt'}"], "neither a folder nor a .mcap file"),
        (["-p", "run_config:='[1, 2]'"], "run_config"),
    ]
    for ros_args, needle in cases:
        proc = ros_processes.start("pedirl-recorder", ros_args=ros_args)
        assert proc.wait() == 2
        _, err = proc.output()
        assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert existing.read_bytes() == b"keep me"


def test_contract_topics_subscribed_before_any_publisher(ros_node, ros_processes, tmp_path) -> None:
    """A short-lived publisher (`ros2 topic pub --once`) loses nothing: the recorder subscribes to every
    contract topic at start-up; a best-effort publisher on `pose` gets a subscription that matches it."""
    from pedirl_ros.bag.reader import BagReader

    path = tmp_path / "early.mcap"
    recorder = ros_processes.start("pedirl-recorder", ros_args=["-r", f"__ns:={NS}", "-p", f"output:={path}",
                                                                "-p", "discovery_period:=0.1"])
    contract = [f"{NS}/{leaf}" for leaf in ("reward", "episode", "pose", "hypotheses", "belief", "status")]
    # no publisher anywhere yet: the recorder subscribes anyway (it used to wait for one)
    ros_node.spin_until(lambda: _recorder_subscribed(ros_node, contract), what="the start-up subscriptions")
    pub = ros_node.node.create_publisher(String, f"{NS}/reward", STREAM)
    ros_node.wait_subscribers(pub)
    for name in ("oxo", "xxo"):
        pub.publish(String(data=name))
    pub.wait_for_all_acked(rclpy.duration.Duration(seconds=30))  # reliable: delivered before it leaves
    ros_node.node.destroy_publisher(pub)
    best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    pose_pub = ros_node.node.create_publisher(PoseStamped, f"{NS}/pose", best_effort)
    ros_node.spin_until(lambda: pose_pub.get_subscription_count() >= 1, what="a matching pose subscription")
    for i in range(3):
        pose = PoseStamped()
        pose.pose.position.x = float(i)
        pose_pub.publish(pose)
        ros_node.spin_for(0.1)
    ros_node.spin_for(1.0)
    assert recorder.stop() == 0
    counts = {t.topic: t.count for t in BagReader(path).info().topics}
    assert counts[f"{NS}/reward"] == 2
    assert counts[f"{NS}/pose"] == 3
    assert not any(t.endswith("/odom") for t in counts), "a contract topic nobody published is not a channel"


def test_replacing_a_subscription_loses_and_duplicates_nothing(ros_node, ros_processes, tmp_path) -> None:
    """A best-effort publisher joins a reliable one on `pose`: the recorder replaces its start-up (reliable)
    subscription by a best-effort one, keeping the old one until the new one has matched. Every message the
    reliable publisher sent is in the file exactly once and in order; the best-effort one's at most once;
    the recorder's health reports the publishers it has matched."""
    from diagnostic_msgs.msg import DiagnosticArray

    from pedirl_ros.bag.cdr import decode_pose_stamped
    from pedirl_ros.bag.reader import BagReader

    path = tmp_path / "replaced.mcap"
    recorder = ros_processes.start("pedirl-recorder", ros_args=["-r", f"__ns:={NS}", "-p", f"output:={path}",
                                                                "-p", "discovery_period:=0.1"])
    health = ros_node.collect(DiagnosticArray, "/diagnostics", 100)

    def recorder_matched() -> int:
        for array in reversed(health):
            for status in array.status:
                if status.name == f"{NS}/recorder":
                    return int({kv.key: kv.value for kv in status.values}.get(f"matched.{NS}/pose", 0))
        return 0

    pub_a = ros_node.node.create_publisher(PoseStamped, f"{NS}/pose", STREAM)
    ros_node.spin_until(lambda: pub_a.get_subscription_count() >= 1 and recorder_matched() >= 1,
                        what="the recorder's start-up subscription matched")
    best_effort = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    pub_b = None
    sent = {"a": 0, "b": 0}

    def publish(pub, frame: str) -> None:
        pose = PoseStamped()
        pose.header.frame_id = frame
        pose.pose.position.x = float(sent[frame])
        pub.publish(pose)
        sent[frame] += 1

    deadline = time.monotonic() + 60.0
    # A publishes all along; B joins after 50 messages. A stops once its writer has matched both the old and
    # the new subscription: the reliable one then still exists, so every message of A must be recorded.
    while not (pub_b is not None and pub_b.get_subscription_count() >= 1 and pub_a.get_subscription_count() >= 2):
        assert time.monotonic() < deadline, f"the replacement did not match (A {pub_a.get_subscription_count()})"
        publish(pub_a, "a")
        if pub_b is None and sent["a"] == 50:
            pub_b = ros_node.node.create_publisher(PoseStamped, f"{NS}/pose", best_effort)
        elif pub_b is not None:
            publish(pub_b, "b")
        ros_node.spin_for(0.005)
    for _ in range(20):
        publish(pub_a, "a")
        publish(pub_b, "b")
    assert pub_a.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
    ros_node.spin_until(lambda: recorder_matched() >= 2, what="the recorder's health: 2 pose publishers matched")
    ros_node.spin_for(0.5)
    assert recorder.stop() == 0
    recorded = [decode_pose_stamped(m.data) for m in BagReader(path).messages([f"{NS}/pose"])]
    by_frame = {"a": [], "b": []}
    for pose in recorded:
        by_frame[pose.frame_id].append(int(pose.x))
    assert by_frame["a"] == list(range(sent["a"])), f"A: {len(by_frame['a'])} recorded of {sent['a']} sent"
    assert len(set(by_frame["b"])) == len(by_frame["b"]) and set(by_frame["b"]) <= set(range(sent["b"]))
    assert "subscribing again" in recorder.output()[1]


def test_recorder_node_spun_by_an_executor_of_ones_own_records_every_message(ros_node, tmp_path) -> None:
    """RecorderNode added to a plain executor (not run by its main, whose loop takes the messages itself):
    its subscriptions' callbacks record, nothing is lost; finish + close leave a complete file."""
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from pedirl_ros.bag.reader import BagReader
    from pedirl_ros.nodes.recorder import RecorderNode

    path = tmp_path / "in_process.mcap"
    context = Context()
    rclpy.init(args=["recorder", "--ros-args", "-r", f"__ns:={NS}", "-p", f"output:={path}"], context=context,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        recorder = RecorderNode(context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(recorder)
        expected = _publish_run(ros_node, 300)
        deadline = time.monotonic() + 60
        while any(recorder.counts.get(topic, 0) < n for topic, n in expected.items()):
            assert time.monotonic() < deadline, f"recorded {recorder.counts} of {expected}"
            executor.spin_once(timeout_sec=0.05)
        recorder.finish()
        recorder.close()
        executor.shutdown()
        recorder.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    counts = {t.topic: t.count for t in BagReader(path).info().topics}
    counts.pop("/diagnostics", None)
    assert counts == expected
