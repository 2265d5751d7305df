"""Users' files in and out: one clear error for each way an input can be wrong, and outputs that are
either complete or absent.

Inputs (`read_bytes`, `read_text`): only regular files (a FIFO would block forever, /dev/zero never
ends; a symlink is followed and judged by what it points to), at most a size from core/limits.py.
Outputs (`atomic_output`): written to a unique temporary file beside the target, renamed over it only
when complete; on any error (disk full, unwritable folder, a too-long name) the temporary file is
removed and one line names the target and the reason.
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from pedirl_ros.core.errors import PedirlError


def os_reason(exc: OSError) -> str:
    """An OSError's reason in a few words ("No space left on device"), never a traceback."""
    if exc.strerror:
        return exc.strerror
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def open_regular(path: str | os.PathLike, error: type[PedirlError], kind: str) -> tuple[int, int]:
    """Open a regular file for reading: (fd, size). `error` when missing, not a regular file, unreadable.

    O_NONBLOCK on open, so that a FIFO cannot block the open itself; the fstat then refuses it.
    """
    text = os.fspath(path)
    try:
        fd = os.open(text, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise error(f"{text}: no such file") from None
    except IsADirectoryError:
        raise error(f"{text}: is a directory, expected a {kind} file") from None
    except OSError as exc:
        raise error(f"{text}: cannot read: {os_reason(exc)}") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise error(f"{text}: is a directory, expected a {kind} file")
        if not stat.S_ISREG(info.st_mode):
            raise error(f"{text}: not a regular file ({_file_kind(info.st_mode)}), expected a {kind} file")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd, info.st_size


def _file_kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a plain file"


def read_bytes(path: str | os.PathLike, error: type[PedirlError], kind: str, *, max_bytes: int) -> bytes:
    """The whole content of a regular file of at most max_bytes (a limit of core/limits.py)."""
    fd, size = open_regular(path, error, kind)
    try:
        if size > max_bytes:
            raise error(f"{os.fspath(path)}: {size:,} bytes, over the limit of {max_bytes:,} bytes for a {kind} file")
        with os.fdopen(fd, "rb", closefd=False) as stream:
            raw = stream.read(max_bytes + 1)  # the file may grow after the fstat
    except OSError as exc:
        raise error(f"{os.fspath(path)}: cannot read: {os_reason(exc)}") from None
    finally:
        os.close(fd)
    if len(raw) > max_bytes:
        raise error(f"{os.fspath(path)}: over the limit of {max_bytes:,} bytes for a {kind} file")
    return raw


def read_text(path: Path, error: type[PedirlError], kind: str, *, encoding: str = "utf-8",
              max_bytes: int | None = None) -> str:
    """The file's text; `error` naming the file when it is missing, not a regular file, too large,
    unreadable, not UTF-8 or binary.

    kind: what the file should be, for the message ("YAML", "demonstrations"). max_bytes: default
    LIMITS.world_file_bytes.
    """
    from pedirl_ros.core.limits import LIMITS

    raw = read_bytes(path, error, kind, max_bytes=LIMITS.world_file_bytes if max_bytes is None else max_bytes)
    try:
        text = raw.decode(encoding)
    except UnicodeDecodeError:
        raise error(f"{path}: not a text (UTF-8) {kind} file") from None
    if "\x00" in text:
        raise error(f"{path}: not a text {kind} file (contains NUL bytes)")
    return text


class OutputError(PedirlError):
    """An output file cannot be written (folder missing or not a folder, no permission, disk full, name
    too long): nothing is left at the target."""


def check_output_target(path: str | os.PathLike, *, force: bool = True) -> Path:
    """Refuse an output target that is not (or would not be) a regular file: a directory, a device, a
    FIFO, or a path whose folder is a file or missing. Without `force`, an existing file is refused too."""
    target = Path(path)
    folder = target.parent
    if not target.name:
        raise OutputError(f"{path}: not a file name")
    try:
        info = os.stat(target)
    except FileNotFoundError:
        info = None
    except NotADirectoryError:
        raise OutputError(f"{path}: cannot write: {_folder_problem(folder)}") from None
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {_reason_for(exc, target)}") from None
    if info is not None:
        if stat.S_ISDIR(info.st_mode):
            raise OutputError(f"{path}: is a directory")
        if not stat.S_ISREG(info.st_mode):
            raise OutputError(f"{path}: not a regular file ({_file_kind(info.st_mode)}); refusing to replace it")
        if not force:
            raise OutputError(f"{path}: already exists (use --force to replace it)")
    elif not folder.is_dir():
        raise OutputError(f"{path}: cannot write: {_folder_problem(folder)}")
    return target


def ensure_folder(folder: str | os.PathLike) -> Path:
    """Create a folder and its parents if missing; OutputError (one line) when a part of it is a file,
    or it cannot be created (no permission, name too long, disk full)."""
    path = Path(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise OutputError(f"{folder}: cannot create the folder: {_folder_problem(path / 'x')}") from None
    except NotADirectoryError:
        raise OutputError(f"{folder}: cannot create the folder: {_folder_problem(path)}") from None
    except OSError as exc:
        raise OutputError(f"{folder}: cannot create the folder: {_reason_for(exc, path)}") from None
    return path


def _folder_problem(folder: Path) -> str:
    for part in [folder, *folder.parents]:
        if part.exists() and not part.is_dir():
            return f"{part} is not a folder"
        if part.is_dir():
            break
    return f"no folder {folder}"


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike, mode: str = "w", *, newline: str | None = None,
                  encoding: str | None = "utf-8", force: bool = True, make_folders: bool = False) -> Iterator[IO]:
    """Open a temporary file beside `path`; on success it is flushed, fsynced and renamed to `path`.

    On any exception inside the block or while finishing, the temporary file is removed; an OSError
    becomes OutputError (one line with the target and the reason). Refuses non-regular targets.
    make_folders: create the missing folders of `path` first.
    """
    if make_folders:
        ensure_folder(Path(path).parent)
    target = check_output_target(path, force=force)
    binary = "b" in mode
    try:
        import tempfile  # here: only writers need it (start-up of every command)

        fd, tmp = tempfile.mkstemp(prefix=f".{target.name[:80]}.", suffix=".tmp", dir=target.parent or ".")
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {_reason_for(exc, target)}") from None
    try:
        os.fchmod(fd, _output_mode(target))  # mkstemp makes it 0600; the output gets an ordinary file's mode
        with os.fdopen(fd, mode, **({} if binary else {"newline": newline, "encoding": encoding})) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        _unlink_quietly(tmp)
        raise OutputError(f"{path}: cannot write: {_reason_for(exc, target)}") from None
    except BaseException:
        _unlink_quietly(tmp)
        raise


def _output_mode(target: Path) -> int:
    """The mode an output gets: the replaced file's, else what open() would give a new file (0666 less the
    umask, read from /proc so that no other thread sees os.umask changed; 0644 where /proc is missing)."""
    with contextlib.suppress(OSError):
        return stat.S_IMODE(os.stat(target).st_mode)
    with contextlib.suppress(OSError, ValueError), open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith("Umask:"):
                return 0o666 & ~int(line.split()[1], 8)
    return 0o644


def _reason_for(exc: OSError, target: Path) -> str:
    if exc.errno == errno.ENAMETOOLONG:
        return f"file name too long ({len(target.name)} characters)"
    return os_reason(exc)


def _unlink_quietly(path: str | os.PathLike) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


def write_text_atomic(path: str | os.PathLike, text: str, *, make_folders: bool = False) -> None:
    """Write a whole text file atomically (see atomic_output)."""
    with atomic_output(path, make_folders=make_folders) as stream:
        stream.write(text)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write a whole binary file atomically (see atomic_output)."""
    with atomic_output(path, "wb") as stream:
        stream.write(data)


FIGURE_FORMATS = ("png", "pdf", "svg", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")
"""The figure formats every verb that draws accepts, by the output file's suffix (no suffix: PNG)."""


def check_figure_target(path: str | os.PathLike) -> Path:
    """check_output_target for a figure, and its format (FIGURE_FORMATS) known: before the work, so a bad
    `--plot`/`--figure` path fails at once with one line."""
    suffix = Path(path).suffix.lstrip(".").lower()
    if suffix and suffix not in FIGURE_FORMATS:
        raise OutputError(f"{path}: unknown figure format '.{suffix}'; use one of "
                          + ", ".join(f".{f}" for f in FIGURE_FORMATS))
    return check_output_target(path)


def save_figure(fig, path: str | os.PathLike, *, dpi: int) -> None:
    """A matplotlib figure saved atomically; the format from the file's suffix (PNG by default)."""
    check_figure_target(path)
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    with atomic_output(path, "wb") as stream:
        fig.savefig(stream, format=fmt, dpi=dpi)
