"""`pedirl bag recover`: a complete, indexed MCAP file from one whose writer was killed.

Everything the reader can still read (header, schemas, channels with their metadata, every message of
every readable chunk, metadata records, attachments) is written again with the `mcap` writer, which
adds the summary section, chunk and message indexes and the footer.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mcap.writer import CompressionType, Writer

from pedirl_ros.bag.errors import BagError
from pedirl_ros.bag.reader import BagReader
from pedirl_ros.core.textfile import OutputError, atomic_output, check_output_target


@dataclass(frozen=True)
class RecoverResult:
    """What was written: counts, and the reader's warnings about what could not be read."""

    source: str
    output: str
    source_complete: bool
    message_count: int
    channel_count: int
    metadata_count: int
    warnings: tuple[str, ...]


def recover(broken: str | os.PathLike, fixed: str | os.PathLike, *, overwrite: bool = False,
            compression: str = "zstd") -> RecoverResult:
    """Read `broken` as far as it goes and write a complete, indexed copy to `fixed`.

    Never writes to or over the input: refused when `fixed` is the input (same file by any path or
    link). The copy is written to a unique temporary file beside `fixed` and renamed over it when
    complete; a `fixed` that is not a regular file (a folder, a device, a FIFO) is refused even with
    `overwrite`; on any error no temporary file is left behind.
    """
    kinds = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
    if compression not in kinds:
        raise BagError(f"compression: expected one of {', '.join(kinds)}, got {compression!r}")
    src = BagReader(broken)
    out = Path(fixed)
    if _same_file(out, src.path):
        raise BagError(f"{fixed}: the output must be a different file from the input {src.name}")
    try:
        check_output_target(out, force=overwrite)
    except OutputError as exc:
        raise BagError(str(exc).replace("use --force to replace it", "pass --force to overwrite")) from None
    n_messages = 0
    channel_ids: dict[int, int] = {}
    with atomic_output(out, "wb", force=overwrite) as stream:
        writer = Writer(stream, compression=kinds[compression])
        header = src.header
        writer.start(profile=header.profile if header else "", library=header.library if header else "")
        schema_ids: dict[int, int] = {}

        def channel_id(channel) -> int:
            if channel.id not in channel_ids:
                schema = src.schemas.get(channel.schema_id)
                sid = 0
                if schema is not None:
                    if schema.id not in schema_ids:
                        schema_ids[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
                    sid = schema_ids[schema.id]
                channel_ids[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, sid, dict(channel.metadata)
                )
            return channel_ids[channel.id]

        for name, data in src.metadata:
            writer.add_metadata(name, data)
        for m in src.messages():
            writer.add_message(channel_id(m.channel), m.log_time, m.data, m.publish_time)
            n_messages += 1
        # Channels that never got a message are kept too (a subscriber may have matched nothing).
        for channel in list(src.channels.values()):
            channel_id(channel)
        for a in src.attachments:
            writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        writer.finish()
        if _same_file(out, src.path):  # replaced by the input while we read it (a race): do not rename
            raise BagError(f"{fixed}: the output became the input while recovering; nothing written")
    return RecoverResult(
        source=src.name,
        output=str(out),
        source_complete=src.complete,
        message_count=n_messages,
        channel_count=len(channel_ids),
        metadata_count=len(src.metadata),
        warnings=tuple(src.warnings),
    )


def _same_file(a: Path, b: Path) -> bool:
    """The same file by any path (symlinks, hard links, relative spellings)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False
