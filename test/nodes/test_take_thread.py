"""TakeThread: a subscription taken raw on a thread of its own, not served by the node's executor.

In this process: a publisher on the test node, a TakeThread on the same topic. Every message reaches the
handler in order, as serialized bytes, with the lock held; the executor never sees the subscription; a
handler's exception ends the thread and is kept; stop() ends it at once.
"""

from __future__ import annotations

import threading

import pytest

pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from rclpy.serialization import deserialize_message
from std_msgs.msg import String
from support.qos import STREAM

from pedirl_ros.nodes.take_thread import TakeThread

pytestmark = pytest.mark.ros


def test_every_message_in_order_raw_under_the_lock_and_not_through_the_executor(ros_node) -> None:
    lock = threading.RLock()
    got: list[str] = []
    held: list[bool] = []

    def handle(data: bytes) -> None:
        held.append(lock._is_owned())  # RLock: owned by this thread
        got.append(deserialize_message(data, String).data)

    taker = TakeThread(ros_node.node, String, "taken", STREAM, handle, lock)
    assert taker not in ros_node.node.subscriptions and taker.subscription not in ros_node.node.subscriptions
    assert taker.topic_name == "/taken"
    pub = ros_node.node.create_publisher(String, "taken", STREAM)
    taker.start()
    try:
        ros_node.spin_until(lambda: taker.get_publisher_count() >= 1 and pub.get_subscription_count() >= 1,
                            what="the TakeThread matched")
        for k in range(50):
            pub.publish(String(data=f"m{k}"))
        ros_node.spin_until(lambda: len(got) >= 50, what="50 messages taken")
        ros_node.spin_for(0.2)
        assert got == [f"m{k}" for k in range(50)]
        assert all(held) and taker.taken == 50 and taker.error is None
    finally:
        taker.stop()
    assert not taker._thread.is_alive()


def test_a_handler_exception_ends_the_thread_and_is_kept(ros_node) -> None:
    lock = threading.RLock()
    got: list[str] = []

    def handle(data: bytes) -> None:
        text = deserialize_message(data, String).data
        if text == "boom":
            raise ValueError("handler failed")
        got.append(text)

    taker = TakeThread(ros_node.node, String, "fails", STREAM, handle, lock)
    pub = ros_node.node.create_publisher(String, "fails", STREAM)
    taker.start()
    try:
        ros_node.spin_until(lambda: pub.get_subscription_count() >= 1, what="the TakeThread matched")
        pub.publish(String(data="a"))
        ros_node.spin_until(lambda: got == ["a"], what="the first message")
        pub.publish(String(data="boom"))
        ros_node.spin_until(lambda: taker.error is not None, what="the error kept")
        pub.publish(String(data="b"))
        ros_node.spin_for(0.3)
        assert isinstance(taker.error, ValueError) and got == ["a"]
        assert not taker._thread.is_alive()
    finally:
        taker.stop()
