"""Restores the planner's order between `episode` events and `pose` messages at the observer.

DDS orders messages within one topic, not across topics, and an rclpy executor with a backlog takes one
message per ready subscription per round: at a step period of 1 ms an observer that falls a few poses
behind sees episode k+1's `start` before the last poses of episode k (or the reverse), resets at the wrong
moment and refuses the rest as jumps. The planner's `start` event says how many poses follow
(`n_steps` + 1, the start cell first), so the observer can put the two streams back in order by counting:

- a pose is handled when no episode is being counted, or the current one still expects poses;
- a `start` / `end` event is handled when no episode is being counted, or the current one has all its poses;
- what cannot be handled yet is held, in arrival order, and handled as soon as it can (when both a held
  event and a held pose could go, the one that arrived first goes first);
- an `end` while poses wait for a `start` means that start was lost: the poses go first, as they came;
- a pose that ends the episode (`is_final`: it is on an absorbing cell) ends the counting of its episode
  even if poses are still expected: they were lost, and the next episode is counted right again;
- when the input has been quiet (nothing arrived between two calls of `release_overdue`) and something has
  been held for `hold_ns`, a final pose or a `start` was lost: counting ends and the held messages are
  handled as they came (the observer refuses what does not fit, as before). While the planner is still
  there (`source_alive`, the node's count of `episode` publishers), a reliable writer will still deliver
  what is missing, however slowly a lossy network repairs it: the wait is then `alive_hold_ns` instead.

Holding is by count, and time only counts while the input is quiet: a busy (or descheduled) observer takes
events far ahead of the poses queued behind them, and a plain time limit would mistake that for a loss.

Without `n_steps` in `start` (hand-written events, fuzzers) nothing is counted and every message is handled
at once, as before. No rclpy here: the node passes its callbacks in.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import Any

DEFAULT_HOLD_NS = 10_000_000_000
"""Longer than DDS takes to repair a lost sample (a reliable writer re-sends on the next heartbeat, 3 s by
default in Fast DDS): only a message that will never come is given up on."""

DEFAULT_ALIVE_HOLD_NS = 60_000_000_000
"""The wait while the planner that sent the episode is still publishing: its reliable writer repairs a lost
sample eventually (under heavy loss and load that took more than 10 s here), so giving up at `hold_ns`
would refuse poses that were about to be explained. Still bounded: a start that a late-matched reader never
receives from a live planner does not hold the observer for longer than this."""


class EpisodeSequencer:
    """Feeds `handle_event(msg, event)` and `handle_pose(msg)` in the planner's order."""

    def __init__(
        self,
        handle_event: Callable[[Any, dict], None],
        handle_pose: Callable[[Any], None],
        *,
        is_final: Callable[[Any], bool] | None = None,
        hold_ns: int = DEFAULT_HOLD_NS,
        alive_hold_ns: int = DEFAULT_ALIVE_HOLD_NS,
        source_alive: Callable[[], bool] | None = None,
        clock: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        self._handle_event = handle_event
        self._handle_pose = handle_pose
        self._is_final = is_final
        self._hold_ns = int(hold_ns)
        self._alive_hold_ns = max(int(alive_hold_ns), self._hold_ns)
        self._source_alive = source_alive
        self._clock = clock
        self.remaining: int | None = None
        """Poses the current episode still expects; None when no episode is being counted."""
        self._events: deque[tuple[int, int, Any, dict]] = deque()  # (arrival, time, msg, event)
        self._poses: deque[tuple[int, int, Any]] = deque()  # (arrival, time, msg)
        self._arrivals = 0
        self._waiting_start = False  # the counted episode's end is handled; poses wait for the next start
        self._arrivals_at_last_check = 0
        self.reordered = 0
        """How many messages had to be held (arrived before their turn)."""
        self.resynced = 0
        """How many times counting gave up on messages that did not come (lost): a final pose came early, an
        end came while poses waited for a start, or something was held for `hold_ns`."""

    @property
    def held(self) -> int:
        return len(self._events) + len(self._poses)

    def event(self, msg: Any, event: dict) -> None:
        """A parsed `start` or `end` event (a dict with key 'event')."""
        self._arrivals += 1
        self._events.append((self._arrivals, self._clock(), msg, event))
        if not self._event_ready():
            self.reordered += 1
        self._drain()

    def pose(self, msg: Any) -> None:
        self._arrivals += 1
        self._poses.append((self._arrivals, self._clock(), msg))
        if not self._pose_ready():
            self.reordered += 1
        self._drain()

    def release_overdue(self) -> None:
        """Call from a timer: give up waiting for what has been held longer than `hold_ns` (`alive_hold_ns`
        while the source is alive), if nothing has arrived since the previous call (a backlog being worked
        through is not a loss)."""
        quiet = self._arrivals == self._arrivals_at_last_check
        self._arrivals_at_last_check = self._arrivals
        if not quiet or not (self._events or self._poses):
            return
        now = self._clock()
        hold = self._hold_ns
        if self._source_alive is not None and self._source_alive():
            hold = self._alive_hold_ns
        if self._events and self.remaining and now - self._events[0][1] >= hold:
            self.resynced += 1
            self.remaining = 0  # the poses it waited for are lost: handle the event
        elif self._poses and self.remaining == 0 and now - self._poses[0][1] >= hold:
            self.resynced += 1
            self.remaining = None  # the `start` these poses wait for is lost: stop counting
            self._waiting_start = False
        self._drain()

    def _event_ready(self) -> bool:
        return self.remaining is None or self.remaining == 0

    def _pose_ready(self) -> bool:
        return self.remaining is None or self.remaining > 0

    def _drain(self) -> None:
        while True:
            if (self._waiting_start and self._events and self._poses
                    and self._events[0][3].get("event") == "end"):
                self.resynced += 1
                self.remaining = None  # the start of the held poses was lost: arrival order from here
                self._waiting_start = False
            event_first = self._events and self._event_ready() and not (
                self._poses and self._pose_ready() and self._poses[0][0] < self._events[0][0])
            if event_first:
                _, _, msg, event = self._events.popleft()
                kind = event.get("event")
                n_steps = event.get("n_steps")
                if kind == "start":
                    counted = isinstance(n_steps, int) and not isinstance(n_steps, bool) and n_steps >= 0
                    self.remaining = n_steps + 1 if counted else None
                    self._waiting_start = False
                elif kind == "end" and self.remaining is not None:
                    self.remaining = 0  # poses from now on wait for the next start
                    self._waiting_start = True
                self._handle_event(msg, event)
                continue
            if self._poses and self._pose_ready():
                _, _, msg = self._poses.popleft()
                if self.remaining is not None:
                    self.remaining -= 1
                    if self.remaining > 0 and self._is_final is not None and self._is_final(msg):
                        self.resynced += 1
                        self.remaining = 0  # the episode's last pose came early: poses before it were lost
                self._handle_pose(msg)
                continue
            return
