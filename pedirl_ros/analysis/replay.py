"""Offline replay of a recorded episode: the observer re-run, compared with the online beliefs, and scored.

Per episode (bag.episodes.Episode) and world:
- the path from the recorded poses and the offline posterior after each step, float[n_steps + 1,
  n_hypotheses] (row 0 the prior), by the observer node's own pipeline (core.observation: the same
  cell entry, gap fills and refusals, and the same observer model, literal or pragmatic);
- the largest absolute difference from the recorded `belief` messages;
- legibility (Dragan, Lee & Srinivasa 2013, core.legibility), the step after which P(R*) stays above
  a threshold, the final P(R*), the path's cost relative to the optimal one, its length ratio, and the
  behavioural measures of core.measures.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pedirl_ros.bag.episodes import Episode
from pedirl_ros.core import legibility as leg
from pedirl_ros.core import measures
from pedirl_ros.core.observation import (
    ObservationPipeline,
    ObserverConfig,
    ObserverModel,
    decode_positions,
    literal_posterior_batch,
    track_in_cells,
)

__all__ = ["BEHAVIOUR_MEASURES", "EpisodeResult", "ObserverConfig", "ObserverModel", "analyze_episode",
           "analyze_episodes", "compare_beliefs"]

BEHAVIOUR_MEASURES: tuple[str, ...] = measures.MEASURES
"""Names of the behavioural measures (core.measures) in the table."""


@dataclass(frozen=True)
class EpisodeResult:
    """One row of the analysis table (nan / None where a measure is undefined).

    posterior: float[n_steps + 1, n_hypotheses], the offline posterior (kept for the figure; the CLI
    drops it once the row is written). recorded: float[n_beliefs, n_hypotheses], the online beliefs
    in world order (empty when they cannot be compared).
    """

    condition: str
    index: int
    episode_id: str | None
    hypothesis: str | None
    mode: str | None
    world: str
    status: str
    n_steps: int
    final_p_true: float
    legibility: float
    steps_to_threshold: int | None
    relative_cost: float
    length_ratio: float
    belief_max_diff: float
    n_beliefs: int
    behaviour: dict[str, float | int | bool | None]
    path_measured: bool
    """False when the path measures (legibility, steps_to_threshold, relative_cost, behaviour) were left out:
    no known true hypothesis, no step, or a path re-anchored by a jump. steps_to_threshold None then means
    "left out", not "never reached"."""
    notes: tuple[str, ...]
    states: np.ndarray = field(repr=False)
    posterior: np.ndarray = field(repr=False)
    recorded: np.ndarray = field(repr=False)
    recorded_steps: np.ndarray = field(repr=False)


def compare_beliefs(posterior: np.ndarray, recorded: np.ndarray, steps: np.ndarray) -> tuple[float, np.ndarray, str]:
    """Largest |offline - online| over the recorded beliefs, and which offline step each one is.

    posterior: float[T + 1, H] (row 0 the prior); recorded: float[n_beliefs, H] in the same hypothesis
    order; steps: int[n_beliefs], the step of each belief when the recording says it (-1 = unknown).
    Without steps, T beliefs are the posteriors after steps 1..T and T + 1 beliefs start with the prior.
    Returns (max diff, int[n_beliefs] offline row of each belief, -1 = unmatched; a note or "").
    """
    n_b, n_t = len(recorded), len(posterior) - 1
    if n_b == 0:
        return float("nan"), np.zeros(0, dtype=np.int64), ""
    note = ""
    if len(steps) == n_b and steps.min() >= 0:
        if steps.max() <= n_t:  # every belief has its step (the usual case)
            diff = np.abs(posterior[steps] - recorded)
            top = float(diff.max())
            if math.isfinite(top):
                return top, steps, note
            return float(np.nanmax(diff)) if np.isfinite(diff).any() else float("nan"), steps, note
        rows = np.where(steps <= n_t, steps, -1)
        if np.any(rows < 0):
            note = f"{int(np.sum(rows < 0))} belief(s) for steps beyond the {n_t} of the path"
    elif n_b == n_t + 1:
        rows = np.arange(n_b)
    else:
        rows = np.arange(1, n_b + 1)
        if n_b != n_t:
            note = f"{n_b} beliefs recorded for {n_t} steps"
        rows = np.where(rows <= n_t, rows, -1)
    ok = rows >= 0
    if not ok.any():
        return float("nan"), rows, note
    diff = np.abs(posterior[rows[ok]] - recorded[ok])
    top = float(diff.max())
    if math.isfinite(top):  # (then no NaN either: np.nanmax would say the same)
        return top, rows, note
    return float(np.nanmax(diff)) if np.isfinite(diff).any() else float("nan"), rows, note


def analyze_episode(episode: Episode, observer: ObserverModel, *, threshold: float = 0.8) -> EpisodeResult:
    """Replay one episode offline and score it (see the module docstring)."""
    return analyze_episodes([episode], observer, threshold=threshold)[0]


def _frames_fit(episode: Episode, frame_id: str | None) -> bool:
    """No position of the episode is in another frame than the observer's (unnamed frames pass)."""
    return frame_id is None or all(f in ("", frame_id) for f in episode.frames)


def analyze_episodes(episodes: Sequence[Episode], observer: ObserverModel, *,
                     threshold: float = 0.8) -> list[EpisodeResult]:
    """`analyze_episode` for many episodes of one observer, in order, with the same results.

    With the literal observer, the episodes whose positions need none of the tracker's refusals or gap
    fills are tracked together (core.observation.track_in_cells) and their posteriors computed together
    (literal_posterior_batch); the others go through the node's pipeline one by one.
    """
    paths: list[tuple[np.ndarray, np.ndarray, tuple[str, ...]] | None] = [None] * len(episodes)
    if observer.pragmatic is None:
        fit = [i for i, e in enumerate(episodes) if not e.problems and _frames_fit(e, observer.config.frame_id)]
        tracked = track_in_cells(
            observer, [episodes[i].positions for i in fit],
            [_stamps(episodes[i]) for i in fit], [episodes[i].start_cell for i in fit])
        done = [(i, t) for i, t in zip(fit, tracked, strict=True) if t is not None]
        posteriors = literal_posterior_batch(observer, [t.step_states for _, t in done], [t.actions for _, t in done])
        for (i, t), posterior in zip(done, posteriors, strict=True):
            paths[i] = (t.states, posterior, ())
    pipeline: ObservationPipeline | None = None
    results = []
    for i, episode in enumerate(episodes):
        if paths[i] is None:
            pipeline = ObservationPipeline(observer) if pipeline is None else pipeline
            decoded = decode_positions(pipeline, episode.samples(), start_cell=episode.start_cell)
            paths[i] = (decoded.states, decoded.posterior, decoded.notes)
        states, posterior, notes = paths[i]
        paths[i] = None
        results.append(_score(episode, observer, states, posterior, notes, threshold))
    return results


def _belief_order(world, names: tuple[str, ...]) -> list[int] | None:
    """Where each of the world's hypotheses is in a recording's order `names`; None when they are not the
    same hypotheses (worked out once per world and order)."""
    cache = world.__dict__.get("_belief_orders")
    if cache is None:
        cache = {}
        object.__setattr__(world, "_belief_orders", cache)
    if names not in cache:
        same = sorted(names) == sorted(world.hypotheses)
        cache[names] = [names.index(h) for h in world.hypotheses] if same else None
    return cache[names]


def _relative_cost(observer: ObserverModel, h: int, states: np.ndarray) -> float:
    """legibility.relative_cost with the observer's Q*, its V*(start) kept per (hypothesis, start)."""
    best = observer.__dict__.setdefault("_best_value", {})
    key = (h, int(states[0]))
    optimal = best.get(key)
    if optimal is None:
        optimal = best[key] = float(np.max(observer.q[h, key[1]]))
    achieved = leg.path_return(observer.world, h, states, observer.config.discount)
    return (optimal - achieved) / abs(optimal) if optimal != 0 else optimal - achieved


def _stamps(episode: Episode) -> np.ndarray:
    """int[n_poses] stamps of the episode's poses, -1 where unknown (as Episode.samples reads them)."""
    n = len(episode.positions)
    if len(episode.stamps) == n:
        return episode.stamps
    out = np.full(n, -1, dtype=np.int64)
    out[: min(n, len(episode.stamps))] = episode.stamps[:n]
    return out


def _score(episode: Episode, observer: ObserverModel, states: np.ndarray, posterior: np.ndarray,
           path_notes: tuple[str, ...], threshold: float) -> EpisodeResult:
    """The row of one decoded episode: states int[n_cells], posterior float[n_steps + 1, n_hypotheses]."""
    world = observer.world
    cfg = observer.config
    notes = list(episode.notes)
    notes += list(path_notes)
    status = "complete" if episode.complete else "incomplete (no end event)"
    h_true: int | None = None
    if episode.hypothesis is not None:
        if episode.hypothesis in world.hypotheses:
            h_true = world.hypothesis_index(episode.hypothesis)
        else:
            notes.append(f"reward {episode.hypothesis!r} is not a hypothesis of world {world.name!r}")
    if len(states) == 0:
        status = "no poses" if episode.complete else "incomplete (no poses)"
    prag = observer.pragmatic
    if prag is not None and not prag.on_tree:  # core.pragmatic's documented fallback, never silent
        notes.append(f"pragmatic observer: step {prag.off_tree_step} leaves the kept set (l_max {cfg.l_max}, "
                     f"p_min {cfg.p_min:g}); literal observer from there")
    n_steps = len(posterior) - 1

    # Online beliefs, reordered to the world's hypothesis order.
    recorded = np.zeros((0, world.n_hypotheses))
    rec_steps = np.zeros(0, dtype=np.int64)
    diff = float("nan")
    if len(episode.belief):
        names = episode.belief_hypotheses
        if names is None and episode.belief.shape[1] == world.n_hypotheses:
            names = world.hypotheses
            notes.append("no hypotheses message: beliefs assumed in the world's hypothesis order")
        order = None if names is None else _belief_order(world, names)
        if order is None or len(names) != episode.belief.shape[1]:
            notes.append(f"recorded beliefs are over {list(names) if names else episode.belief.shape[1]} "
                         f"hypotheses, world {world.name!r} has {list(world.hypotheses)}: not compared")
        else:
            recorded = episode.belief if order == list(range(len(order))) else episode.belief[:, order]
            diff, rows, note = compare_beliefs(posterior, recorded, episode.belief_steps)
            rec_steps = rows
            if note:
                notes.append(note)

    path_measured = h_true is not None and n_steps > 0 and len(states) == n_steps + 1
    if path_measured:
        p_true = posterior[1:, h_true]
        legibility = leg.legibility(p_true)
        to_threshold = leg.steps_to_threshold(p_true, threshold)
        final = float(posterior[-1, h_true])
        rel_cost = _relative_cost(observer, h_true, states)
    else:
        legibility, to_threshold, rel_cost = float("nan"), None, float("nan")
        final = float(posterior[-1, h_true]) if h_true is not None else float("nan")
    length_ratio = leg.length_ratio(world, states) if n_steps > 0 else float("nan")
    if len(states) != n_steps + 1:
        notes.append("a jump re-anchored the path: path measures are left out")

    behaviour: dict[str, float | int | bool | None] = {}
    if n_steps > 0 and len(states) == n_steps + 1:  # a path of moves (a jump's re-anchoring is not one)
        m = measures.path_measures(world, states, hypothesis=episode.hypothesis)
        behaviour = {name: getattr(m, name) for name in BEHAVIOUR_MEASURES}
    if n_steps > 0 and not world.absorbing[states[-1]]:
        notes.append("the path does not reach an absorbing cell")

    return EpisodeResult(
        condition=episode.condition,
        index=episode.index,
        episode_id=episode.episode_id,
        hypothesis=episode.hypothesis,
        mode=episode.mode,
        world=world.name,
        status=status,
        n_steps=n_steps,
        final_p_true=final,
        legibility=legibility,
        steps_to_threshold=to_threshold,
        relative_cost=rel_cost,
        length_ratio=length_ratio,
        belief_max_diff=diff,
        n_beliefs=len(episode.belief),
        behaviour=behaviour,
        path_measured=path_measured,
        notes=tuple(notes),
        states=states,
        posterior=posterior,
        recorded=recorded,
        recorded_steps=rec_steps,
    )

