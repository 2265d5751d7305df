"""`TakeThread`: one raw subscription of a node, taken on a thread of its own instead of by its executor.

A robot's 100 Hz odometry is most of what an observer receives. Handed to an executor, each message costs
the executor's dispatch on top of the take (rclpy's events executor: an event queued by the middleware's
thread, then a Python callback); taken here, a thread waits on a wait set of this one subscription, takes
every queued message raw and hands the serialized bytes to `handle`, all under the node's `lock`, which the
node's other callbacks also hold (docs/benchmarks.md measures both). The subscription is an ordinary rclpy
`Subscription` (topic remapping, the QoS given, incompatible-QoS warnings served by the executor) that is
not in the node's list, so no executor waits on it or takes from it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription
from rclpy.type_support import check_is_valid_msg_type

DRAIN_LIMIT = 1000
"""Most messages taken per wake-up before the lock is let go (the node's other callbacks then get a turn)."""
WAIT_S = 5.0
"""Longest wait (stop() wakes it at once through a guard condition)."""


class TakeThread:
    """`msg_type` messages on `topic` (`qos`), taken raw by a thread started with `start()`; each message's
    bytes go to `handle(data)` while `lock` is held, in arrival order. `stop()` ends the thread (before the
    node is destroyed) and destroys the subscription. An exception raised by `handle` ends the thread and
    is kept in `error` (the node's loop re-raises it: nothing is lost silently)."""

    def __init__(self, node, msg_type: type, topic: str, qos: QoSProfile, handle: Callable[[bytes], None],
                 lock: threading.RLock) -> None:
        check_is_valid_msg_type(msg_type)  # also loads its type support
        with node.handle:
            impl = _rclpy.Subscription(node.handle, msg_type, topic, qos.get_c_qos_profile(), None)
        self.subscription = Subscription(impl, msg_type, topic, handle, node.default_callback_group, qos, True,
                                         SubscriptionEventCallbacks())
        for event_handler in self.subscription.event_handlers:  # incompatible QoS etc.: the executor's
            node.add_waitable(event_handler)
        self._node = node
        self._msg_type = msg_type
        self._handle = handle
        self._lock = lock
        self._stopping = False
        self._guard = _rclpy.GuardCondition(node.context.handle)
        self._thread = threading.Thread(target=self._run, name=f"take {self.subscription.topic_name}", daemon=True)
        self.error: BaseException | None = None
        self.taken = 0

    @property
    def topic_name(self) -> str:
        return self.subscription.topic_name

    def get_publisher_count(self) -> int:
        return self.subscription.get_publisher_count()

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        from rclpy._rclpy_pybind11 import RCLError

        handle, guard = self.subscription.handle, self._guard
        take = handle.take_message
        try:
            wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, self._node.context.handle)
            while not self._stopping:
                wait_set.clear_entities()
                wait_set.add_subscription(handle)
                wait_set.add_guard_condition(guard)
                wait_set.wait(int(WAIT_S * 1e9))
                batch = []
                with handle:
                    taken = take(self._msg_type, True)
                    while taken is not None:
                        batch.append(taken[0])
                        if len(batch) == DRAIN_LIMIT:
                            break
                        taken = take(self._msg_type, True)
                if batch:
                    self.taken += len(batch)
                    with self._lock:
                        for data in batch:
                            self._handle(data)
        except RCLError as exc:  # the context shut down under the wait: the process is stopping
            if not self._stopping and self._node.context.ok():
                self.error = exc
        except BaseException as exc:  # kept for the node's loop to raise
            self.error = exc

    def stop(self, timeout_s: float = 2.0) -> None:
        """End the thread (it finishes the batch it holds) and destroy the subscription; again: nothing."""
        if self._stopping:
            return
        self._stopping = True
        if self._thread.is_alive():
            self._guard.trigger_guard_condition()
            self._thread.join(timeout_s)
        for event_handler in self.subscription.event_handlers:
            self._node.remove_waitable(event_handler)
        self.subscription.destroy()  # and its event handlers
        self._guard.destroy_when_not_in_use()
