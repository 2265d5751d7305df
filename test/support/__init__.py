"""Test helpers shared by the test packages (imported as `support`, `support.<module>`).

- `ROOT`, `DATA`: the repository and the test data folder;
- `script_command`: how to start a console script of the package;
- `complete_chunk_messages`: messages in the complete chunks of an MCAP file's bytes (independent of the
  package's reader).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "test" / "data"


def script_command(script: str) -> list[str]:
    """The venv's console script if installed next to the interpreter, else `python -m` its module."""
    candidate = Path(sys.executable).parent / script
    if candidate.exists():
        return [str(candidate)]
    modules = {"pedirl-planner": "pedirl_ros.nodes.planner", "pedirl-observer": "pedirl_ros.nodes.observer",
               "pedirl-recorder": "pedirl_ros.nodes.recorder", "pedirl-demo": "pedirl_ros.demo",
               "pedirl": "pedirl_ros.cli.main"}
    return [sys.executable, "-m", modules[script]]


def complete_chunk_messages(data: bytes) -> int:
    """Messages in the complete chunks of a (possibly truncated, still being written) MCAP file's bytes.

    Walks the records itself (independent of the project's reader): what a crash would leave readable.
    """
    import struct

    count, pos = 0, 8
    while pos + 9 <= len(data):
        opcode, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        body = data[pos + 9 : pos + 9 + length]
        if len(body) < length:
            break  # a record cut off by the crash
        if opcode == 0x06:  # Chunk: start, end, uncompressed size, crc, compression, records
            (name_len,) = struct.unpack_from("<I", body, 28)
            compression = body[32 : 32 + name_len].decode()
            records = body[32 + name_len + 8 :]
            inner = _decompress_chunk(compression, records, struct.unpack_from("<Q", body, 16)[0])
            i = 0
            while i < len(inner):
                count += inner[i] == 0x05
                i += 9 + struct.unpack_from("<Q", inner, i + 1)[0]
        pos += 9 + length
    return count


def _decompress_chunk(compression: str, data: bytes, size: int) -> bytes:
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    return data
