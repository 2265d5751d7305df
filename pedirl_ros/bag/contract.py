"""The pedirl topic contract read back from a recording: episodes, the run configuration, the rest.

`EpisodeStream(reader)` decodes the contract's topics (msg_docs/) with the hand-written CDR decoders
and feeds bag.episodes.EpisodeBuilder; iterating it yields each Episode as soon as it is closed, so
memory does not grow with the length of the recording. Topics outside the contract, or with another
type than the contract's, are listed in `unknown_topics` / `notes` and otherwise left alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

from pedirl_ros.bag import cdr
from pedirl_ros.bag.episodes import Episode, EpisodeBuilder, parse_json_event
from pedirl_ros.bag.errors import BagError
from pedirl_ros.bag.reader import BagReader, ChannelInfo
from pedirl_ros.bag.schemas import normalize_type
from pedirl_ros.core.observation import Sample, message_problem
from pedirl_ros.core.safeload import try_json

CONTRACT_TYPES: dict[str, str] = {
    "reward": "std_msgs/msg/String",
    "episode": "std_msgs/msg/String",
    "pose": "geometry_msgs/msg/PoseStamped",
    "hypotheses": "std_msgs/msg/String",
    "belief": "std_msgs/msg/Float64MultiArray",
    "estimate": "std_msgs/msg/String",
    "trajectory": "geometry_msgs/msg/PoseArray",
    "world_markers": "visualization_msgs/msg/MarkerArray",
    "plan": "nav_msgs/msg/Path",
    "odom": "nav_msgs/msg/Odometry",
    "observed_episode": "std_msgs/msg/String",
    "status": "std_msgs/msg/String",
    "diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}
"""Topic leaf name -> message type of the contract (msg_docs/topics.md). `diagnostics` is the absolute
`/diagnostics` (every node's health); the others are relative to a node's namespace."""

ABSOLUTE_TOPICS = frozenset({"diagnostics"})
"""Contract leaves that are absolute names (`/diagnostics`), whatever a node's namespace."""


def contract_topics(namespace: str) -> dict[str, str]:
    """Full topic name -> type of every contract topic for nodes in `namespace` ('/show' or 'show'; '/'
    for none): the relative ones under it, the absolute ones (/diagnostics) as they are."""
    prefix = "/" + namespace.strip("/") + "/" if namespace.strip("/") else "/"
    return {("/" + leaf if leaf in ABSOLUTE_TOPICS else prefix + leaf): ty for leaf, ty in CONTRACT_TYPES.items()}


LEGACY_STATUS = ("diagnostics", "std_msgs/msg/String")
"""Recordings made before `status` existed carry the same JSON as std_msgs/String on `<ns>/diagnostics`."""

_NO_PROBLEM = ("", "")

_ANALYSED = ("reward", "episode", "observed_episode", "pose", "hypotheses", "belief", "estimate", "status",
             "trajectory")

POSE_TYPES: dict[str, str] = {
    "geometry_msgs/msg/PoseStamped": "pose",
    "geometry_msgs/msg/PoseWithCovarianceStamped": "pose_with_covariance",
    "nav_msgs/msg/Odometry": "odometry",
}
"""Message types the observer reads positions from (its `pose_type` parameter names them)."""


def split_topic(topic: str) -> tuple[str, str]:
    """``/show/pose`` -> (``show``, ``pose``); ``/pose`` -> (``""``, ``pose``)."""
    parts = topic.strip("/").rsplit("/", 1)
    return ("", parts[0]) if len(parts) == 1 else (parts[0], parts[1])


def flatten_metadata(metadata: list[tuple[str, dict[str, str]]] | tuple) -> dict[str, object]:
    """Every metadata record's key/values (but rosbag2's own) in one flat dict; JSON values are parsed and
    nested objects flattened with ``.`` (``observer.lambda``). Later records win."""
    flat: dict[str, object] = {}

    def put(prefix: str, value: object) -> None:
        if isinstance(value, dict):
            for k, v in value.items():
                put(f"{prefix}.{k}" if prefix else str(k), v)
        else:
            flat[prefix] = value

    for name, data in metadata:
        if name == "rosbag2":
            continue  # rosbag2's own BagMetadata (topics, counts), not the run's configuration
        for key, text in data.items():
            value, problem = try_json(text) if isinstance(text, str) else (None, "not text")
            if problem:
                value = text
            put(key, value)
    return flat


def config_value(flat: dict[str, object], key: str, condition: str = "") -> object | None:
    """A configuration value, most specific first: ``<condition>.observer.<key>``, ``<condition>.<key>``,
    ``observer.<key>``, ``<key>`` (``/`` separators are accepted for ``.``)."""
    cands = []
    if condition:
        cands += [f"{condition}.observer.{key}", f"{condition}.{key}"]
    cands += [f"observer.{key}", key]
    norm = {k.replace("/", ".").strip("."): v for k, v in flat.items()}
    for c in cands:
        if c in norm and norm[c] not in (None, ""):
            return norm[c]
    return None


def _pose_sample(data: bytes) -> Sample:
    p = cdr.decode_pose_stamped(data)
    reason, detail = message_problem(p.z, (p.qx, p.qy, p.qz, p.qw))
    return Sample(p.x, p.y, p.stamp_ns, p.frame_id, reason, detail)


def _covariance_sample(decode: Callable[[bytes], cdr.PoseWithCovariance]) -> Callable[[bytes], Sample]:
    def read(data: bytes) -> Sample:
        p = decode(data)
        reason, detail = message_problem(p.z, (p.qx, p.qy, p.qz, p.qw), p.covariance)
        return Sample(p.x, p.y, p.stamp_ns, p.frame_id, reason, detail)

    return read


SAMPLE_READERS: dict[str, Callable[[bytes], Sample]] = {
    "pose": _pose_sample,
    "pose_with_covariance": _covariance_sample(cdr.decode_pose_with_covariance_stamped),
    "odometry": _covariance_sample(cdr.decode_odometry),
}
"""pose_type -> the function that reads one serialized message of it as a Sample (position_sample's)."""


POSITION_READERS: dict[str, Callable[[bytes], tuple[float, float, int, str] | None]] = {
    "pose_with_covariance": cdr.clean_position_reader(child_frame=False),
    "odometry": cdr.clean_position_reader(child_frame=True),
}
"""pose_type -> (x, y, stamp_ns, frame_id) of a serialized message with no problem in the rest of it (the
Sample its SAMPLE_READERS entry would give, problem-free), else None: the observer node's test for a robot
dwelling in its cell (core.observation.CellTracker.dwelling) before any full decode."""


def position_sample(pose_type: str, data: bytes) -> Sample:
    """A serialized position message (`pose_type` pose | pose_with_covariance | odometry) as the pipeline's
    Sample: what the observer node and offline replay both feed to core.observation. BagError if truncated."""
    return SAMPLE_READERS[pose_type](data)


class EpisodeStream:
    """Iterate the episodes of one recording (see the module docstring)."""

    def __init__(self, reader: BagReader, flat_metadata: dict[str, object] | None = None) -> None:
        """flat_metadata: the recording's flattened metadata; its `pose_topic` (per condition) names the
        topic the observer watched (e.g. ``odom``), default ``pose``."""
        self.reader = reader
        self._flat = flat_metadata or {}
        self.builder = EpisodeBuilder()
        self.unknown_topics: dict[str, str] = {}
        self.wrong_type: dict[str, str] = {}
        self.undecodable: dict[str, int] = {}
        self._kind: dict[int, str | None] = {}
        self.conditions: set[str] = set()
        self.observer_config: dict[str, dict] = {}
        """condition -> the observer node's configuration (its `status` JSON, key "config")."""
        self.world_sources: dict[str, str] = {}
        """condition -> the world file the planner loaded (`hypotheses` JSON, key "source")."""

    def _classify(self, channel: ChannelInfo) -> str | None:
        kind = self._kind.get(channel.id, "?")
        if kind != "?":
            return kind
        cond, leaf = split_topic(channel.topic)
        got = normalize_type(channel.schema_name, strict=False)
        # The topic the observer watched: the run's metadata, else the observer's own status (config.pose_topic,
        # latched, so recorded first), else `pose`.
        named = config_value(self._flat, "pose_topic", cond) or self.observer_config.get(cond, {}).get("pose_topic")
        pose_leaf = str(named or "pose").strip("/").rsplit("/", 1)[-1]
        if leaf == pose_leaf and got in POSE_TYPES and channel.message_encoding == "cdr":
            self._kind[channel.id] = f"pose:{POSE_TYPES[got]}"
            return self._kind[channel.id]
        if named is None and got in POSE_TYPES and leaf != "pose":
            return None  # undecided until the observer's status names its topic: asked again next time
        expected = CONTRACT_TYPES.get(leaf)
        if (leaf, got) == LEGACY_STATUS:
            leaf, expected = "status", got
        if leaf == "pose" and pose_leaf != "pose":
            self._kind[channel.id] = None  # the planner's poses: the observer watched another topic
            return None
        if expected is None:
            self.unknown_topics[channel.topic] = got
            kind = None
        elif got != expected:
            self.wrong_type[channel.topic] = f"expected {expected}, got {got or 'no schema'}"
            kind = None
        elif channel.message_encoding != "cdr":
            self.wrong_type[channel.topic] = f"expected cdr encoding, got {channel.message_encoding!r}"
            kind = None
        else:
            kind = leaf if leaf in _ANALYSED else None
        self._kind[channel.id] = kind
        return kind

    def __iter__(self) -> Iterator[Episode]:
        b = self.builder
        decode_string = cdr.decode_string
        # channel id -> (kind, condition), once the channel is classified (a channel whose kind is still
        # undecided is asked again with each message)
        route: dict[int, tuple[str | None, str]] = {}
        for m in self.reader.messages():
            channel = m.channel
            entry = route.get(channel.id)
            if entry is None:
                kind = self._classify(channel)
                entry = (kind, split_topic(channel.topic)[0])
                if channel.id in self._kind:
                    route[channel.id] = entry
            kind, cond = entry
            if kind is None:
                continue
            t = m.log_time
            try:
                if kind == "estimate":
                    b.estimate(cond, t, decode_string(m.data))
                elif kind == "belief":
                    b.belief(cond, t, cdr.decode_float64_multiarray(m.data).data, floats=True)
                elif kind == "pose:pose":
                    stamp, frame, x, y, z, qx, qy, qz, qw = cdr.decode_pose_stamped(m.data)
                    problem = _NO_PROBLEM if math.isfinite(z + qx + qy + qz + qw) else message_problem(
                        z, (qx, qy, qz, qw))
                    done = b.planned_pose(cond, t, x, y, stamp, frame, problem)
                    if done:
                        yield from done
                elif kind.startswith("pose:"):
                    yield from self._pose(cond, t, kind[5:], m.data)
                elif kind == "reward":
                    self.conditions.add(cond)
                    yield from b.reward(cond, t, decode_string(m.data))
                elif kind in ("episode", "observed_episode"):
                    self.conditions.add(cond)
                    yield from b.episode_event(cond, t, decode_string(m.data))
                elif kind == "hypotheses":
                    text = decode_string(m.data)
                    b.hypotheses(cond, text)
                    payload = parse_json_event(text)
                    if payload and isinstance(payload.get("source"), str):
                        self.world_sources[cond] = payload["source"]
                elif kind == "status":
                    payload = parse_json_event(decode_string(m.data))
                    if payload and isinstance(payload.get("config"), dict):
                        self.observer_config[cond] = payload["config"]
                elif kind == "trajectory":
                    stamp, _frame, poses = cdr.decode_pose_array(m.data)
                    b.trajectory(cond, t, tuple((p[0], p[1]) for p in poses), stamp_ns=stamp)
            except BagError:
                self.undecodable[channel.topic] = self.undecodable.get(channel.topic, 0) + 1
        yield from b.finish()

    def _pose(self, cond: str, t: int, pose_type: str, data: bytes) -> list[Episode]:
        """One position message -> EpisodeBuilder.pose, read as the observer node reads it."""
        s = position_sample(pose_type, data)
        return self.builder.pose(cond, t, s.x, s.y, stamp_ns=s.stamp_ns, frame_id=s.frame_id,
                                 problem=(s.problem_reason, s.problem_detail), continuous=pose_type != "pose")

    def messages_about_topics(self) -> list[str]:
        """One line per problem with topics (unknown, wrong type, undecodable), for the user."""
        lines = []
        if self.unknown_topics:
            listed = ", ".join(f"{t} ({ty})" for t, ty in sorted(self.unknown_topics.items()))
            lines.append(f"{self.reader.name}: topics outside the pedirl contract, ignored: {listed}")
        for t, why in sorted(self.wrong_type.items()):
            lines.append(f"{self.reader.name}: topic {t}: {why}; ignored")
        for t, n in sorted(self.undecodable.items()):
            lines.append(f"{self.reader.name}: topic {t}: {n} message(s) could not be decoded; skipped")
        return lines
