"""MCAP writing the way rosbag2 does it, from raw CDR bytes, without rclpy.

File layout (what a reader may rely on; msg_docs/recording.md says the same):
- header profile ``ros2``; one schema per message type, name ``pkg/msg/Type``, encoding ``ros2msg``,
  data the complete definition as rosbag2 builds it (pedirl_ros.bag.schemas); one channel per topic,
  message encoding ``cdr``, channel metadata ``offered_qos_profiles`` (rosbag2's YAML list of QoS
  profiles) and ``topic_type_hash`` (``RIHS01_...``, empty when unknown);
- messages in chunks, each followed by its message indexes; log time = receive time (int ns),
  publish time = the sender's time where known, else the receive time; sequence = per-channel counter;
- metadata records (e.g. ``pedirl``, the run configuration as string key/values);
- on close(): the ``rosbag2`` metadata record (``serialized_metadata``: rosbag2's BagMetadata YAML,
  version 9: topics, their QoS, type hashes, message counts, start time and duration), then the summary
  (schemas, channels, statistics, chunk and metadata indexes) and the footer.

Crash safety: a chunk is closed when it reaches `chunk_size` bytes OR when its oldest message is
`flush_interval_ns` old, and the file is flushed to the OS after every chunk. A writer killed with
SIGKILL therefore loses at most the last `flush_interval_ns` of messages (plus one chunk being
written); everything before is in complete chunks that a reader can recover without the summary.
Call `flush_if_due()` from a timer so that a quiet topic does not hold its last messages in memory.
"""

from __future__ import annotations

import itertools
import os
import struct
import time
from pathlib import Path
from types import TracebackType

from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer

from pedirl_ros import __version__
from pedirl_ros.bag.errors import BagError
from pedirl_ros.bag.schemas import message_definition, normalize_type

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
QOS_METADATA_KEY = "offered_qos_profiles"
TYPE_HASH_METADATA_KEY = "topic_type_hash"
ROSBAG2_METADATA_NAME = "rosbag2"
ROSBAG2_METADATA_VERSION = 9
"""rosbag2's BagMetadata version (Jazzy and Kilted)."""
LIBRARY = f"pedirl_ros {__version__} (mcap writer, rosbag2 conventions)"

COMPRESSIONS = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD}
DEFAULT_CHUNK_SIZE = 256 * 1024
DEFAULT_FLUSH_INTERVAL_NS = 250_000_000
_RECORD_OVERHEAD = 31
"""Bytes a Message record adds to its payload (opcode, length, channel, sequence, two times)."""
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
"""A Message record before its data: opcode 0x05, record length, channel id, sequence, log and publish time."""
_MESSAGE_OPCODE = 0x05


class BagWriter:
    """Write a rosbag2-style MCAP file from serialized (CDR) messages.

    Usage::

        with BagWriter("run.mcap", compression="zstd") as bag:
            cid = bag.add_channel("/show/pose", "geometry_msgs/msg/PoseStamped", qos_yaml)
            bag.write(cid, time.time_ns(), cdr_bytes)
            bag.add_metadata("pedirl", {"world": "exp2"})

    The writer refuses to overwrite an existing file unless `overwrite` is True. Not thread-safe: call
    it from one thread (the recorder's executor).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        *,
        flush_interval_ns: int = DEFAULT_FLUSH_INTERVAL_NS,
        overwrite: bool = False,
        installed_definitions: bool = True,
        ros_distro: str | None = None,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f"compression: expected one of {', '.join(COMPRESSIONS)}, got {compression!r}")
        if not (isinstance(chunk_size, int) and chunk_size > 0):
            raise BagError(f"chunk_size: expected a positive number of bytes, got {chunk_size!r}")
        if not (isinstance(flush_interval_ns, int) and flush_interval_ns > 0):
            raise BagError(f"flush_interval_ns: expected a positive integer, got {flush_interval_ns!r}")
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise BagError(f"{self.path}: already exists; choose another output (no overwriting)")
        if not self.path.parent.is_dir():
            raise BagError(f"{self.path}: folder {self.path.parent} does not exist")
        try:
            self._stream = open(self.path, "wb")
        except OSError as exc:
            raise BagError(f"{self.path}: cannot open for writing: {exc.strerror}") from None
        self.compression = compression
        self.chunk_size = chunk_size
        self.flush_interval_ns = flush_interval_ns
        self._installed = installed_definitions
        self.ros_distro = os.environ.get("ROS_DISTRO", "") if ros_distro is None else ros_distro
        # The mcap Writer never closes a chunk on its own (huge chunk_size): we decide, and flush after.
        self._writer = Writer(self._stream, chunk_size=2**62, compression=COMPRESSIONS[compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._stream.flush()
        self._fast = _FastMessages.of(self._writer)
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._channel_types: dict[int, str] = {}
        self._channel_info: dict[int, tuple[str, str, str]] = {}
        """channel id -> (topic, offered_qos_profiles YAML, type hash), for the rosbag2 record."""
        self._sequence: dict[int, int] = {}
        self._first_ns: int | None = None
        self._last_ns: int | None = None
        self._pending_bytes = 0
        self._pending_since: int | None = None
        self.message_count = 0
        self.chunk_count = 0
        self.closed = False

    # ------------------------------------------------------------------ channels

    def add_schema(self, type_name: str, definition: str | None = None) -> int:
        """Register a message type's schema once (its complete definition as rosbag2 builds it, encoding
        ``ros2msg``, or ``ros2idl`` for a type installed only as .idl); returns its id."""
        self._check_open()
        type_name = normalize_type(type_name)
        if type_name not in self._schemas:
            if definition is None:
                found = message_definition(type_name, installed=self._installed)
                encoding, text = found.encoding, found.text
            else:
                encoding, text = SCHEMA_ENCODING, definition
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding=encoding, data=text.encode("utf-8")
            )
        return self._schemas[type_name]

    def add_channel(
        self,
        topic: str,
        type_name: str,
        qos_profiles_yaml: str = "",
        *,
        definition: str | None = None,
        metadata: dict[str, str] | None = None,
        type_hash: str = "",
    ) -> int:
        """Register a topic of one type; returns the channel id to pass to write().

        qos_profiles_yaml: the publishers' offered QoS as rosbag2 writes it (see `qos_profiles_yaml()`).
        type_hash: the type's ``RIHS01_<hex>`` hash as the publishers announce it, "" when unknown.
        Adding the same topic and type again returns the existing id.
        """
        self._check_open()
        if not topic.startswith("/"):
            raise BagError(f"topic {topic!r}: expected an absolute ROS name starting with '/'")
        type_name = normalize_type(type_name)
        key = (topic, type_name)
        if key in self._channels:
            return self._channels[key]
        schema_id = self.add_schema(type_name, definition)
        channel_metadata = {QOS_METADATA_KEY: qos_profiles_yaml, TYPE_HASH_METADATA_KEY: type_hash}
        channel_metadata.update(metadata or {})
        cid = self._writer.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id, metadata=channel_metadata
        )
        self._channels[key] = cid
        self._channel_types[cid] = type_name
        self._channel_info[cid] = (topic, qos_profiles_yaml, channel_metadata[TYPE_HASH_METADATA_KEY])
        self._sequence[cid] = 0
        return cid

    # ------------------------------------------------------------------ data

    def write(
        self, channel_id: int, log_time_ns: int, cdr_bytes: bytes, publish_time_ns: int | None = None
    ) -> None:
        """Append one serialized message (log time = receive time, int ns since the epoch)."""
        if self.closed:
            raise BagError(f"{self.path}: the writer is closed")
        if channel_id not in self._sequence:
            raise BagError(f"channel id {channel_id}: not registered with add_channel")
        seq = self._sequence[channel_id] = self._sequence[channel_id] + 1
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        data = cdr_bytes if type(cdr_bytes) is bytes else bytes(cdr_bytes)
        if self._fast is not None:
            self._fast.add(channel_id, log_time_ns, data, publish_time_ns, seq)
        else:
            self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, data=data,
                                     publish_time=publish_time_ns, sequence=seq)
        self.message_count += 1
        if self._first_ns is None or log_time_ns < self._first_ns:
            self._first_ns = log_time_ns
        if self._last_ns is None or log_time_ns > self._last_ns:
            self._last_ns = log_time_ns
        now = time.monotonic_ns()
        if self._pending_since is None:
            self._pending_since = now
        self._pending_bytes += len(cdr_bytes) + _RECORD_OVERHEAD
        if self._pending_bytes >= self.chunk_size or now - self._pending_since >= self.flush_interval_ns:
            self.flush()

    def flush_if_due(self) -> bool:
        """Close the open chunk if its oldest message is flush_interval_ns old; True if it did."""
        if self.closed or self._pending_since is None:
            return False
        if time.monotonic_ns() - self._pending_since >= self.flush_interval_ns:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Close the open chunk (if it has messages), write it and its indexes, flush the file to the OS."""
        self._check_open()
        if self._pending_since is not None:
            self.chunk_count += 1
        self._writer.flush()
        self._pending_bytes = 0
        self._pending_since = None

    def add_metadata(self, name: str, data: dict[str, object]) -> None:
        """A metadata record: string keys and values (other values are converted with str()).

        The ``rosbag2`` record is the writer's own (written by close()); one passed here is left out.
        """
        self._check_open()
        if name == ROSBAG2_METADATA_NAME:
            return
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        self._stream.flush()

    # ------------------------------------------------------------------ closing

    def close(self) -> None:
        """Write the last chunk, the summary and the footer, and close the file. Idempotent."""
        if self.closed:
            return
        try:
            self.flush()
            self._writer.add_metadata(ROSBAG2_METADATA_NAME, {"serialized_metadata": self.rosbag2_metadata()})
            self._writer.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())
        finally:
            self._stream.close()
            self.closed = True

    def rosbag2_metadata(self) -> str:
        """rosbag2's BagMetadata (version 9) of what was written so far, as YAML (``serialized_metadata``).

        rosbag2 reads counts and times from the summary's statistics; this record adds what only it has:
        the metadata version, the topics with their QoS profiles and type hashes, the ROS distribution.
        """
        import yaml

        start = self._first_ns if self._first_ns is not None else 2**63 - 1
        duration = 0 if self._first_ns is None else self._last_ns - self._first_ns
        topics = []
        for cid, (topic, qos, type_hash) in self._channel_info.items():
            topics.append({
                "topic_metadata": {
                    "name": topic, "type": self._channel_types[cid], "serialization_format": MESSAGE_ENCODING,
                    "offered_qos_profiles": yaml.safe_load(qos) or [], "type_description_hash": type_hash,
                },
                "message_count": self._sequence[cid],
            })
        doc = {
            "version": ROSBAG2_METADATA_VERSION, "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration}, "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count, "topics_with_message_count": topics,
            "compression_format": "", "compression_mode": "", "relative_file_paths": [self.path.name],
            "files": [{"path": self.path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": self.message_count}],
            "custom_data": {}, "ros_distro": self.ros_distro,
        }
        return yaml.safe_dump(doc, sort_keys=False, default_flow_style=False)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def _check_open(self) -> None:
        if self.closed:
            raise BagError(f"{self.path}: the writer is closed")

    @property
    def channels(self) -> dict[tuple[str, str], int]:
        """(topic, type) -> channel id of every registered channel."""
        return dict(self._channels)


# ---------------------------------------------------------------------- QoS as rosbag2 writes it

_INFINITE = (9223372036, 854775807)
"""rosbag2's spelling of an infinite duration (RMW_DURATION_INFINITE) as sec, nsec."""


def _duration(ns: int | None) -> tuple[int, int]:
    if ns is None or ns >= 2**63 - 1:
        return _INFINITE
    ns = max(int(ns), 0)
    return ns // 1_000_000_000, ns % 1_000_000_000


def qos_profile_yaml(
    *,
    history: str = "unknown",
    depth: int = 0,
    reliability: str = "reliable",
    durability: str = "volatile",
    liveliness: str = "automatic",
    deadline_ns: int | None = None,
    lifespan_ns: int | None = None,
    liveliness_lease_duration_ns: int | None = None,
    avoid_ros_namespace_conventions: bool = False,
) -> str:
    """One QoS profile as a YAML list item, in rosbag2's (metadata version 9) field order and spelling.

    Policy names are lower case (keep_last, reliable, best_effort, transient_local, volatile, ...);
    durations None mean infinite (written as sec 9223372036, nsec 854775807, as rosbag2 does).
    """
    lines = [
        f"- history: {history}",
        f"  depth: {int(depth)}",
        f"  reliability: {reliability}",
        f"  durability: {durability}",
    ]
    for key, ns in (("deadline", deadline_ns), ("lifespan", lifespan_ns)):
        sec, nsec = _duration(ns)
        lines += [f"  {key}:", f"    sec: {sec}", f"    nsec: {nsec}"]
    lines.append(f"  liveliness: {liveliness}")
    sec, nsec = _duration(liveliness_lease_duration_ns)
    lines += ["  liveliness_lease_duration:", f"    sec: {sec}", f"    nsec: {nsec}"]
    avoid = "true" if avoid_ros_namespace_conventions else "false"
    lines.append(f"  avoid_ros_namespace_conventions: {avoid}")
    return "\n".join(lines)


def qos_profiles_yaml(profiles: list[dict]) -> str:
    """A list of profiles (keyword dicts for qos_profile_yaml) -> the ``offered_qos_profiles`` value."""
    return "\n".join(qos_profile_yaml(**p) for p in profiles) + ("\n" if profiles else "")


class _FastMessages:
    """mcap's Writer.add_message for a chunked writer whose chunks only we close (chunk_size 2**62), without
    building a Message object and writing it field by field: one packed header and the data appended to the
    open chunk, the chunk's message index and times and the file's statistics updated as add_message does,
    so the file is byte-identical (test/bag/test_recorder_writer.py compares the two). It reaches into the
    Writer's state: `of()` returns None (use add_message) unless that state looks as in the pinned mcap."""

    def __init__(self, chunk_builder, statistics) -> None:
        self._chunk = chunk_builder
        self._statistics = statistics

    @classmethod
    def of(cls, writer: Writer) -> _FastMessages | None:
        chunk_builder = getattr(writer, "_Writer__chunk_builder", None)
        statistics = getattr(writer, "_Writer__statistics", None)
        needed = ("message_indices", "message_start_time", "message_end_time", "num_messages", "record_writer")
        if chunk_builder is None or statistics is None or not all(hasattr(chunk_builder, n) for n in needed):
            return None
        if not hasattr(getattr(chunk_builder.record_writer, "_buffer", None), "tell"):
            return None
        if not all(hasattr(statistics, n) for n in ("message_count", "message_start_time", "message_end_time",
                                                    "channel_message_counts")):
            return None
        return cls(chunk_builder, statistics)

    def add(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int) -> None:
        stats, chunk = self._statistics, self._chunk
        if stats.message_count == 0:
            stats.message_start_time = log_time
        elif log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        if chunk.num_messages == 0:
            chunk.message_start_time = log_time
        elif log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = chunk.message_indices.get(channel_id)
        if not index:
            index = chunk.message_indices[channel_id] = _PackedIndex(channel_id=channel_id, records=[])
        buffer = chunk.record_writer._buffer  # a new one after each chunk
        index.records.append((log_time, buffer.tell()))
        chunk.num_messages += 1
        buffer.write(_MESSAGE_HEAD.pack(_MESSAGE_OPCODE, 22 + len(data), channel_id, sequence, log_time,
                                        publish_time))
        buffer.write(data)


class _PackedIndex(MessageIndex):
    """A chunk's message index for one channel that packs its (log time, offset) records in one call when
    the chunk is closed, where MessageIndex.write packs each number on its own (two calls per message):
    the same bytes."""

    def write(self, stream) -> None:
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 16)
        stream.write(struct.pack(f"<{2 * len(self.records)}Q", *itertools.chain.from_iterable(self.records)))
        stream.finish_record()
