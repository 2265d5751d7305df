"""Rebuilding demonstration episodes from a recording's decoded messages (pure logic, no mcap, no ROS).

The topic contract (msg_docs/): under one namespace (the *condition*, e.g. ``show`` or ``do``), a
``reward`` message asks for an episode and names the true hypothesis (the planner queues requests, so
several rewards may come before their episodes); an ``episode`` start event (JSON) begins it, with its
id, world, mode and ``request`` (the 1-based number of the reward message it serves), and an end event
closes it, naming the demonstrated ``hypothesis`` (the truth; recordings made before it did fall back on
counting ``reward`` messages, which a recorder that missed one gets wrong, and say so in `notes`);
``pose`` messages are the demonstrator's positions (the start cell first; a robot's pose or odometry
stream when the observer watched one), ``belief`` messages the online observer's posterior after each
step, ``estimate`` says which step and which cell; ``trajectory`` is the planner's plan, published just
before its start event.

`EpisodeBuilder` is fed those messages in log-time order and hands out each `Episode` when the next
one starts in the same namespace (late beliefs of the last step still belong to it) or at `finish()`.
The observer's output can be recorded late: a reliable topic repaired by retransmission, or an observer
that fell behind, so that an episode's last beliefs come after the next episodes started. An `estimate`
names its episode, so a planner's episode that ended without its final estimate (`ended` true, or as many
estimates as its n_steps) is held back, and the beliefs and estimates that name it later go to it, not to
the episode open then; episodes are handed out in order. Held: at most `HOLD_EPISODES` closed episodes per
namespace beyond the open one (then the oldest goes as it is), with each namespace's queue of unserved
rewards.
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from pedirl_ros.core.limits import LIMITS
from pedirl_ros.core.safeload import try_json


@dataclass(frozen=True)
class Episode:
    """One demonstration as recorded.

    Fields:
        condition: the namespace that separates instances ("show", "do"; "" at the root).
        index: order of the episode among all episodes of the recording (0-based).
        hypothesis: the true hypothesis (the end event's, else the `reward` message's); None if unknown.
        episode_id, world, mode: from the `episode` start event (None if absent).
        complete: the `end` event was recorded.
        positions: float[n_poses, 2], the recorded (x, y) of each pose, in the map frame.
        stamps: int[n_poses], each pose's header stamp in ns; frames: each pose's frame_id; problems:
            (pose index, reason, detail) of poses whose message is unusable beyond the position
            (a non-finite orientation or covariance), as the observer node refuses them.
        start_cell: the planner's start cell (its `start` event), where the observer anchors.
        belief: float[n_beliefs, n_belief_hypotheses], the online posterior after each step, in the
            order of `belief_hypotheses` (the recording's `hypotheses` message).
        belief_steps: int[n_beliefs], the step each belief follows (from `estimate`), -1 where unknown.
        estimate_cells: the cell each `estimate` message names (the cell the observer saw entered), in
            recorded order; None where it names none.
        trajectory: float[n_planned, 2], the (x, y) of the planner's `trajectory` message for this episode
            (the start cell first), in the map frame; empty when none was recorded.
        planned_steps: the planner's number of steps (its start event's `n_steps`); None if absent.
        notes: what was odd about the episode (missing start, duplicate events, ...).
    """

    condition: str
    index: int
    hypothesis: str | None
    episode_id: str | None
    world: str | None
    mode: str | None
    start_ns: int
    end_ns: int | None
    complete: bool
    positions: np.ndarray
    belief: np.ndarray
    belief_steps: np.ndarray
    belief_hypotheses: tuple[str, ...] | None
    notes: tuple[str, ...] = ()
    truth: str = ""
    """Where `hypothesis` comes from: "end event", "reward messages" (older recordings), or ""."""
    stamps: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    frames: tuple[str, ...] = ()
    problems: tuple[tuple[int, str, str], ...] = ()
    start_cell: tuple[int, int] | None = None
    estimate_cells: tuple[tuple[int, int] | None, ...] = ()
    trajectory: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    planned_steps: int | None = None

    def samples(self):
        """The poses as core.observation.Sample, in recorded order (what the observer node was fed)."""
        from pedirl_ros.core.observation import Sample

        bad = {i: (reason, detail) for i, reason, detail in self.problems}
        out = []
        for i, (x, y) in enumerate(self.positions):
            reason, detail = bad.get(i, ("", ""))
            stamp = int(self.stamps[i]) if i < len(self.stamps) and self.stamps[i] >= 0 else None
            frame = (self.frames[i] if i < len(self.frames) else "") or None
            out.append(Sample(float(x), float(y), stamp, frame, reason, detail))
        return out

    @property
    def label(self) -> str:
        """Short name for messages: ``show/#3 (id 7)``."""
        ident = f" (id {self.episode_id})" if self.episode_id is not None else ""
        return f"{self.condition or '/'}#{self.index}{ident}"


@dataclass
class _Open:
    condition: str
    index: int
    start_ns: int
    hypothesis: str | None = None
    episode_id: str | None = None
    world: str | None = None
    mode: str | None = None
    started: bool = False
    planned: bool = False
    """Started by a planner's start event (not the observer's own, robot-driven one)."""
    complete: bool = False
    end_ns: int | None = None
    positions: list[tuple[float, float]] = field(default_factory=list)
    stamps: list[int] = field(default_factory=list)
    frames: list[str] = field(default_factory=list)
    problems: list[tuple[int, str, str]] = field(default_factory=list)
    start_cell: tuple[int, int] | None = None
    continuous: bool = False
    belief: list[tuple[float, ...]] = field(default_factory=list)
    observed_end: bool = False
    """An estimate with `ended` true was recorded: no more observer output belongs to it."""
    belief_steps: list[int] = field(default_factory=list)
    estimate_steps: list[int] = field(default_factory=list)
    estimate_cells: list[tuple[int, int] | None] = field(default_factory=list)
    trajectory: tuple[tuple[float, float], ...] | None = None
    planned_steps: int | None = None
    stamp_ns: int | None = None
    """The start event's `stamp_ns` (the planner's clock at the start)."""
    hypotheses: tuple[str, ...] | None = None
    notes: list[str] = field(default_factory=list)
    request: object = None
    truth: str = ""


HOLD_EPISODES = 16
"""Most closed episodes of a namespace held back for late observer output (see the module docstring)."""
_STEP_LIMIT = 2**63
"""Steps an `estimate` may name (int64); beyond it the step is unknown."""
_NOTHING: list[Episode] = []
"""No episode closed (never appended to)."""


def parse_json_event(text: str) -> dict | None:
    """A JSON object from a String message, or None if it is not one (or is beyond the limits of
    core/safeload.py: too deep, NaN, 1e999, a huge integer)."""
    value, _problem = try_json(text, max_bytes=LIMITS.record_bytes)
    return value if isinstance(value, dict) else None


def _int(value: object) -> int | None:
    """A JSON integer (not a bool), else None."""
    return value if isinstance(value, int) and not isinstance(value, bool) else None


def _cell(value: object) -> tuple[int, int] | None:
    """A JSON [i, j] of integers as a cell, else None."""
    if type(value) is list and len(value) == 2:  # (what JSON gives: a list, ints exactly int)
        i, j = value
        if type(i) is int and type(j) is int:
            return (i, j)
    if isinstance(value, list) and len(value) == 2 and all(_int(c) is not None for c in value):
        return (value[0], value[1])
    return None


def _first(payload: dict, *keys: str):
    for k in keys:
        if k in payload and payload[k] is not None:
            return payload[k]
    return None


class EpisodeBuilder:
    """Turns a time-ordered stream of contract messages into Episodes (see the module docstring)."""

    def __init__(self) -> None:
        self._open: dict[str, _Open] = {}
        self._hypotheses: dict[str, tuple[str, ...]] = {}
        self._hypotheses_world: dict[str, str] = {}
        self._rewards: dict[str, list[tuple[int, int, str]]] = {}  # condition -> unserved (number, t, name)
        self._n_rewards: dict[str, int] = {}
        self._count = 0
        self._truth_in_end: set[str] = set()  # conditions whose end events name the hypothesis
        self._said_fallback: set[str] = set()
        self._idle: dict[str, int] = {}
        self._closing: dict[str, tuple[_Open, int]] = {}  # condition -> (previous robot episode, next start stamp)
        self._held: dict[str, deque[_Open]] = {}  # condition -> closed episodes not handed out yet, in order
        self._named: set[str] = set()  # conditions whose estimates name a planner's episode
        self._last_belief: dict[str, _Open] = {}  # condition -> where its last belief went, until an estimate
        # condition -> (plan, its stamp) recorded before its episode's start event
        self._next_trajectory: dict[str, tuple[tuple[tuple[float, float], ...], int | None]] = {}
        self.notes: list[str] = []
        """Problems that belong to no episode (a pose before any episode, rewards never served, ...)."""

    # ----------------------------------------------------------------- feeding

    def _new(self, condition: str, t: int, hold_until: int | None = None) -> tuple[_Open, list[Episode]]:
        """A new open episode. hold_until: the new episode's start stamp (ns); a robot's episode before it
        is kept for positions stamped earlier that are recorded late (best-effort streams arrive late)."""
        done = self._flush(condition)
        old = self._open.pop(condition, None)
        if old is not None:
            if hold_until is not None and old.continuous:
                self._closing[condition] = (old, hold_until)
            else:
                done += self._retire(old)
        ep = _Open(condition=condition, index=self._count, start_ns=t,
                   hypotheses=self._hypotheses.get(condition))
        self._count += 1
        self._open[condition] = ep
        return ep, done

    def _close(self, condition: str) -> list[Episode]:
        ep = self._open.pop(condition, None)
        return self._flush(condition) + ([] if ep is None else self._retire(ep))

    def _retire(self, ep: _Open) -> list[Episode]:
        """A closed episode: queued behind any earlier one still held, and the queue handed out from its
        front as far as nothing more can come for it (or beyond HOLD_EPISODES)."""
        queue = self._held.setdefault(ep.condition, deque())
        queue.append(ep)
        return self._release(ep.condition)

    def _release(self, condition: str, everything: bool = False) -> list[Episode]:
        queue = self._held.get(condition)
        out = []
        while queue and (everything or len(queue) > HOLD_EPISODES or self._settled(queue[0])):
            out.append(self._finalize(queue.popleft()))
        return out

    def _settled(self, ep: _Open) -> bool:
        """No later estimate can name it: its final estimate was recorded (`ended`, or, from observers that
        did not say, as many estimates as its start event's n_steps), or it is not a planner's episode with an
        id, or this namespace's estimates name no episode (older recordings)."""
        return (ep.observed_end or not ep.planned or ep.episode_id is None or ep.condition not in self._named
                or (ep.planned_steps is not None and len(ep.estimate_steps) >= ep.planned_steps))

    def _finalize(self, ep: _Open) -> Episode:
        if ep.started and not ep.truth:
            self._truth_from_rewards(ep)
        return self._freeze(ep)

    def _flush(self, condition: str) -> list[Episode]:
        held = self._closing.pop(condition, None)
        return [] if held is None else self._retire(held[0])

    def _truth_from_rewards(self, ep: _Open) -> None:
        """An episode whose end event did not name the hypothesis: the `reward` message it served (older
        recordings), said once per namespace."""
        if ep.condition in self._truth_in_end:
            # this recording's end events name the truth, but this one's was not recorded (a killed
            # writer): the reward message its start event numbers, as best effort
            ep.hypothesis, _ = self._serve(ep.condition, ep.request, quiet=True)
            ep.truth = "reward messages" if ep.hypothesis is not None else ""
            ep.notes.append("no end event: the true hypothesis is the reward message it was numbered after"
                            if ep.hypothesis is not None else "no end event: true hypothesis unknown")
            return
        ep.hypothesis, note = self._serve(ep.condition, ep.request)
        ep.truth = "reward messages" if ep.hypothesis is not None else ""
        if note:
            ep.notes.append(note)
        if ep.condition not in self._said_fallback:
            self._said_fallback.add(ep.condition)
            self.notes.append(f"{ep.condition or '/'}: the end events do not name the hypothesis (a recording "
                              "made before they did): the truth is taken from the `reward` messages, counted")

    def _serve(self, condition: str, request: object, *, quiet: bool = False) -> tuple[str | None, str]:
        """The reward an episode serves: the one numbered `request`, else the oldest valid one. quiet: no
        notes about older rewards skipped (their numbering is not trusted)."""
        queue = self._rewards.get(condition, [])
        if isinstance(request, int) and not isinstance(request, bool):
            for i, (number, _t, name) in enumerate(queue):
                if number == request:
                    for n_old, t_old, old in ([] if quiet else queue[:i]):
                        self.notes.append(f"{condition or '/'}: reward message {n_old} ({old!r}, t={t_old}) "
                                          "never started an episode (refused by the planner?)")
                    del queue[: i + 1]
                    return name, ""
        valid = self._hypotheses.get(condition)
        for i, (_number, _t, name) in enumerate(queue):
            if valid is None or name in valid:
                del queue[: i + 1]
                note = "" if request is None else f"no reward message numbered {request}: took the oldest one"
                return name, note
        return None, "no reward message before its start event: true hypothesis unknown"

    def reward(self, condition: str, t: int, hypothesis: str) -> list[Episode]:
        """A `reward` message: queued until the episode serving it ends (older recordings take the truth
        from it). Returns closed episodes (none)."""
        n = self._n_rewards[condition] = self._n_rewards.get(condition, 0) + 1
        self._rewards.setdefault(condition, []).append((n, t, hypothesis.strip()))
        return []

    def episode_event(self, condition: str, t: int, text: str) -> list[Episode]:
        """An `episode` message (JSON with an event start/end, episode id, world, mode, request)."""
        payload = parse_json_event(text)
        if payload is None:
            self.notes.append(f"{condition or '/'}: episode message at t={t} is not a JSON object: {text[:60]!r}")
            return []
        event = str(_first(payload, "event", "type", "kind") or "").lower()
        ep = self._open.get(condition)
        done: list[Episode] = []
        if event == "start":
            stamp = _int(payload.get("stamp_ns"))
            ep, done = self._new(condition, t, stamp)
            ep.stamp_ns = stamp
            ep.started = True
            ep.request = payload.get("request")  # the truth comes with the end event (else: _close)
            if payload.get("source") == "robot":  # the observer's own start (no planner): truth unknown
                ep.truth = "none (robot-driven)"
                ep.notes.append(f"a robot-driven episode ({payload.get('why') or 'start'}): no reward names its truth")
            else:
                ep.planned = True
                plan, plan_stamp = self._next_trajectory.pop(condition, (None, None))
                if plan is not None and stamp is not None and plan_stamp is not None and plan_stamp < stamp:
                    self.notes.append(f"{condition or '/'}: a trajectory stamped {plan_stamp}, before episode "
                                      f"{payload.get('episode')} began (a plan of an earlier episode): not used")
                    plan = None
                ep.trajectory = plan
                ep.planned_steps = _int(payload.get("n_steps"))
            ident = _first(payload, "episode", "episode_id", "id")
            ep.episode_id = None if ident is None else str(ident)
            world = _first(payload, "world")
            ep.world = None if world is None else str(world)
            mode = _first(payload, "mode")
            ep.mode = None if mode is None else str(mode)
            ep.start_cell = _cell(payload.get("start_cell"))
            if "hypotheses" in payload and isinstance(payload["hypotheses"], list):
                ep.hypotheses = tuple(str(h) for h in payload["hypotheses"])
        elif event == "end":
            ident = _first(payload, "episode", "episode_id", "id")
            if ep is None or ep.complete:
                self.notes.append(f"{condition or '/'}: end event of episode {ident} at t={t} without its start")
                return []
            if ident is not None and ep.episode_id is not None and str(ident) != ep.episode_id:
                ep.notes.append(f"end event names episode {ident}, not {ep.episode_id}")
            ep.complete = True
            ep.end_ns = t
            truth = payload.get("hypothesis")
            if isinstance(truth, str) and truth:
                ep.hypothesis, ep.truth = truth, "end event"
                self._truth_in_end.add(condition)
                # The reward it served, matched by name, not by number: a recorder may have missed some.
                queue = self._rewards.get(condition, [])
                for i, (_n, _t, name) in enumerate(queue):
                    if name == truth:
                        del queue[i]
                        break
            else:
                self._truth_from_rewards(ep)
        else:
            self.notes.append(f"{condition or '/'}: episode message at t={t} with unknown event {event!r}")
        return done

    def hypotheses(self, condition: str, text: str) -> None:
        """A `hypotheses` message (JSON: world and ordered names): the order of `belief`."""
        payload = parse_json_event(text)
        names = None if payload is None else _first(payload, "hypotheses", "names")
        if not isinstance(names, list):
            self.notes.append(f"{condition or '/'}: hypotheses message is not JSON with a list of names: "
                              f"{text[:60]!r}")
            return
        self._hypotheses[condition] = tuple(str(n) for n in names)
        world = _first(payload, "world")
        if world is not None:
            self._hypotheses_world[condition] = str(world)
        ep = self._open.get(condition)
        if ep is not None and ep.hypotheses is None:
            ep.hypotheses = self._hypotheses[condition]

    def planned_pose(self, condition: str, t: int, x: float, y: float, stamp_ns: int, frame_id: str,
                     problem: tuple[str, str]) -> list[Episode]:
        """`pose` for a planner's pose (not a robot's stream; positional arguments): the same, with a short
        way for the usual case, an episode open and not ended."""
        ep = self._open.get(condition)
        if ep is None or ep.complete:
            return self.pose(condition, t, x, y, stamp_ns=stamp_ns, frame_id=frame_id, problem=problem)
        if problem[0]:
            ep.problems.append((len(ep.positions), problem[0], problem[1]))
        ep.positions.append((float(x), float(y)))
        ep.stamps.append(int(stamp_ns))
        ep.frames.append(frame_id)
        return _NOTHING

    def pose(self, condition: str, t: int, x: float, y: float, *, stamp_ns: int | None = None,
             frame_id: str | None = None, problem: tuple[str, str] = ("", ""),
             continuous: bool = False, into: _Open | None = None) -> list[Episode]:
        """A `pose` message of the open episode. With no episode open (a recording without the
        `episode` topic), the first pose begins one for the oldest unserved reward.

        continuous: the positions are a robot's stream, which goes on between episodes: only episode events
        (the planner's, or the observer's own `observed_episode` when no planner drives) begin episodes, and
        poses after an end event are no surprise; positions stamped before the next episode's start
        (`stamp_ns` of its start event) that are recorded after it still belong to the previous one."""
        if into is not None:
            self._append(into, x, y, stamp_ns, frame_id, problem, continuous)
            return []
        done: list[Episode] = []
        held = self._closing.get(condition)
        if held is not None and continuous:
            if stamp_ns is not None and stamp_ns < held[1]:  # stamped before the next episode began
                return self.pose(condition, t, x, y, stamp_ns=stamp_ns, frame_id=frame_id, problem=problem,
                                 continuous=continuous, into=held[0])
            done = self._flush(condition)
        ep = self._open.get(condition)
        if ep is None:
            if continuous:  # a robot's stream before its first episode event: not part of an episode
                n = self._idle[condition] = self._idle.get(condition, 0) + 1
                if n == 1:
                    self.notes.append(f"{condition or '/'}: positions before the first episode start event "
                                      "are not part of an episode; skipped")
                return []
            if not self._rewards.get(condition):
                self.notes.append(f"{condition or '/'}: pose at t={t} before any reward or episode start; skipped")
                return []
            ep, done = self._new(condition, t)
            ep.hypothesis, _ = self._serve(condition, None) if self._rewards.get(condition) else (None, "")
            ep.truth = "reward messages" if ep.hypothesis is not None else ""
        elif ep.complete and not continuous:
            ep.notes.append(f"a pose at t={t} after the end event")
        self._append(ep, x, y, stamp_ns, frame_id, problem, continuous)
        return done

    @staticmethod
    def _append(ep: _Open, x: float, y: float, stamp_ns: int | None, frame_id: str | None,
                problem: tuple[str, str], continuous: bool) -> None:
        ep.continuous = ep.continuous or continuous
        if problem[0]:
            ep.problems.append((len(ep.positions), problem[0], problem[1]))
        ep.positions.append((float(x), float(y)))
        ep.stamps.append(int(stamp_ns) if stamp_ns is not None else -1)
        ep.frames.append("" if frame_id is None else frame_id)

    def belief(self, condition: str, t: int, values: tuple[float, ...] | list[float], *, floats: bool = False) -> None:
        """A `belief` message: the observer's posterior after a step of the open episode. floats: `values` is
        a tuple of floats already (a decoder's), kept as it is."""
        ep = self._open.get(condition)
        if ep is None:
            self.notes.append(f"{condition or '/'}: belief at t={t} before any episode; skipped")
            return
        ep.belief.append(values if floats and type(values) is tuple else tuple(map(float, values)))
        self._last_belief[condition] = ep

    def estimate(self, condition: str, t: int, text: str) -> None:
        """An `estimate` message (JSON with the step and the cell): aligns beliefs with steps. One that names
        a held planner's episode (recorded late) goes to it, with the belief recorded just before it."""
        ep = self._open.get(condition)
        if ep is None:
            return
        payload = parse_json_event(text)
        if payload is None:
            return
        last = self._last_belief.pop(condition, None)
        ident = payload.get("episode")
        if ident is not None and payload.get("source", "planner") == "planner":
            self._named.add(condition)
            if ep.episode_id is not None and str(ident) != ep.episode_id:
                closing = self._closing.get(condition)
                waiting = [*self._held.get(condition, ()), *(() if closing is None else (closing[0],))]
                late = next((h for h in waiting if h.episode_id == str(ident)), None)
                if late is not None:
                    if last is not None and last is not late and last.belief:
                        late.belief.append(last.belief.pop())
                    ep = late
        ep.observed_end = ep.observed_end or payload.get("ended") is True
        step = payload.get("step")
        if step is None:
            step = payload.get("n_steps")
        number = isinstance(step, (int, float)) and not isinstance(step, bool) and -_STEP_LIMIT < step < _STEP_LIMIT
        ep.estimate_steps.append(int(step) if number else -1)  # (a step beyond any counter: unknown)
        ep.estimate_cells.append(_cell(payload.get("cell")))

    def trajectory(self, condition: str, t: int, positions: tuple[tuple[float, float], ...],
                   stamp_ns: int | None = None) -> None:
        """A `trajectory` message: the planner's plan, (x, y) per cell, stamped (`stamp_ns`, its header) just
        after its start event's `stamp_ns` and published just before that event. It belongs to the next
        planner episode of the namespace, or to the open one if that one started without a plan, has not
        ended and began before the stamp (the plan and the start event come from different writers, whose
        messages may reach the recorder in either order). A plan stamped before the next start is an earlier
        episode's (a recorder that started late gets the last one, latched). One plan waits: a newer one
        replaces it."""
        ep = self._open.get(condition)
        if (ep is not None and ep.planned and not ep.complete and ep.trajectory is None
                and (ep.stamp_ns is None or stamp_ns is None or ep.stamp_ns <= stamp_ns)):
            ep.trajectory = positions
            return
        if condition in self._next_trajectory:
            self.notes.append(f"{condition or '/'}: a trajectory at t={t} replaced one no episode start followed")
        self._next_trajectory[condition] = (positions, stamp_ns)

    def finish(self) -> list[Episode]:
        """Close every open episode (the end of the recording); unserved rewards go to `notes`."""
        closed = [e for c in list(self._closing) for e in self._flush(c)]
        closed += [e for c in list(self._open) for e in self._close(c)]
        closed += [e for c in list(self._held) for e in self._release(c, everything=True)]
        for condition, queue in self._rewards.items():
            if queue and condition in self._truth_in_end:
                valid = self._hypotheses.get(condition)
                refused = [name for _n, _t, name in queue if valid is not None and name not in valid]
                if refused:
                    self.notes.append(f"{condition or '/'}: {len(refused)} reward message(s) name no hypothesis and "
                                      f"never started an episode (refused by the planner): "
                                      + ", ".join(repr(n[:40]) for n in refused[:10]))
                if len(queue) > len(refused):
                    self.notes.append(f"{condition or '/'}: {len(queue) - len(refused)} reward message(s) never "
                                      "started an episode (still queued when the recording stopped?)")
            elif queue:
                names = ", ".join(name for _n, _t, name in queue[:10]) + (" ..." if len(queue) > 10 else "")
                self.notes.append(f"{condition or '/'}: {len(queue)} reward message(s) never started an episode "
                                  f"(refused, or still queued when the recording stopped): {names}")
            queue.clear()
        return closed

    def world_of(self, condition: str) -> str | None:
        """The world the namespace's `hypotheses` message named, if any."""
        return self._hypotheses_world.get(condition)

    # ----------------------------------------------------------------- freezing

    def _freeze(self, ep: _Open) -> Episode:
        notes = list(ep.notes)
        if not ep.started:
            notes.append("no episode start event")
        n_b = len(ep.belief)
        widths = {len(b) for b in ep.belief}
        if len(widths) > 1:
            notes.append(f"belief messages of different lengths {sorted(widths)}")
            width = max(widths)
            belief = np.full((n_b, width), np.nan)
            for i, b in enumerate(ep.belief):
                belief[i, : len(b)] = b
        else:
            width = widths.pop() if widths else 0
            belief = np.fromiter(itertools.chain.from_iterable(ep.belief), dtype=float, count=n_b * width
                                 ).reshape(n_b, width)
        if len(ep.estimate_steps) == n_b:
            steps = np.array(ep.estimate_steps, dtype=np.int64)
        else:
            steps = np.full(n_b, -1, dtype=np.int64)
        positions = np.fromiter(itertools.chain.from_iterable(ep.positions), dtype=float,
                                count=2 * len(ep.positions)).reshape(-1, 2)
        trajectory = np.array(ep.trajectory or (), dtype=float).reshape(-1, 2)
        for arr in (positions, belief, steps, trajectory):
            arr.setflags(write=False)
        return Episode(
            condition=ep.condition,
            index=ep.index,
            hypothesis=ep.hypothesis,
            episode_id=ep.episode_id,
            world=ep.world,
            mode=ep.mode,
            start_ns=ep.start_ns,
            end_ns=ep.end_ns,
            complete=ep.complete,
            positions=positions,
            belief=belief,
            belief_steps=steps,
            belief_hypotheses=ep.hypotheses,
            notes=tuple(notes),
            truth=ep.truth,
            stamps=np.array(ep.stamps, dtype=np.int64),
            frames=tuple(ep.frames),
            problems=tuple(ep.problems),
            start_cell=ep.start_cell,
            estimate_cells=tuple(ep.estimate_cells),
            trajectory=trajectory,
            planned_steps=ep.planned_steps,
        )
