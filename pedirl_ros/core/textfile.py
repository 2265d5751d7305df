"""Reading a user's text file (world, demonstrations) with one clear error for each way it can be wrong."""

from __future__ import annotations

from pathlib import Path

from pedirl_ros.core.errors import PedirlError


def read_text(path: Path, error: type[PedirlError], kind: str, *, encoding: str = "utf-8") -> str:
    """The file's text; `error` naming the file when it is missing, unreadable, not UTF-8 or binary.

    kind: what the file should be, for the message ("YAML", "demonstrations").
    """
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror}") from None
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError:
        raise error(f"{path}: not a text (UTF-8) {kind} file") from None
    if "\x00" in text:
        raise error(f"{path}: not a text {kind} file (contains NUL bytes)")
    return text
