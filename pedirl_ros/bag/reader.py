"""Reading MCAP recordings without ROS, including files whose writer was killed.

`BagReader` walks the file record by record itself (with the `mcap` package's record types), so that
a file without summary section or footer, or one that ends inside a record, is read as far as its
data goes; what was lost is said in `warnings`. Messages come out in log-time order within each chunk
(the order the recorder received them), one chunk in memory at a time.

Nothing in the file is trusted to size memory: a chunk is decompressed up to LIMITS.chunk_bytes at most
(whatever it claims), records inside a chunk are checked against their minimum sizes, and a chunk with
garbage in it is read up to the garbage and the rest skipped with a warning.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Metadata, Schema, Statistics

from pedirl_ros.bag.errors import BagError
from pedirl_ros.core.limits import LIMITS, cut, quote
from pedirl_ros.core.textfile import open_regular

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = struct.Struct("<BQ")
_MESSAGE_HEAD = struct.Struct("<HIQQ")
_CHUNK_OPCODES = (Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL)
"""The only records a chunk may hold (MCAP specification)."""
_RECORD_ERRORS = (struct.error, UnicodeDecodeError, ValueError, IndexError, TypeError, OverflowError)
"""What the mcap package's record parsers raise on bad bytes."""


class ChannelInfo(NamedTuple):
    """One channel (topic) of the recording."""

    id: int
    topic: str
    schema_id: int
    schema_name: str
    message_encoding: str
    metadata: dict[str, str]


class RawMessage(NamedTuple):
    """One recorded message, still serialized. Times are integer nanoseconds."""

    channel: ChannelInfo
    log_time: int
    publish_time: int
    data: bytes

    @property
    def topic(self) -> str:
        return self.channel.topic


@dataclass(frozen=True)
class TopicStats:
    """Per topic: its type, how many messages, first and last log time (ns)."""

    topic: str
    schema_name: str
    count: int
    first_ns: int
    last_ns: int

    @property
    def frequency_hz(self) -> float:
        """Mean rate between the first and the last message; nan with fewer than two."""
        span = self.last_ns - self.first_ns
        return (self.count - 1) / (span / 1e9) if self.count > 1 and span > 0 else float("nan")


@dataclass(frozen=True)
class BagInfo:
    """What `pedirl bag info` prints."""

    path: str
    size_bytes: int
    profile: str
    library: str
    complete: bool
    message_count: int
    start_ns: int | None
    end_ns: int | None
    topics: tuple[TopicStats, ...]
    metadata: tuple[tuple[str, dict[str, str]], ...]
    warnings: tuple[str, ...] = field(default=())

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9


def _record(opcode: int, body: bytes):
    """Parse one non-chunk record body with the mcap package's record types."""
    stream = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.HEADER:
        return Header.read(stream)
    if opcode == Opcode.SCHEMA:
        return Schema.read(stream)
    if opcode == Opcode.CHANNEL:
        return Channel.read(stream)
    if opcode == Opcode.METADATA:
        return Metadata.read(stream)
    if opcode == Opcode.FOOTER:
        return Footer.read(stream)
    if opcode == Opcode.STATISTICS:
        return Statistics.read(stream)
    if opcode == Opcode.CHUNK:
        return Chunk.read(stream)
    if opcode == Opcode.ATTACHMENT:
        return Attachment.read(stream)
    return None


class BagReader:
    """An MCAP file opened for reading; `BagError` (one line, names the file) if it is not one.

    Attributes filled by the opening scan (which skips over chunk bodies, so it is cheap):
        header: the Header record (profile, library).
        metadata: list of (name, {key: value}) metadata records, in file order.
        complete: True when the file has its footer (the writer finished it).
        warnings: what could not be read and why (killed writer, corrupt chunk, ...).
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.name = str(path)
        fd, self.size = open_regular(self.path, BagError, "recording (.mcap)")
        if self.size == 0:
            os.close(fd)
            raise BagError(f"{self.name}: empty file, not an MCAP recording")
        with os.fdopen(fd, "rb") as f:
            magic = f.read(len(MAGIC))
        if magic != MAGIC:
            raise BagError(f"{self.name}: not an MCAP file (it does not start with the MCAP magic bytes)")
        self.header: Header | None = None
        self.metadata: list[tuple[str, dict[str, str]]] = []
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.attachments: list[Attachment] = []
        self.statistics: Statistics | None = None
        self.complete = False
        self.warnings: list[str] = []
        self._data_end = self.size  # offset where the readable data ends
        self._topic_filter: set[str] | None = None
        self._scan()

    # ----------------------------------------------------------------- scanning

    def _records(self, f, *, read_chunks: bool) -> Iterator[tuple[int, int, bytes | None]]:
        """(offset, opcode, body) of each top-level record; chunk bodies are None unless read_chunks.

        Stops at the footer, at the end of the file, or where a record is cut off (recorded once in
        `warnings` during the scan).
        """
        f.seek(len(MAGIC))
        offset = len(MAGIC)
        while True:
            head = f.read(_RECORD_HEAD.size)
            if not head:
                return
            if len(head) < _RECORD_HEAD.size or offset + _RECORD_HEAD.size > self._data_end:
                self._cut(offset)
                return
            opcode, length = _RECORD_HEAD.unpack(head)
            body_start = offset + _RECORD_HEAD.size
            if body_start + length > self._data_end:
                self._cut(offset)
                return
            too_big = length > (LIMITS.chunk_bytes if opcode == Opcode.CHUNK else LIMITS.record_bytes)
            if too_big and read_chunks == (opcode == Opcode.CHUNK):
                self._warning(f"{self.name}: record at byte {offset}: {length:,} bytes, over the limit of "
                                     f"{LIMITS.chunk_bytes if opcode == Opcode.CHUNK else LIMITS.record_bytes:,}; "
                                     "skipped")
            if too_big or (opcode == Opcode.CHUNK and not read_chunks):
                f.seek(length, os.SEEK_CUR)
                body = None
            else:
                body = f.read(length)
            yield offset, opcode, body
            offset = body_start + length
            if opcode == Opcode.FOOTER:
                return

    def _warning(self, text: str) -> None:
        """Add a warning once (the same file may be read in several passes)."""
        if text not in self.warnings:
            self.warnings.append(text)

    def _cut(self, offset: int) -> None:
        if self._data_end == self.size and not self.complete:
            self._data_end = offset
            lost = self.size - offset
            self._warning(
                f"{self.name}: the file ends inside a record at byte {offset} ({lost} bytes cut off: the writer "
                "was probably killed); reading the data up to there (`pedirl bag recover` writes a complete copy)"
            )

    def _scan(self) -> None:
        with open(self.path, "rb") as f:
            saw_footer = False
            try:
                for _offset, opcode, body in self._records(f, read_chunks=False):
                    if body is None:
                        continue
                    record = _record(opcode, body)
                    if isinstance(record, Header):
                        self.header = record
                    elif isinstance(record, Schema):
                        self.schemas.setdefault(record.id, record)
                    elif isinstance(record, Channel):
                        self._add_channel(record)
                    elif isinstance(record, Metadata):
                        self.metadata.append((record.name, dict(record.metadata)))
                    elif isinstance(record, Statistics):
                        self.statistics = record
                    elif isinstance(record, Attachment):
                        self.attachments.append(record)
                    elif isinstance(record, Footer):
                        saw_footer = True
            except _RECORD_ERRORS as exc:
                raise BagError(f"{self.name}: corrupt MCAP record ({cut(str(exc))})") from None
            if self.header is None:
                raise BagError(f"{self.name}: not a readable MCAP file (no header record)")
            self.complete = saw_footer
            if not saw_footer and self._data_end == self.size:
                self._warning(
                    f"{self.name}: no summary section or footer (the writer did not finish the file: killed?); "
                    "reading the data as far as it goes (`pedirl bag recover` writes a complete copy)"
                )

    def _add_channel(self, record: Channel) -> ChannelInfo:
        info = self.channels.get(record.id)
        if info is None:
            schema = self.schemas.get(record.schema_id)
            info = ChannelInfo(
                id=record.id,
                topic=record.topic,
                schema_id=record.schema_id,
                schema_name=schema.name if schema is not None else "",
                message_encoding=record.message_encoding,
                metadata=dict(record.metadata),
            )
            self.channels[record.id] = info
        return info

    # ----------------------------------------------------------------- messages

    def _chunk_records(self, chunk: Chunk, offset: int) -> bytes | None:
        """The decompressed body of a chunk, or None (with a warning) when it cannot be read.

        At most LIMITS.chunk_bytes are decompressed whatever the chunk claims: a chunk bomb (a small
        chunk expanding to gigabytes) is skipped after that much.
        """
        limit = LIMITS.chunk_bytes
        where = f"{self.name}: chunk at byte {offset}"
        if chunk.uncompressed_size > limit:
            self._warning(f"{where} claims {chunk.uncompressed_size:,} bytes uncompressed, over the limit "
                                 f"of {limit:,}; skipped")
            return None
        try:
            if chunk.compression == "zstd":
                import zstandard

                with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data),
                                                                 read_across_frames=True) as stream:
                    data = stream.read(limit + 1)
            elif chunk.compression == "lz4":
                import lz4.frame

                data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=limit + 1)
            elif chunk.compression == "":
                data = chunk.data
            else:
                self._warning(f"{where}: unknown compression {quote(chunk.compression)}; skipped")
                return None
        except Exception as exc:
            self._warning(f"{where} cannot be decompressed ({cut(str(exc))}); skipped")
            return None
        if len(data) > limit:
            self._warning(f"{where} decompresses to more than {limit:,} bytes (the limit); skipped")
            return None
        if len(data) != chunk.uncompressed_size:
            self._warning(f"{where} decompresses to {len(data):,} bytes, not the {chunk.uncompressed_size:,} "
                                 "it claims; reading what is there")
        if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
            self._warning(f"{where} fails its CRC check; skipped")
            return None
        return data

    def _messages_in_chunk(self, data: bytes, channel_ids: set[int] | None,
                           where: str = "") -> list[RawMessage]:
        """The messages of a chunk's records (schemas and channels registered on the way).

        Stops with a warning at the first record that is not a message, schema or channel, that is
        shorter than its fixed fields, or that does not parse: what follows it cannot be trusted.
        """
        out: list[tuple[int, int, int, bytes]] = []
        view = memoryview(data)
        pos = 0
        n = len(data)
        while pos + _RECORD_HEAD.size <= n:
            opcode, length = _RECORD_HEAD.unpack_from(view, pos)
            body = pos + _RECORD_HEAD.size
            end = body + length
            problem = ""
            if end > n:
                problem = f"a record of {length:,} bytes runs past the end"
            elif opcode not in _CHUNK_OPCODES:
                problem = f"a record with opcode {opcode:#04x}, which a chunk cannot hold"
            elif opcode == Opcode.MESSAGE:
                if length < _MESSAGE_HEAD.size:
                    problem = f"a message record of {length} bytes (at least {_MESSAGE_HEAD.size})"
                else:
                    channel_id, _seq, log_time, publish_time = _MESSAGE_HEAD.unpack_from(view, body)
                    if channel_ids is None or channel_id in channel_ids:
                        out.append((log_time, channel_id, publish_time, bytes(view[body + _MESSAGE_HEAD.size:end])))
            else:
                try:
                    record = _record(opcode, bytes(view[body:end]))
                except _RECORD_ERRORS as exc:
                    problem = f"a {'schema' if opcode == Opcode.SCHEMA else 'channel'} record that does not parse " \
                              f"({cut(str(exc))})"
                else:
                    if isinstance(record, Schema):
                        self.schemas.setdefault(record.id, record)
                    else:
                        self._add_channel(record)
                        if channel_ids is not None and self._wanted(record.topic):
                            channel_ids.add(record.id)
            if problem:
                self._warning(f"{where or self.name}: {problem} at offset {pos}; the rest of it is skipped")
                break
            pos = end
        out.sort(key=lambda m: m[0])
        channels = self.channels
        return [RawMessage(channels[c], t, p, d) for t, c, p, d in out if c in channels]

    def find_channels(self) -> None:
        """Register the schemas and channels recorded inside chunks, for a file without a summary section
        (a killed recording): a pass over the chunks that keeps no message."""
        if self.complete:
            return
        for _ in self.messages(topics=()):
            pass

    def _wanted(self, topic: str) -> bool:
        return self._topic_filter is None or topic in self._topic_filter or any(
            topic.endswith("/" + t) for t in self._topic_filter
        )

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
        """Every message (or those whose topic is, or ends with `/` + one of, `topics`) in log-time order.

        The order is exact as long as no message is logged before messages of the chunk before the
        previous one (a recorder writes what it receives, so chunks overlap in time by little if at all):
        the messages of one chunk are held back until the next chunk shows they are earliest. Memory is
        two chunks. Unreadable chunks are skipped with a warning.
        """
        self._topic_filter = None if topics is None else set(topics)
        channel_ids: set[int] | None = None
        if topics is not None:
            channel_ids = {c.id for c in self.channels.values() if self._wanted(c.topic)}
        held: list[RawMessage] = []
        with open(self.path, "rb") as f:
            for offset, opcode, body in self._records(f, read_chunks=True):
                batch: list[RawMessage] | None = None
                if opcode == Opcode.CHUNK:
                    if body is None:  # over the size limit (warned)
                        continue
                    try:
                        chunk = _record(opcode, body)
                    except _RECORD_ERRORS as exc:
                        self._warning(f"{self.name}: chunk at byte {offset} is corrupt ({cut(str(exc))}); "
                                             "skipped")
                        continue
                    data = self._chunk_records(chunk, offset)
                    if data is not None:
                        batch = self._messages_in_chunk(data, channel_ids, f"{self.name}: chunk at byte {offset}")
                elif opcode == Opcode.MESSAGE and body is not None:
                    # Unchunked files: messages at the top level.
                    batch = self._messages_in_chunk(_RECORD_HEAD.pack(opcode, len(body)) + body, channel_ids)
                elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL) and body is not None:
                    self._messages_in_chunk(_RECORD_HEAD.pack(opcode, len(body)) + body, channel_ids)
                elif opcode == Opcode.DATA_END:
                    break
                if batch:
                    first = batch[0].log_time
                    ready = 0
                    while ready < len(held) and held[ready].log_time <= first:
                        ready += 1
                    yield from held[:ready]
                    held = held[ready:]
                    if held:
                        held = sorted(held + batch, key=lambda m: m.log_time)
                    else:
                        held = batch
        yield from held

    # ----------------------------------------------------------------- summary

    def info(self) -> BagInfo:
        """Counts and times per topic from one pass over the messages (no decoding)."""
        counts: dict[int, list[int]] = {}
        for m in self.messages():
            entry = counts.get(m.channel.id)
            if entry is None:
                counts[m.channel.id] = [1, m.log_time, m.log_time]
            else:
                entry[0] += 1
                entry[1] = min(entry[1], m.log_time)
                entry[2] = max(entry[2], m.log_time)
        topics = []
        for cid, channel in sorted(self.channels.items(), key=lambda kv: kv[1].topic):
            n, first, last = counts.get(cid, [0, 0, 0])
            topics.append(TopicStats(channel.topic, channel.schema_name, n, first, last))
        seen = [t for t in topics if t.count]
        header = self.header
        return BagInfo(
            path=self.name,
            size_bytes=self.size,
            profile=header.profile if header else "",
            library=header.library if header else "",
            complete=self.complete,
            message_count=sum(t.count for t in topics),
            start_ns=min((t.first_ns for t in seen), default=None),
            end_ns=max((t.last_ns for t in seen), default=None),
            topics=tuple(topics),
            metadata=tuple(self.metadata),
            warnings=tuple(self.warnings),
        )

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        return None
