"""Does a savvy observer learn more from showing? The 2 x 2 table of `pedirl evaluate`.

{literal, pragmatic observer} x {doing, showing demonstrator}: for every hypothesis R*, demonstrations
are drawn from the demonstrator's distribution over the kept set (seeded), and each observer's
posterior over time gives three numbers per demonstration: the final P(R* | j), the legibility (core
.legibility.legibility) and the steps until P(R*) stays >= the threshold (core.legibility
.steps_to_threshold). Means are over hypotheses (equal weight) and demonstrations; standard errors are
those of that stratified mean, sqrt(sum_h var_h / n_h) / n_hypotheses (with --selection best there is
one demonstration per hypothesis and the SE is over hypotheses). Steps to threshold are averaged over
the demonstrations that reach it; `reached` is that fraction. With --belief a third demonstrator, the
belief-space showing planner (core.belief_planner), is added; its paths may leave the kept set, where
the pragmatic observer falls back to the literal one (column `off-tree`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pedirl_ros.core.belief_planner import BeliefPlanner
from pedirl_ros.core.legibility import legibility, steps_to_threshold
from pedirl_ros.core.measures import mean_se, stratified_mean_se
from pedirl_ros.core.model import TrajectoryModel
from pedirl_ros.core.observer import log_posterior_path
from pedirl_ros.core.params import OBSERVER_MODELS
from pedirl_ros.core.pragmatic import PragmaticObserver


@dataclass(frozen=True)
class CellResult:
    """One cell of the table: an observer watching a demonstrator."""

    observer: str
    demonstrator: str
    n_demonstrations: int
    final_mean: float
    final_se: float
    legibility_mean: float
    legibility_se: float
    steps_mean: float
    steps_se: float
    reached: float
    off_tree: float


def _metrics(p_true: np.ndarray, threshold: float) -> tuple[float, float, float]:
    steps = steps_to_threshold(p_true, threshold)
    return float(p_true[-1]), legibility(p_true), float("nan") if steps is None else float(steps)


def _cell(observer: str, demonstrator: str, per_h: list[list[tuple[float, float, float, bool]]]) -> CellResult:
    final = [np.array([r[0] for r in rows]) for rows in per_h]
    legib = [np.array([r[1] for r in rows]) for rows in per_h]
    steps = np.array([r[2] for rows in per_h for r in rows])
    off = np.array([r[3] for rows in per_h for r in rows], dtype=float)
    fm, fs = stratified_mean_se(final)
    lm, ls = stratified_mean_se(legib)
    reached = np.isfinite(steps)
    sm, ss = mean_se(steps[reached])
    return CellResult(observer, demonstrator, int(sum(len(r) for r in per_h)), fm, fs, lm, ls, sm, ss,
                      float(reached.mean()) if len(steps) else float("nan"), float(off.mean()) if len(off) else 0.0)


def evaluate_model(model: TrajectoryModel, *, n_samples: int, selection: str, threshold: float,
                   rng: np.random.Generator, belief: BeliefPlanner | None = None) -> list[CellResult]:
    """The table's cells (observer x demonstrator), in the order literal/pragmatic x doing/showing[/belief]."""
    world = model.world
    ts = model.trajectories
    pragmatic = PragmaticObserver(model)
    demonstrators = ["doing", "showing"] + (["showing (belief)"] if belief is not None else [])
    results: dict[tuple[str, str], list[list[tuple[float, float, float, bool]]]] = {
        (o, d): [[] for _ in range(world.n_hypotheses)] for o in OBSERVER_MODELS for d in demonstrators
    }
    for h in range(world.n_hypotheses):
        for demonstrator in demonstrators:
            if demonstrator == "showing (belief)":
                demo = belief.plan(h, "showing")  # type: ignore[union-attr]
                paths = [(demo.states, demo.actions, None)]
            else:
                if selection == "best":
                    chosen = np.array([model.select(h, demonstrator, "best", rng)])
                else:
                    chosen = model.sample(h, demonstrator, rng, n=n_samples)
                paths = [(ts.states(int(j)), None, int(j)) for j in chosen]
            cache: dict[object, tuple] = {}
            for states, actions, j in paths:
                key = j if j is not None else tuple(actions.tolist())
                if key not in cache:
                    if actions is None:
                        actions = ts.node_action[ts.path_nodes(j)[1:]].astype(np.int64)
                    literal = np.exp(log_posterior_path(model.log_pi, states, actions, model.log_prior)[1:, h])
                    pragmatic.reset()
                    steps = zip(states[:-1], actions, strict=True)
                    prag = np.array([pragmatic.update(int(s), int(a))[h] for s, a in steps])
                    cache[key] = (_metrics(literal, threshold), _metrics(np.exp(prag), threshold),
                                  not pragmatic.on_tree)
                lit_m, prag_m, off = cache[key]
                results[("literal", demonstrator)][h].append((*lit_m, False))
                results[("pragmatic", demonstrator)][h].append((*prag_m, off))
    return [_cell(o, d, results[(o, d)]) for o in OBSERVER_MODELS for d in demonstrators]


def evaluate_belief(planner: BeliefPlanner, *, n_samples: int, selection: str, threshold: float,
                    rng: np.random.Generator) -> list[CellResult]:
    """Without enumeration (worlds where it cannot finish): the literal observer watching doing paths
    (core.belief_planner.doing_path: the most probable, or sampled given completion within l_max actions)
    and the belief planner's showing paths. The pragmatic observer needs the kept set, so it is absent."""
    world = planner.world
    rows: dict[str, list[list[tuple[float, float, float, bool]]]] = {
        d: [[] for _ in range(world.n_hypotheses)] for d in ("doing", "showing (belief)")}
    for h in range(world.n_hypotheses):
        n = 1 if selection == "best" else n_samples
        for _ in range(n):
            demo = planner.plan(h, "doing", selection, rng)
            rows["doing"][h].append((*_metrics(demo.p_true, threshold), False))
        demo = planner.plan(h, "showing")
        rows["showing (belief)"][h].append((*_metrics(demo.p_true, threshold), False))
    return [_cell("literal", d, rows[d]) for d in rows]
