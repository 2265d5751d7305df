"""The recorder node: every topic under its namespace (or the listed ones) to MCAP, rosbag2 style.

At start-up it subscribes to every topic of the contract under its namespace (msg_docs/topics.md: it knows
their types and the QoS the nodes offer), so that a publisher discovered late, or one that publishes once
and leaves (`ros2 topic pub --once`), loses nothing. Other topics are discovered while running (every
`discovery_period`). Subscriptions are raw=True with a QoS that matches the publishers (transient_local
only if every publisher offers it, reliable only if every publisher is reliable): a start-up subscription
that turns out not to match a publisher (best effort, volatile, another type) is replaced by one that does.
The old subscription is kept (and recorded) until the new one has matched every publisher the old one had,
and is drained when it goes; a message both deliver is written once (publisher gid and sequence number).
A channel is written when its first message arrives. The publishers each subscription has matched are in
the recorder's health (`matched.<topic>`), so that a run can wait until the recorder hears a publisher.
The CDR bytes go to pedirl_ros.bag.writer.BagWriter
with log time = receive time (the middleware's, kept non-decreasing per topic). Run as a program, the
recorder turns its own loop (`spin_step`): one wait on its subscriptions, timers and services, every queued
message taken at once, timers and services handed to the executor, so that messages never pay for the
executor's wake-ups (docs/benchmarks.md, "Recorder throughput"); added to any other executor, its
subscriptions' callbacks record instead. On SIGINT or SIGTERM it writes the
summary and index and exits 0. Its health (file, topics, messages, topics it cannot record) goes to
`/diagnostics`; `/diagnostics` itself is recorded by every recorder, whatever its namespace.
"""

from __future__ import annotations

import importlib
import json
import os
import socket
import sys
import time
from collections import deque
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

from rclpy.callback_groups import CallbackGroup
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from pedirl_ros import __version__
from pedirl_ros.bag.contract import contract_topics
from pedirl_ros.bag.errors import BagError
from pedirl_ros.bag.writer import COMPRESSIONS, BagWriter, qos_profiles_yaml
from pedirl_ros.core.limits import LIMITS, quote
from pedirl_ros.core.safeload import load_json
from pedirl_ros.nodes.common import DIAGNOSTICS_TOPIC, WARN, HealthReporter, NodeConfigError, Problem, declare, run_node

EXCLUDED_TOPICS = ("/rosout", "/parameter_events")
"""Infrastructure topics left out unless listed explicitly in `topics`."""
METADATA_NAME = "pedirl"
DRAIN_LIMIT = 1000
"""Most messages taken from one subscription at a time (per callback, or per turn of the recorder's loop)."""
CONTROL_PERIOD_S = 0.1
"""Longest time between two turns of the executor (timers, services, QoS events) in the recorder's loop,
however many messages arrive."""
SUBSCRIPTION_DEPTH = 10000
"""Keep-last depth of the recorder's subscriptions: room for bursts while a chunk is compressed."""
REPLACE_GRACE_S = 1.0
"""Seconds an old subscription is kept after its replacement has matched the publishers: the publishers'
side of that match (their writers learning of the new reader) completes in their own processes."""
SEEN_WINDOW = 2 * SUBSCRIPTION_DEPTH
"""(publisher, sequence number) pairs remembered per replaced topic to drop a message both subscriptions
delivered (at most one subscription depth each can hold)."""
LATCHED_LEAVES = frozenset({"hypotheses", "trajectory", "world_markers", "plan", "status", "observed_episode"})
"""Contract topics the nodes publish transient_local (msg_docs/topics.md); the others are volatile."""


def output_path(output: str, now: datetime) -> Path:
    """`output` as a file, or a folder (existing, or ending in '/') that gets pedirl_<timestamp>.mcap."""
    stamp = now.strftime("%Y%m%d-%H%M%S")
    if not output:
        return Path(f"pedirl_{stamp}.mcap")
    path = Path(output)
    if output.endswith(("/", os.sep)) or path.is_dir():
        path.mkdir(parents=True, exist_ok=True)
        return path / f"pedirl_{stamp}.mcap"
    if path.suffix != ".mcap":
        raise NodeConfigError(f"parameter 'output': {output!r} is neither a folder nor a .mcap file")
    return path


def message_class(type_name: str):
    """The Python message class of 'pkg/msg/Type', or None when its package is not installed."""
    pkg, _, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        return None


def _policy_name(policy) -> str:
    return policy.name.lower()


def type_hash_of(infos) -> str:
    """The topic's type hash as rosbag2 records it: the publishers' common ``RIHS01_...`` hash; "" when
    none announces one, or when two disagree (rclpy's TopicEndpointInfo.topic_type_hash)."""
    found = ""
    for info in infos:
        type_hash = getattr(info, "topic_type_hash", None)
        version = getattr(type_hash, "version", 0)
        if version <= 0:
            continue
        if version > 1:
            return ""  # a hash version rosbag2 does not know how to write
        text = str(type_hash)
        if found and text != found:
            return ""
        found = text
    return found


class _TakenByTheRecorderLoop(CallbackGroup):
    """Callback group of the recorder's subscriptions: while the recorder's own loop runs
    (`RecorderNode.spin_step`), the executor neither waits on them nor takes from them; otherwise (the node
    added to some other executor) they are ordinary subscriptions whose callbacks record."""

    def __init__(self, node: RecorderNode) -> None:
        super().__init__()
        self._node = node

    def can_execute(self, entity) -> bool:
        return not self._node.own_loop

    def beginning_execution(self, entity) -> bool:
        return not self._node.own_loop

    def ending_execution(self, entity) -> None:
        pass


class RecorderNode(Node):
    """Records raw CDR messages of discovered topics to one MCAP file."""

    def __init__(self, **node_options) -> None:
        """node_options: rclpy Node keyword arguments (context, cli_args, parameter_overrides, ...)."""
        super().__init__("recorder", **node_options)
        output = declare(self, "output", "", "file (.mcap) or folder to record to; default "
                         "./pedirl_<timestamp>.mcap", read_only=True)
        topics = declare(self, "topics", [""], "topics to record (relative names resolve in the namespace); "
                         "[''] = every topic under the namespace, discovered while running", read_only=True)
        compression = declare(self, "compression", "zstd", "chunk compression: none, lz4 or zstd",
                              read_only=True, constraints="one of: none, lz4, zstd")
        period = declare(self, "discovery_period", 0.25, "seconds between two looks for new topics",
                         read_only=True, float_range=(0.01, 60.0))
        run_config = declare(self, "run_config", "{}", "JSON object of the run's configuration, written to "
                             "the 'pedirl' metadata record", read_only=True)
        if compression not in COMPRESSIONS:
            raise NodeConfigError(
                f"parameter 'compression': expected one of {', '.join(COMPRESSIONS)}, got {compression!r}"
            )
        config = load_json(run_config, "parameter 'run_config'", NodeConfigError, max_bytes=LIMITS.message_bytes)
        if not isinstance(config, dict):
            raise NodeConfigError(f"parameter 'run_config': expected a JSON object, got {quote(config)}")
        self.wanted = [self.resolve_topic_name(t) for t in topics if t]
        started = datetime.now(UTC)
        self.path = output_path(output, started)
        try:
            self.bag = BagWriter(self.path, compression, ros_distro=os.environ.get("ROS_DISTRO") or "kilted")
        except BagError as exc:
            raise NodeConfigError(f"parameter 'output': {exc}") from None
        namespace = self.get_namespace()
        self.prefix = namespace.rstrip("/") + "/"
        metadata = {
            "pedirl_version": __version__,
            "recorder_started": started.isoformat(),
            "recorder_namespace": namespace,
            "recorder_topics": ",".join(self.wanted) or "auto",
            "compression": compression,
            "ros_domain_id": os.environ.get("ROS_DOMAIN_ID", "0"),
            "hostname": socket.gethostname(),
        }
        metadata.update({str(k): v if isinstance(v, str) else json.dumps(v) for k, v in config.items()})
        self.bag.add_metadata(METADATA_NAME, metadata)
        self.subscriptions_by_topic: dict[str, object] = {}
        self._retiring: dict[str, tuple[object, float | None]] = {}
        """topic -> (replaced subscription, when its successor matched) kept until the successor has matched
        every publisher it had."""
        self._seen: dict[str, tuple[set, deque]] = {}
        """replaced topic -> the recent (publisher gid, sequence number) written, to write each message once."""
        self._last_log: dict[str, int] = {}
        self._takers: dict[object, Callable[[int | None], int]] = {}
        """Every subscription of the recorder (replaced ones too, until destroyed) -> its take(limit), which
        writes what is queued on it (at most `limit` messages; None: all) and returns how many it took."""
        self.own_loop = False
        """True once `spin_step` drives the node: its subscriptions are then taken by it, not the executor."""
        self._group = _TakenByTheRecorderLoop(self)
        self._wait_set = None
        self._wait_sizes: tuple[int, ...] = ()
        self._wait_contents: tuple | None = None
        """What spin_step waits on: subscription, timer and service handles, subscription pointer -> take."""
        self._next_control = 0.0
        self._subscribed: dict[str, tuple[str, bool, bool]] = {}  # topic -> (type, reliable, transient_local)
        self.counts: dict[str, int] = {}
        self._warned: set[str] = set()
        self.not_recorded: dict[str, str] = {}
        """topic -> why it is not recorded (several types, type not installed, no definition)."""
        self.health = HealthReporter(self, self._status_fields, problems=self._problems, status_topic=None,
                                     watch=lambda: (len(self.counts), self.matched()))
        self.create_timer(period, self._discover)
        self.create_timer(0.1, self.bag.flush_if_due)
        self._subscribe_contract()
        self._discover()
        self.get_logger().info(f"recording to {self.path}")

    def _selected(self, topic: str) -> bool:
        if self.wanted:
            return topic in self.wanted
        if topic == DIAGNOSTICS_TOPIC:
            return True
        return topic.startswith(self.prefix) and topic not in EXCLUDED_TOPICS and "/_" not in topic

    def _subscribe_contract(self) -> None:
        """Every contract topic of the namespace (or of `topics`), subscribed before any publisher is seen,
        with the QoS the pedirl nodes offer: reliable, transient_local for the latched ones."""
        for topic, type_name in contract_topics(self.get_namespace()).items():
            if not self._selected(topic) or topic in self.subscriptions_by_topic:
                continue
            latched = topic.rsplit("/", 1)[-1] in LATCHED_LEAVES
            self._subscribe(topic, type_name, [], reliable=True, durable=latched)

    def matched(self) -> dict[str, int]:
        """topic -> publishers matched with the recorder's subscription(s) of it (the most of old and new
        while one replaces the other)."""
        counts = {t: sub.get_publisher_count() for t, sub in self.subscriptions_by_topic.items()}
        for topic, (old, _since) in self._retiring.items():
            counts[topic] = max(counts.get(topic, 0), old.get_publisher_count())
        return counts

    def _retire(self) -> None:
        """Destroy each replaced subscription once its successor has matched the publishers it had (plus
        REPLACE_GRACE_S), after taking what is still queued on it."""
        now = time.monotonic()
        for topic, (old, since) in list(self._retiring.items()):
            new = self.subscriptions_by_topic.get(topic)
            if new is not None and new.get_publisher_count() < old.get_publisher_count():
                self._retiring[topic] = (old, None)
                continue
            if since is None:
                self._retiring[topic] = (old, now)
                continue
            if now - since < REPLACE_GRACE_S:
                continue
            self._takers.pop(old)(None)
            self.destroy_subscription(old)
            del self._retiring[topic]

    def _discover(self) -> None:
        self._retire()
        for topic, types in self.get_topic_names_and_types():
            if not self._selected(topic):
                continue
            if topic in self._subscribed:
                if topic not in self._retiring:
                    self._check_match(topic)
                continue
            if len(types) != 1:
                self._warn_once(topic, f"topic {topic} has several types {types}; not recorded")
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher to learn its QoS
            self._subscribe(topic, types[0], infos)

    def _check_match(self, topic: str) -> None:
        """Replace a start-up subscription that does not match the publishers found since (a best-effort or
        volatile publisher, another type) by one made from their QoS and type."""
        type_name, reliable, durable = self._subscribed[topic]
        infos = self.get_publishers_info_by_topic(topic)
        if not infos:
            return
        types = {info.topic_type for info in infos}
        if len(types) != 1:
            self._warn_once(topic, f"topic {topic} has several types {sorted(types)}; recording {type_name} only")
            return
        profiles = [info.qos_profile for info in infos]
        mismatch = (types != {type_name}
                    or (reliable and any(p.reliability != ReliabilityPolicy.RELIABLE for p in profiles))
                    or (durable and any(p.durability != DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)))
        if mismatch:
            # Keep the old subscription until the new one has matched what it had: a publisher it matched
            # goes on being recorded meanwhile, and what is queued on it is taken before it goes.
            old = self.subscriptions_by_topic.pop(topic)
            del self._subscribed[topic]
            self._seen.setdefault(topic, (set(), deque()))
            found = types.pop()
            self.get_logger().info(f"{topic}: the publishers offer {found} with another QoS; subscribing again")
            self._subscribe(topic, found, infos)
            self._retiring[topic] = (old, None)

    def _warn_once(self, topic: str, text: str) -> None:
        self.not_recorded[topic] = text
        if topic not in self._warned:
            self._warned.add(topic)
            self.get_logger().warning(text)

    def _subscribe(self, topic: str, type_name: str, infos, *, reliable: bool | None = None,
                   durable: bool | None = None) -> None:
        """Subscribe raw to `topic`; infos: its publishers (their QoS decides ours; none at start-up, then
        `reliable` and `durable` do). The channel is added to the file with the first message, with the
        publishers' offered QoS as known by then."""
        cls = message_class(type_name)
        if cls is None:
            self._warn_once(topic, f"topic {topic}: message type {type_name} is not installed; not recorded")
            return
        profiles = [info.qos_profile for info in infos]
        if durable is None:
            durable = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
        if reliable is None:
            reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE,
        )
        holder: list = []
        channel_of: list[int] = []

        def channel() -> int | None:
            """The file's channel, added on the first message (offered QoS of the publishers known then)."""
            if channel_of:
                return channel_of[0]
            found = infos or self.get_publishers_info_by_topic(topic)
            offered = qos_profiles_yaml([{
                "history": _policy_name(p.history), "depth": p.depth, "reliability": _policy_name(p.reliability),
                "durability": _policy_name(p.durability), "liveliness": _policy_name(p.liveliness),
                "deadline_ns": p.deadline.nanoseconds, "lifespan_ns": p.lifespan.nanoseconds,
                "liveliness_lease_duration_ns": p.liveliness_lease_duration.nanoseconds,
                "avoid_ros_namespace_conventions": p.avoid_ros_namespace_conventions,
            } for p in (info.qos_profile for info in found)])
            try:
                channel_of.append(self.bag.add_channel(topic, type_name, offered, type_hash=type_hash_of(found)))
            except Exception as exc:
                self._warn_once(topic, f"topic {topic}: cannot record {type_name}: {exc}")
                return None
            self.counts.setdefault(topic, 0)
            return channel_of[0]

        def fresh(info: dict) -> bool:
            """False when the other subscription of a replaced topic wrote this message already."""
            seen = self._seen[topic]
            gid, sequence = (info.get("publisher_gid") or {}).get("data"), info.get("publication_sequence_number")
            if gid is None or not sequence:
                return True
            key = (bytes(gid), sequence)
            if key in seen[0]:
                return False
            seen[0].add(key)
            seen[1].append(key)
            if len(seen[1]) > SEEN_WINDOW:
                seen[0].discard(seen[1].popleft())
            return True

        def take(limit: int | None, taken: tuple[bytes, dict] | None = None) -> int:
            """Write what is queued on this subscription (after `taken`, a message the executor took), at most
            `limit` messages in all (None: every one); returns how many it took."""
            handle = holder[0].handle
            with handle:
                if taken is None:
                    taken = handle.take_message(cls, True)
                    if taken is None:
                        return 0
                cid = channel()
                if cid is None:
                    return 0
                write, replaced, last = self.bag.write, topic in self._seen, self._last_log.get(topic, 0)
                n = written = 0
                while True:
                    data, info = taken
                    n += 1
                    if not replaced or fresh(info):
                        # Log time = receive time from the middleware (so that messages of different topics
                        # are in arrival order), but never before the previous message of this topic: a
                        # sample repaired by a reliable retransmission carries a later stamp than the
                        # samples delivered after it, and each topic must stay in delivery (= publication)
                        # order.
                        stamp = info.get("received_timestamp") or time.time_ns()
                        last = stamp if stamp > last else last
                        write(cid, last, data, info.get("source_timestamp"))
                        written += 1
                    if limit is not None and n >= limit:
                        break
                    taken = handle.take_message(cls, True)
                    if taken is None:
                        break
                self._last_log[topic] = last
            self.counts[topic] += written
            return n

        def on_message(data: bytes, info: dict) -> None:
            # (When the node is spun by an executor other than its own loop.) Take what else is waiting on
            # this subscription without a trip through the executor's wait set, which caps a Python node at a
            # few thousand messages per second; bounded, so that the timers still run under a flood.
            take(DRAIN_LIMIT, (data, info))

        holder.append(self.create_subscription(cls, topic, on_message, qos, raw=True, callback_group=self._group))
        self._takers[holder[0]] = take
        self.subscriptions_by_topic[topic] = holder[0]
        self._subscribed[topic] = (type_name, reliable, durable)
        if infos:
            self.get_logger().info(f"recording {topic} [{type_name}]")

    def _status_fields(self) -> dict:
        return {"node": self.get_fully_qualified_name(), "version": __version__, "output": str(self.path),
                "topics": len(self.counts), "messages": sum(self.counts.values()), "matched": self.matched(),
                "recorded": dict(self.counts)}

    def _problems(self) -> list[Problem]:
        return [(WARN, text) for _topic, text in sorted(self.not_recorded.items())]

    def spin_step(self, executor, timeout_sec: float) -> None:
        """One turn of the recorder's own loop (run_node calls it in place of `executor.spin_once`): wait at
        most `timeout_sec` on the recorder's subscriptions, timers and services at once, write what the ready
        subscriptions hold (DRAIN_LIMIT each); when a timer or a service woke it, or at least every
        CONTROL_PERIOD_S, let the executor run one ready callback (timer, service, QoS event). Messages never
        go through the executor,
        which rebuilds its wait set of every entity of the node, in Python, at each wake-up."""
        self.own_loop = True
        now = time.monotonic()
        if self._wait_contents is None:  # after each executor turn: its callbacks may (un)subscribe
            subscriptions = [(subscription.handle, take) for subscription, take in self._takers.items()]
            timers = [timer.handle for timer in self.timers]
            services = [service.handle for service in self.services]
            sizes = (len(subscriptions), 0, len(timers), 0, len(services), 0)
            if sizes != self._wait_sizes:
                self._wait_set = _rclpy.WaitSet(*sizes, self.context.handle)
                self._wait_sizes = sizes
            takers = {handle.pointer: take for handle, take in subscriptions}
            self._wait_contents = ([h for h, _take in subscriptions], timers, services, takers)
        subscriptions, timers, services, takers = self._wait_contents
        wait_set = self._wait_set
        wait_set.clear_entities()
        for handle in subscriptions:
            wait_set.add_subscription(handle)
        for handle in timers:
            wait_set.add_timer(handle)
        for handle in services:
            wait_set.add_service(handle)
        wait_set.wait(int(min(timeout_sec, max(0.0, self._next_control - now)) * 1e9))
        ready = wait_set.get_ready_entities("subscription")
        for pointer in ready:
            takers[pointer](DRAIN_LIMIT)
        if not ready or time.monotonic() >= self._next_control:
            # Woken by a timer or a service (or none ready: the period is over): the executor's turn. Under
            # a flood, timers and services wait at most CONTROL_PERIOD_S.
            self._next_control = time.monotonic() + CONTROL_PERIOD_S
            executor.spin_once(timeout_sec=0)
            self._wait_contents = None

    def finish(self) -> None:
        """On SIGINT/SIGTERM, before close(): write what is still queued on every subscription (delivered
        to the recorder but not yet taken by the executor)."""
        for take in list(self._takers.values()):
            take(None)

    def close(self) -> None:
        """Finish the file: last chunk, summary, index, footer."""
        if not self.bag.closed:
            self.bag.close()
            total = sum(self.counts.values())
            # After shutdown the rosout publisher is gone: say it on stderr.
            print(f"[recorder] wrote {total} messages on {len(self.counts)} topics to {self.path}",
                  file=sys.stderr, flush=True)


def main(args: list[str] | None = None) -> int:
    return run_node("recorder", RecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())
