"""A one-line progress bar on stderr for long CLI runs (shown only on a terminal unless forced)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``[#####.....] 12/40 bags  305 episodes  3.1 s`` redrawn in place at most 10 times a second.

    total may be None (unknown): the bar then shows counts only. Call `advance()` per item, `note()`
    to update the free text, `close()` at the end (it prints the final state and a newline); or hand
    `update` to a library function as its progress callback (done, total, text).
    logs: where the bar is not drawn (not a terminal), write one plain line per tenth of the total
    instead, for log files.
    """

    def __init__(self, total: int | None, unit: str, *, enabled: bool | None = None,
                 stream: TextIO | None = None, width: int = 24, logs: bool = False) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.logs = logs
        self._tenth = -1
        self.total = total
        self.unit = unit
        self.width = width
        self.done = 0
        self.text = ""
        self._start = time.monotonic()
        self._last = 0.0

    def advance(self, n: int = 1) -> None:
        self.done += n
        self._draw()

    def note(self, text: str) -> None:
        self.text = text
        self._draw()

    def update(self, done: int, total: int, text: str = "") -> None:
        """The progress callback of the library functions (core.fitting.fit_models): done of total, text."""
        self.done, self.total, self.text = done, total, text
        self._draw(force=done >= total)

    def line(self) -> str:
        elapsed = time.monotonic() - self._start
        if self.total:
            filled = int(self.width * min(self.done, self.total) / self.total)
            bar = "[" + "#" * filled + "." * (self.width - filled) + "] "
            count = f"{self.done}/{self.total} {self.unit}"
        else:
            bar, count = "", f"{self.done} {self.unit}"
        return f"{bar}{count}  {self.text}  {elapsed:.1f} s".rstrip()

    def _draw(self, force: bool = False) -> None:
        if not self.enabled:
            if self.logs and self.total:
                tenth = min(self.done, self.total) * 10 // self.total
                if tenth != self._tenth:
                    self._tenth = tenth
                    self.stream.write(self.line() + "\n")
                    self.stream.flush()
            return
        now = time.monotonic()
        if not force and now - self._last < 0.1:
            return
        self._last = now
        self.stream.write("\r\x1b[K" + self.line())
        self.stream.flush()

    def clear(self) -> None:
        """Erase the bar (before printing a warning line), it is redrawn on the next update."""
        if self.enabled:
            self.stream.write("\r\x1b[K")
            self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()
