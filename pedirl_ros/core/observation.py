"""The one observation pipeline: positions in, accepted steps (or refusals with a reason) out. No ROS.

The observer node and offline replay (`pedirl analyze`) both feed positions to `ObservationPipeline`, so a
recording analysed later gives exactly the beliefs the node published.

Grid placement (core.world.GridFrame): the grid's (0, 0) corner sits at (origin_x, origin_y) in the frame
of the positions, rotated by yaw, as `nav_msgs/OccupancyGrid.info.origin`; cell (x, y) covers
[x, x + 1) x [y, y + 1) in grid units of `cell_size` metres, its centre at (x + 0.5, y + 0.5). A map world
brings its own; otherwise the observer's `cell_size` and `grid_origin` say it.

Rules (`CellTracker`), for each position in grid units (u, v):

- a position counts as *inside* a cell when it lies in it at least `margin` (a fraction of the cell,
  default `DEFAULT_ENTRY_MARGIN`) from every edge; positions nearer an edge than that (the hysteresis
  band) change nothing, so noise below the margin never enters a cell and never leaves one;
- the first position inside a free cell anchors the tracker (after `start(start_cell)`, the first one
  inside that cell: the planner says where its episode starts);
- inside the current cell again: dwelling, silent;
- inside an adjacent cell: one step;
- inside a cell 2..`max_fill` steps away (a corner cut, a skipped cell, lost messages): filled with the
  4-connected steps of a shortest path of free, non-absorbing cells in between. When several such paths
  exist, the one picked is: (1) the one whose cells held the most positions since the tracker last sat
  inside its current cell (where the robot was seen); then (2) the more probable under the observer's
  own model (the `score` callback: the literal observer's predictive log probability of the steps under
  its current belief); then (3) the first in the order "x moves first";
- a move nothing explains (farther than `max_fill`, or no such path): a `jump` refusal, and the tracker
  re-anchors in the new cell (the episode goes on from there);
- after entering an absorbing cell the episode has ended: staying there is silent, leaving it is an
  `after_absorbing` refusal until the next `start`.

Refusals (a reason and a one-line detail): `wrong_frame`, `not_finite` (position, orientation),
`bad_covariance` (a NaN/inf covariance), `out_of_order` (stamp before the previous accepted one),
`off_grid` (outside the grid by more than the margin), `wall` (inside a wall cell), `jump`,
`after_absorbing`.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from pedirl_ros.core.errors import DemonstrationError, ModelError
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.observer import IncrementalObserver
from pedirl_ros.core.params import DEFAULT_PARAMS
from pedirl_ros.core.planning import doing_log_policy, logsumexp, value_iteration
from pedirl_ros.core.pragmatic import OBSERVER_MODELS, PragmaticObserver
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.world import GridFrame, World

DEFAULT_ENTRY_MARGIN = 0.2
"""Hysteresis margin, in cells: a position enters a cell once it is this far inside it. Noise whose peaks
stay below it (per axis) cannot make a false entry; it must be below 0.5."""
DEFAULT_MAX_FILL = 4
"""Most 4-connected steps a gap fill may add; a farther move is a `jump`."""

REFUSAL_REASONS = ("wrong_frame", "not_finite", "bad_covariance", "out_of_order", "off_grid", "wall", "jump",
                   "after_absorbing")
"""Every refusal reason of the pipeline (msg_docs/topics.md explains each)."""


@dataclass(frozen=True)
class ObserverConfig:
    """The observer's model (model, lambda as a temperature, prior, discount; the pragmatic teacher's alpha,
    l_max, p_min) and how it reads positions (placement, entry margin, largest fill)."""

    model: str = "literal"
    temperature: float = DEFAULT_PARAMS.temperature
    prior: tuple[float, ...] | None = None
    discount: float | None = None
    alpha: float = DEFAULT_PARAMS.alpha
    l_max: int = DEFAULT_PARAMS.l_max
    p_min: float = DEFAULT_PARAMS.p_min
    cell_size: float = 1.0
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    entry_margin: float = DEFAULT_ENTRY_MARGIN
    max_fill: int = DEFAULT_MAX_FILL
    frame_id: str | None = None
    """The frame positions must be in; None = not checked."""
    max_model_mb: float | None = None
    """The pragmatic teacher's memory budget (core/limits.py; None = the default)."""

    def __post_init__(self) -> None:
        if self.model not in OBSERVER_MODELS:
            raise ModelError(f"observer: expected one of {', '.join(OBSERVER_MODELS)}, got {self.model!r}")
        if not (math.isfinite(self.temperature) and self.temperature > 0):
            raise ModelError(f"lambda (temperature): expected a finite number > 0, got {self.temperature!r}")
        if not (math.isfinite(self.entry_margin) and 0 <= self.entry_margin < 0.5):
            raise ModelError(f"entry_margin: expected a fraction of a cell in [0, 0.5), got {self.entry_margin!r}")
        if not 1 <= int(self.max_fill) <= 8:
            raise ModelError(f"max_fill: expected 1..8 steps, got {self.max_fill!r}")
        if not (math.isfinite(self.cell_size) and self.cell_size > 0):
            raise ModelError(f"cell_size: expected a finite number > 0, got {self.cell_size!r}")
        if len(self.origin) != 3 or not all(math.isfinite(v) for v in self.origin):
            raise ModelError(f"grid_origin: expected three finite numbers [x, y, yaw], got {list(self.origin)!r}")

    @property
    def placement(self) -> GridFrame:
        return GridFrame(float(self.cell_size), *(float(v) for v in self.origin))


class ObserverModel:
    """The observer for one world and configuration, built once (value iteration, the doing policy, the
    prior, the pragmatic teacher's model) and shared by every episode. The one place it is assembled."""

    def __init__(self, world: World, config: ObserverConfig) -> None:
        self.world = world
        self.config = config
        self.q = value_iteration(world, discount=config.discount)
        self.log_pi = doing_log_policy(self.q, config.temperature)
        """float[n_hypotheses, n_states, n_actions], the literal observer's model of the demonstrator."""
        self.log_prior = log_prior_from(None if config.prior is None else np.array(config.prior, dtype=float),
                                        world.n_hypotheses)
        self.pragmatic: PragmaticObserver | None = None
        if config.model == "pragmatic":
            params = ModelParams(temperature=config.temperature, alpha=config.alpha, l_max=config.l_max,
                                 p_min=config.p_min, discount=config.discount, prior=config.prior,
                                 max_model_mb=config.max_model_mb)
            self.pragmatic = PragmaticObserver(build_model(world, params), self.log_prior)
        self.literal = IncrementalObserver(self.log_pi, self.log_prior)

    @property
    def observer(self) -> IncrementalObserver | PragmaticObserver:
        """The incremental observer of the configured model (reset it before an episode)."""
        return self.pragmatic if self.pragmatic is not None else self.literal

    def predictive_log_prob(self, log_posterior: np.ndarray, steps: Sequence[tuple[int, int]]) -> float:
        """log sum_h P(h | so far) prod_t pi_h(a_t | s_t): how probable the literal model finds `steps`
        ((state, action) pairs) after the current belief (float[n_hypotheses] log posterior)."""
        total = np.asarray(log_posterior, dtype=float).copy()
        for s, a in steps:
            total = total + self.log_pi[:, s, a]
        return float(logsumexp(total))

    def posterior_path(self, states: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """P(R | first t steps) for t = 0..T: float[T + 1, n_hypotheses] (row 0 the prior)."""
        obs = self.observer
        obs.reset()
        rows = [obs.posterior]
        for s, a in zip(states[: len(actions)], actions, strict=True):
            obs.update(int(s), int(a))
            rows.append(obs.posterior)
        return np.array(rows)


# --------------------------------------------------------------------------- tracking


class Sample(NamedTuple):
    """One position: (x, y) in `frame_id` (None = not checked), stamp in ns (None = not checked), and a
    problem found in the rest of the message (`problem_reason`, `problem_detail`; '' = none). A named tuple:
    a robot's stream makes one per message, at 100 Hz and more."""

    x: float
    y: float
    stamp_ns: int | None = None
    frame_id: str | None = None
    problem_reason: str = ""
    problem_detail: str = ""


def message_problem(z: float, orientation: Sequence[float],
                    covariance: Sequence[float] | None = None) -> tuple[str, str]:
    """(reason, detail) for a non-finite z or orientation (x, y, z, w), or covariance; ('', '') when fine."""
    # A finite sum has finite terms (a NaN or an inf makes it NaN or inf): one test for the usual case.
    if not math.isfinite(z + sum(orientation)) and not (
            math.isfinite(z) and all(math.isfinite(v) for v in orientation)):
        return "not_finite", "z or orientation is not finite"
    if covariance is not None and not math.isfinite(sum(covariance)) and not all(
            math.isfinite(v) for v in covariance):
        return "bad_covariance", "covariance has NaN or inf entries"
    return "", ""


@dataclass(frozen=True)
class Step:
    """An accepted step: (state, action) -> next_state; `filled` when inferred for a gap."""

    state: int
    action: int
    next_state: int
    filled: bool = False


@dataclass(frozen=True)
class Outcome:
    """What one position did: steps added, a refusal (reason, detail), or neither (dwelling, the band)."""

    steps: tuple[Step, ...] = ()
    refusal: tuple[str, str] | None = None
    anchored: int | None = None
    """The state the tracker (re-)anchored in with this position, if it did."""


QUIET = Outcome()


def _where(x: float, y: float) -> str:
    """A refused position, for its one-line detail (formatted only when refused)."""
    return f"position ({x:.6g}, {y:.6g})"

ScoreFn = Callable[[Sequence[tuple[int, int]]], float]


class CellTracker:
    """Positions -> cell steps by the rules of the module docstring (pure geometry and the world)."""

    def __init__(self, world: World, placement: GridFrame, *, margin: float = DEFAULT_ENTRY_MARGIN,
                 max_fill: int = DEFAULT_MAX_FILL, frame_id: str | None = None) -> None:
        if not 0 <= margin < 0.5:
            raise ModelError(f"entry margin: expected a fraction of a cell in [0, 0.5), got {margin!r}")
        self.world = world
        self.placement = placement
        # placement.point_to_grid's terms, computed once (the same arithmetic, so the same values)
        self._to_grid = (placement.origin_x, placement.origin_y, math.cos(placement.yaw), math.sin(placement.yaw),
                         placement.cell_size)
        self.margin = float(margin)
        self.max_fill = int(max_fill)
        self.frame_id = frame_id
        self.reset()

    def reset(self, start_cell: tuple[int, int] | None = None) -> None:
        """A new episode: not anchored; the first position inside `start_cell` (or any free cell) anchors."""
        self.state: int | None = None
        self._cell: tuple[int, int] = (0, 0)
        """world.cell(state) while anchored (the dwelling test's)."""
        self.start_cell = start_cell
        self.ended = False
        self.last_stamp: int | None = None
        self._trail: Counter[tuple[int, int]] = Counter()

    def dwelling(self, x: float, y: float, stamp_ns: int | None = None, frame_id: str | None = None) -> bool:
        """True when a problem-free position (x, y) with this stamp and frame keeps the anchored tracker in
        its cell, inside it by the margin: feed() would return QUIET, and this has done all it would (the
        stamp kept, a hysteresis trail forgotten). False changes nothing: feed() then decides. The test
        feed() makes first, and the observer node's on a robot's stream before it decodes a message in full."""
        if self.state is None or (frame_id is not None and self.frame_id is not None and frame_id != self.frame_id):
            return False
        if stamp_ns is not None and self.last_stamp is not None and stamp_ns < self.last_stamp:
            return False
        ox, oy, c, s, size = self._to_grid
        dx, dy = x - ox, y - oy
        u, v = (c * dx + s * dy) / size, (-s * dx + c * dy) / size
        cx, cy = self._cell
        m = self.margin
        # Not NaN (every comparison false), in the cell, at least the margin from each side.
        if not (cx <= u < cx + 1 and cy <= v < cy + 1 and min(u - cx, cx + 1 - u, v - cy, cy + 1 - v) >= m):
            return False
        if stamp_ns is not None:
            self.last_stamp = stamp_ns
        if self._trail:
            self._trail.clear()
        return True

    def feed(self, sample: Sample, score: ScoreFn | None = None) -> Outcome:
        """One position (see the module docstring); `score` ranks two equally supported fills."""
        if sample.frame_id is not None and self.frame_id is not None and sample.frame_id != self.frame_id:
            return Outcome(refusal=("wrong_frame", f"frame {sample.frame_id!r}, expected {self.frame_id!r}"))
        x, y = sample.x, sample.y
        if not (math.isfinite(x) and math.isfinite(y)):
            return Outcome(refusal=("not_finite", f"{_where(x, y)} is not finite"))
        if sample.problem_reason:
            return Outcome(refusal=(sample.problem_reason, f"{_where(x, y)}: {sample.problem_detail}"))
        if sample.stamp_ns is not None:
            if self.last_stamp is not None and sample.stamp_ns < self.last_stamp:
                return Outcome(refusal=("out_of_order", f"{_where(x, y)}: stamp {sample.stamp_ns} ns is before the "
                                        f"previous {self.last_stamp} ns"))
        if self.dwelling(x, y, sample.stamp_ns, sample.frame_id):  # the usual case, decided first
            return QUIET
        ox, oy, c, s, size = self._to_grid
        dx, dy = x - ox, y - oy
        u, v = (c * dx + s * dy) / size, (-s * dx + c * dy) / size
        m = self.margin
        w, h = self.world.width, self.world.height
        if not (math.isfinite(u) and math.isfinite(v)):
            return Outcome(refusal=("off_grid", f"{_where(x, y)} is off the {w}x{h} grid"))
        outside = max(-u, u - w, -v, v - h)
        if outside > 0:
            if outside > m:
                return Outcome(refusal=("off_grid", f"{_where(x, y)} is {outside:.3g} cells off the {w}x{h} grid"))
            self._accept_stamp(sample)
            return QUIET  # within the margin of the grid's edge: noise
        cell = (min(math.floor(u), w - 1), min(math.floor(v), h - 1))
        depth = min(u - cell[0], cell[0] + 1 - u, v - cell[1], cell[1] + 1 - v)
        if depth < m:  # the hysteresis band
            self._accept_stamp(sample)
            if self.state is not None:
                self._trail[cell] += 1
            return QUIET
        if not self.world.has_cell(cell):
            return Outcome(refusal=("wall", f"{_where(x, y)} is in the wall cell {cell}"))
        self._accept_stamp(sample)
        new = self.world.state(cell)
        if self.state is None:
            if self.start_cell is not None and cell != tuple(self.start_cell):
                return QUIET  # waiting for the robot in the episode's start cell
            self.state, self._cell = new, cell
            self.ended = bool(self.world.absorbing[new])
            self._trail.clear()
            return Outcome(anchored=new)
        if new == self.state:
            self._trail.clear()
            return QUIET
        if self.ended:
            return Outcome(refusal=("after_absorbing", f"{_where(x, y)}: cell {cell} after the episode ended in the "
                                    f"absorbing cell {self.world.cell(self.state)}"))
        path = self._fill(self.state, new, score)
        if path is None:
            old = self.world.cell(self.state)
            self.state, self._cell = new, cell
            self.ended = bool(self.world.absorbing[new])
            self._trail.clear()
            return Outcome(refusal=("jump", f"{_where(x, y)}: cell {cell} cannot be reached from {old} in at most "
                                    f"{self.max_fill} steps through free cells; re-anchored there"),
                           anchored=new)
        steps = []
        for k in range(len(path) - 1):
            a = self.world.action_between(path[k], path[k + 1])
            steps.append(Step(path[k], int(a), path[k + 1], filled=len(path) > 2))
        self.state, self._cell = new, cell
        self.ended = bool(self.world.absorbing[new])
        self._trail.clear()
        return Outcome(steps=tuple(steps))

    def _accept_stamp(self, sample: Sample) -> None:
        if sample.stamp_ns is not None:
            self.last_stamp = sample.stamp_ns

    def _fill(self, start: int, goal: int, score: ScoreFn | None) -> list[int] | None:
        """The states from `start` to `goal` (both included) along the chosen shortest 4-connected path of
        free cells, intermediate cells not absorbing; None when there is none within max_fill steps."""
        world = self.world
        (x0, y0), (x1, y1) = world.cell(start), world.cell(goal)
        dx, dy = x1 - x0, y1 - y0
        n = abs(dx) + abs(dy)
        if n > self.max_fill:
            return None
        if n == 1:
            return [start, goal]
        sx, sy = (1 if dx > 0 else -1), (1 if dy > 0 else -1)
        candidates: list[list[int]] = []
        # Every order of |dx| x-moves and |dy| y-moves, x moves first in the enumeration order.
        for ys in itertools.combinations(range(n), abs(dy)):
            cx, cy = x0, y0
            cells = []
            ok = True
            for k in range(n):
                if k in ys:
                    cy += sy
                else:
                    cx += sx
                if not world.has_cell((cx, cy)) or (k < n - 1 and world.absorbing[world.state((cx, cy))]):
                    ok = False
                    break
                cells.append((cx, cy))
            if ok:
                candidates.append([start] + [world.state(c) for c in cells])
        if not candidates:
            return None
        if len(candidates) == 1:
            return candidates[0]

        def support(path: list[int]) -> int:
            return sum(self._trail.get(world.cell(s), 0) for s in path[1:-1])

        best = max(support(p) for p in candidates)
        candidates = [p for p in candidates if support(p) == best]
        if len(candidates) > 1 and score is not None:
            scores = [score([(p[k], int(world.action_between(p[k], p[k + 1]))) for k in range(len(p) - 1)])
                      for p in candidates]
            top = max(scores)
            candidates = [p for p, s in zip(candidates, scores, strict=True) if s == top]
        return candidates[0]


# --------------------------------------------------------------------------- the pipeline


@dataclass
class Update:
    """What one position did to the episode: the outcome and the log posterior after each of its steps."""

    outcome: Outcome
    log_posteriors: list[np.ndarray] = field(default_factory=list)
    started: bool = False
    """This position began the episode (anchored it)."""


QUIET_UPDATE = Update(QUIET)
"""What a position that changes nothing did (dwelling, the hysteresis band): one shared instance, never
modified (`feed` returns it for every such position)."""


class ObservationPipeline:
    """Tracker + observer for one world: `start()` an episode, `feed()` positions, read the beliefs.

    Used as it is by the observer node and by offline replay. `states` lists the episode's cells (the
    anchor first; a re-anchoring after a jump appends the new cell without an action).
    """

    def __init__(self, model: ObserverModel) -> None:
        cfg = model.config
        self.model = model
        self.world = model.world
        self.tracker = CellTracker(model.world, cfg.placement, margin=cfg.entry_margin, max_fill=cfg.max_fill,
                                   frame_id=cfg.frame_id)
        self.observer = model.observer
        self.start()
        self.active = False
        """An episode is open (started and not yet replaced); the node sets it."""

    def start(self, start_cell: tuple[int, int] | None = None) -> None:
        """A new episode (the planner's `start`, a reset): back to the prior, not anchored."""
        self.tracker.reset(start_cell)
        self.observer.reset()
        self.active = True
        self.states: list[int] = []
        self.steps: list[Step] = []

    @property
    def n_steps(self) -> int:
        """Steps of the episode so far."""
        return len(self.steps)

    @property
    def ended(self) -> bool:
        """The episode entered an absorbing cell."""
        return self.tracker.ended

    def _score(self, steps: Sequence[tuple[int, int]]) -> float:
        return self.model.predictive_log_prob(self.model.literal.log_posterior
                                              if self.model.pragmatic is None else self._literal_log_post(),
                                              steps)

    def _literal_log_post(self) -> np.ndarray:
        """The literal posterior of the steps so far (the pragmatic observer's tie-break model)."""
        joint = self.model.log_prior.copy()
        for step in self.steps:
            joint = joint + self.model.log_pi[:, step.state, step.action]
        return joint - logsumexp(joint)

    def dwelling(self, x: float, y: float, stamp_ns: int | None = None, frame_id: str | None = None) -> bool:
        """An open episode's tracker keeps its cell with this problem-free position (CellTracker.dwelling):
        True, and feeding its Sample would have returned QUIET_UPDATE; False changes nothing."""
        return self.active and self.tracker.dwelling(x, y, stamp_ns, frame_id)

    def feed(self, sample: Sample) -> Update:
        """One position; steps are added to the observer at once (a belief after each)."""
        was_anchored = self.tracker.state is not None
        outcome = self.tracker.feed(sample, self._score)
        if outcome is QUIET:
            return QUIET_UPDATE
        update = Update(outcome, started=not was_anchored and outcome.anchored is not None)
        if outcome.anchored is not None:
            self.states.append(outcome.anchored)
        for step in outcome.steps:
            log_post = self.observer.update(step.state, step.action)
            self.steps.append(step)
            self.states.append(step.next_state)
            update.log_posteriors.append(np.array(log_post, dtype=float))
        return update


@dataclass(frozen=True)
class DecodedPath:
    """A whole episode decoded offline: states int[n_cells], the cells in the order visited (the anchor
    first; a jump's new anchor follows without a step); actions int[n_steps] and step_states int[n_steps],
    the steps the observer took; posterior float[n_steps + 1, n_hypotheses] (row 0 the prior); notes."""

    states: np.ndarray
    actions: np.ndarray
    step_states: np.ndarray
    posterior: np.ndarray
    notes: tuple[str, ...]
    refused: dict[str, int]


def decode_positions(pipeline: ObservationPipeline, samples: Sequence[Sample], *,
                     start_cell: tuple[int, int] | None = None, max_notes: int = 20) -> DecodedPath:
    """Run one episode's positions through the pipeline as the node does (start, then feed each).

    With the literal observer, the tracker runs first and the posteriors of all the steps are computed
    at the end in one pass (`literal_posterior_rows`), to the bit what the node's step-by-step updates
    give; the pragmatic observer is updated step by step.
    """
    if pipeline.model.pragmatic is None:
        return _decode_literal(pipeline, samples, start_cell, max_notes)
    pipeline.start(start_cell)
    rows = [pipeline.observer.posterior]
    notes: list[str] = []
    refused: Counter[str] = Counter()
    for i, sample in enumerate(samples):
        update = pipeline.feed(sample)
        if update.outcome.refusal is not None:
            reason, detail = update.outcome.refusal
            refused[reason] += 1
            if len(notes) < max_notes:
                notes.append(f"position {i} refused ({reason}): {detail}")
        rows.extend(np.exp(lp) for lp in update.log_posteriors)
    if sum(refused.values()) > len(notes):
        notes.append(f"... {sum(refused.values()) - len(notes)} more refusals")
    return DecodedPath(np.array(pipeline.states, dtype=np.int64),
                       np.array([s.action for s in pipeline.steps], dtype=np.int64),
                       np.array([s.state for s in pipeline.steps], dtype=np.int64),
                       np.array(rows), tuple(notes), dict(refused))


def literal_posterior_rows(model: ObserverModel, step_states: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """P(R | first t steps) for t = 0..T, float[T + 1, n_hypotheses] (row 0 the prior), of the steps
    int[T] (states) and int[T] (actions): the literal IncrementalObserver's `posterior` after each of
    its `update`s, bit for bit (the same sequential sums of log joints, the same normaliser), in numpy
    passes over the whole episode. DemonstrationError names the first step no hypothesis allows."""
    return _literal_rows(model, step_states, actions)[1]


def _literal_rows(model: ObserverModel, step_states: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(log joints, posteriors), both float[T + 1, n_hypotheses]: see literal_posterior_rows."""
    log_pi, log_prior = model.log_pi, np.asarray(model.log_prior, dtype=float)
    joint = np.empty((len(actions) + 1, len(log_prior)))
    joint[0] = log_prior
    if len(actions):
        joint[1:] = log_pi[:, step_states, actions].T
        allowed = np.isfinite(joint[1:]).any(axis=1)
        if not allowed.all():
            bad = int(np.flatnonzero(~allowed)[0])
            raise DemonstrationError(f"action {int(actions[bad])} is not available in state {int(step_states[bad])}")
        np.add.accumulate(joint, axis=0, out=joint)  # row t = ((prior + x_1) + ...) + x_t, as the node adds
    # logsumexp per row, as planning.logsumexp does for one vector (max, shifted exp, pairwise sum, math.log)
    top = np.maximum.reduce(joint, axis=1)
    shift = np.where(np.isfinite(top), top, 0.0)
    total = np.add.reduce(np.exp(joint - shift[:, None]), axis=1)
    norm = np.array([math.log(t) + c if t > 0 else (-math.inf if t == 0 else math.nan)
                     for t, c in zip(total.tolist(), shift.tolist(), strict=True)])
    return joint, np.exp(joint - norm[:, None])


def _decode_literal(pipeline: ObservationPipeline, samples: Sequence[Sample],
                    start_cell: tuple[int, int] | None, max_notes: int) -> DecodedPath:
    """decode_positions for the literal observer: the tracker alone (its tie-break score from the literal
    posterior of the steps so far, as the node's), then the posteriors at once; the observer is left in
    the state the step-by-step updates would leave it."""
    pipeline.start(start_cell)
    model, tracker = pipeline.model, pipeline.tracker

    def score(steps: Sequence[tuple[int, int]]) -> float:
        return model.predictive_log_prob(pipeline._literal_log_post(), steps)

    notes: list[str] = []
    refused: Counter[str] = Counter()
    states, steps = pipeline.states, pipeline.steps
    for i, sample in enumerate(samples):
        outcome = tracker.feed(sample, score)
        if outcome.refusal is not None:
            reason, detail = outcome.refusal
            refused[reason] += 1
            if len(notes) < max_notes:
                notes.append(f"position {i} refused ({reason}): {detail}")
        if outcome.anchored is not None:
            states.append(outcome.anchored)
        for step in outcome.steps:
            steps.append(step)
            states.append(step.next_state)
    if sum(refused.values()) > len(notes):
        notes.append(f"... {sum(refused.values()) - len(notes)} more refusals")
    actions = np.array([s.action for s in steps], dtype=np.int64)
    step_states = np.array([s.state for s in steps], dtype=np.int64)
    joint, posterior = _literal_rows(model, step_states, actions)
    observer = pipeline.observer  # left as its update() calls would leave it
    observer._log_joint = joint[-1].copy()
    observer.n_steps = len(actions)
    return DecodedPath(np.array(states, dtype=np.int64), actions, step_states, posterior, tuple(notes),
                       dict(refused))


# --------------------------------------------------------------------------- many episodes at once


@dataclass(frozen=True)
class TrackedPath:
    """The tracker's result for one episode without refusals or gap fills: states int[n_cells] (the anchor
    first), step_states and actions int[n_cells - 1]."""

    states: np.ndarray
    step_states: np.ndarray
    actions: np.ndarray


def _state_grid(world: World) -> np.ndarray:
    """int[height, width]: the state of each cell, -1 for walls (built once per world)."""
    grid = world.__dict__.get("_state_grid")
    if grid is None:
        grid = np.full((world.height, world.width), -1, dtype=np.int64)
        cells = np.asarray(world.state_cells, dtype=np.int64)
        grid[cells[:, 1], cells[:, 0]] = np.arange(world.n_states)
        grid.setflags(write=False)
        object.__setattr__(world, "_state_grid", grid)
    return grid


def track_in_cells(model: ObserverModel, positions: Sequence[np.ndarray], stamps: Sequence[np.ndarray],
                   start_cells: Sequence[tuple[int, int] | None]) -> list[TrackedPath | None]:
    """`CellTracker` over many episodes at once, for the common case: per episode, positions float[n, 2]
    (x, y in the frame of the placement) and stamps int[n] (ns, -1 = none). Where every position lies
    inside a free cell (at least the entry margin from its edges), stamps never go back, the first
    position is in the start cell (when given), consecutive cells are equal or adjacent and only the
    last cell may be absorbing, the tracker refuses nothing and fills nothing: its steps are read off
    in a few numpy passes over all the positions, the same states and actions the tracker gives. The
    other episodes get None: run them through `decode_positions` (the exact rules, one by one). Frames
    and per-message problems are not looked at: the caller sends only episodes without them.
    """
    out: list[TrackedPath | None] = [None] * len(positions)
    lengths = np.array([len(p) for p in positions], dtype=np.int64)
    keep = np.flatnonzero(lengths > 0)
    if not len(keep):
        return out
    world, cfg = model.world, model.config
    frame = cfg.placement
    xy = np.concatenate([positions[i] for i in keep]).reshape(-1, 2)
    st = np.concatenate([stamps[i] for i in keep])
    n_of = lengths[keep]
    first = np.zeros(len(keep), dtype=np.int64)
    np.cumsum(n_of[:-1], out=first[1:])
    seg = np.repeat(np.arange(len(keep)), n_of)
    # GridFrame.point_to_grid, element by element the same operations
    c, s = math.cos(frame.yaw), math.sin(frame.yaw)
    dx, dy = xy[:, 0] - frame.origin_x, xy[:, 1] - frame.origin_y
    u = (c * dx + s * dy) / frame.cell_size
    v = (-s * dx + c * dy) / frame.cell_size
    w, h = world.width, world.height
    with np.errstate(invalid="ignore"):
        inside = np.isfinite(xy).all(axis=1) & np.isfinite(u) & np.isfinite(v)
        inside &= (u >= 0) & (u <= w) & (v >= 0) & (v <= h)
        cx = np.minimum(np.floor(np.where(inside, u, 0.0)), w - 1)
        cy = np.minimum(np.floor(np.where(inside, v, 0.0)), h - 1)
        depth = np.minimum(np.minimum(u - cx, cx + 1 - u), np.minimum(v - cy, cy + 1 - v))
        inside &= depth >= cfg.entry_margin
    state = _state_grid(world)[cy.astype(np.int64), cx.astype(np.int64)]
    good = inside & (state >= 0)
    # stamps: the known ones never go back within an episode
    known = np.flatnonzero(st >= 0)
    back = known[1:][(st[known[1:]] < st[known[:-1]]) & (seg[known[1:]] == seg[known[:-1]])]
    good[back] = False
    ok = np.logical_and.reduceat(good, first)
    for k, i in enumerate(keep):
        cell = start_cells[i]
        if cell is not None and ok[k]:
            j = first[k]
            ok[k] = (int(cx[j]), int(cy[j])) == (int(cell[0]), int(cell[1]))
    # moves: where the state changes within an episode
    change = np.flatnonzero((state[1:] != state[:-1]) & (seg[1:] == seg[:-1])) + 1
    a, b = state[change - 1], state[change]
    cells = world.state_cells
    adjacent = np.abs(cells[a] - cells[b]).sum(axis=1) == 1
    # absorbing anywhere but in the last cell of the episode ends it early: the tracker refuses what follows
    absorbing_before = world.absorbing[a]
    nxt = world.next_state[a]
    hit = nxt == b[:, None]
    action = np.argmax(hit, axis=1)
    bad_move = ~adjacent | absorbing_before | ~hit.any(axis=1)
    if bad_move.any():
        ok[np.unique(seg[change[bad_move]])] = False
    n_moves = np.bincount(seg[change], minlength=len(keep))
    move_first = np.zeros(len(keep), dtype=np.int64)
    np.cumsum(n_moves[:-1], out=move_first[1:])
    for k in np.flatnonzero(ok).tolist():
        i = keep[k]
        m0, m1 = move_first[k], move_first[k] + n_moves[k]
        steps_from = a[m0:m1]
        out[i] = TrackedPath(np.concatenate([state[first[k]: first[k] + 1], b[m0:m1]]), steps_from,
                             action[m0:m1].astype(np.int64))
    return out


def literal_posterior_batch(model: ObserverModel, step_states: Sequence[np.ndarray],
                            actions: Sequence[np.ndarray]) -> list[np.ndarray]:
    """`literal_posterior_rows` of many episodes (step_states and actions int[T_i] each) in numpy passes over
    all of them: float[T_i + 1, n_hypotheses] each, bit for bit the same (the sequential sums run along the
    steps of each episode, the normaliser per row as there). DemonstrationError as there, for the first
    episode with a step no hypothesis allows. Episodes of similar lengths are padded to the longest of
    their group; a group holds at most _BATCH_VALUES values (or one episode), so memory stays that of
    the longest episode at most."""
    out: list[np.ndarray] = [np.zeros(0)] * len(actions)
    n_h = len(model.log_prior)
    budget = max(1, _BATCH_VALUES // max(1, n_h))  # padded rows per group
    order = sorted(range(len(actions)), key=lambda i: len(actions[i]))
    group: list[int] = []
    for i in order:
        if group and (len(group) + 1) * (len(actions[i]) + 1) > budget:
            _posterior_group(model, step_states, actions, group, out)
            group = []
        group.append(i)
    if group:
        _posterior_group(model, step_states, actions, group, out)
    return out


_BATCH_VALUES = 1 << 21
"""Values (rows x hypotheses) of the padded array of one group of episodes in literal_posterior_batch."""


def _posterior_group(model: ObserverModel, step_states: Sequence[np.ndarray], actions: Sequence[np.ndarray],
                     group: list[int], out: list[np.ndarray]) -> None:
    """literal_posterior_batch for the episodes `group` (indices), written into `out`."""
    n = len(group)
    log_pi, log_prior = model.log_pi, np.asarray(model.log_prior, dtype=float)
    lengths = np.array([len(actions[i]) for i in group], dtype=np.int64)
    t_max = int(lengths.max())
    if t_max:
        ss = np.concatenate([np.asarray(step_states[i], dtype=np.int64) for i in group])
        aa = np.concatenate([np.asarray(actions[i], dtype=np.int64) for i in group])
    else:
        ss = aa = np.zeros(0, dtype=np.int64)
    x = log_pi[:, ss, aa].T  # float[sum T, H]
    if len(x) and not np.isfinite(x).any(axis=1).all():
        for i in group:
            _literal_rows(model, np.asarray(step_states[i]), np.asarray(actions[i]))  # raises for the first such
    # padded [episodes, t_max + 1, H]: row 0 the prior, then the steps; np.add.accumulate along the steps
    joint = np.zeros((n, t_max + 1, len(log_prior)))
    joint[:, 0] = log_prior
    ep = np.repeat(np.arange(n), lengths)
    starts = np.zeros(n, dtype=np.int64)
    np.cumsum(lengths[:-1], out=starts[1:])
    t = np.arange(len(ss)) - np.repeat(starts, lengths) + 1
    joint[ep, t] = x
    np.add.accumulate(joint, axis=1, out=joint)
    # back to one row per (episode, t <= T_i), then the normaliser per row as _literal_rows does
    rows_ep = np.repeat(np.arange(n), lengths + 1)
    rows_t = np.arange(int(lengths.sum()) + n) - np.repeat(starts + np.arange(n), lengths + 1)
    flat = joint[rows_ep, rows_t]
    del joint
    top = np.maximum.reduce(flat, axis=1)
    shift = np.where(np.isfinite(top), top, 0.0)
    total = np.add.reduce(np.exp(flat - shift[:, None]), axis=1)
    norm = np.array([math.log(v) + c if v > 0 else (-math.inf if v == 0 else math.nan)
                     for v, c in zip(total.tolist(), shift.tolist(), strict=True)])
    posterior = np.exp(flat - norm[:, None])
    bounds = np.cumsum(lengths + 1).tolist()
    for i, rows in zip(group, np.split(posterior, bounds[:-1]), strict=True):
        out[i] = rows
