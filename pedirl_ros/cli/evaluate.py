"""`pedirl evaluate`: does a savvy observer learn more from showing? The 2 x 2 table of issue 6.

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

import argparse
import json
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

from pedirl_ros.cli.options import add_model_arguments, model_params
from pedirl_ros.cli.table import format_table
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.params import DEFAULT_PLANNER, OBSERVER_MODELS, PLANNER_CHOICES, BeliefParams

if TYPE_CHECKING:
    import numpy as np

    from pedirl_ros.core.belief_planner import BeliefPlanner
    from pedirl_ros.core.model import TrajectoryModel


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


def _stratified(values: list[np.ndarray]) -> tuple[float, float]:
    """Mean over strata (equal weight) and its standard error; nan when nothing to average."""
    import numpy as np
    groups = [np.asarray(v, dtype=float) for v in values if len(v)]
    if not groups:
        return float("nan"), float("nan")
    means = np.array([g.mean() for g in groups])
    if all(len(g) == 1 for g in groups):
        se = means.std(ddof=1) / np.sqrt(len(means)) if len(means) > 1 else float("nan")
        return float(means.mean()), float(se)
    var = np.array([g.var(ddof=1) / len(g) if len(g) > 1 else 0.0 for g in groups])
    return float(means.mean()), float(np.sqrt(var.sum()) / len(groups))


def _pooled(values: np.ndarray) -> tuple[float, float]:
    import numpy as np
    if len(values) == 0:
        return float("nan"), float("nan")
    se = values.std(ddof=1) / np.sqrt(len(values)) if len(values) > 1 else float("nan")
    return float(values.mean()), float(se)


def _metrics(p_true: np.ndarray, threshold: float) -> tuple[float, float, float]:
    from pedirl_ros.core.legibility import legibility, steps_to_threshold
    steps = steps_to_threshold(p_true, threshold)
    return float(p_true[-1]), legibility(p_true), float("nan") if steps is None else float(steps)


def _cell(observer: str, demonstrator: str, per_h: list[list[tuple[float, float, float, bool]]]) -> CellResult:
    import numpy as np
    final = [np.array([r[0] for r in rows]) for rows in per_h]
    legib = [np.array([r[1] for r in rows]) for rows in per_h]
    steps = np.array([r[2] for rows in per_h for r in rows])
    off = np.array([r[3] for rows in per_h for r in rows], dtype=float)
    fm, fs = _stratified(final)
    lm, ls = _stratified(legib)
    reached = np.isfinite(steps)
    sm, ss = _pooled(steps[reached])
    return CellResult(observer, demonstrator, int(sum(len(r) for r in per_h)), fm, fs, lm, ls, sm, ss,
                      float(reached.mean()) if len(steps) else float("nan"), float(off.mean()) if len(off) else 0.0)


def evaluate_model(model: TrajectoryModel, *, n_samples: int, selection: str, threshold: float,
                   rng: np.random.Generator, belief: BeliefPlanner | None = None) -> list[CellResult]:
    """The table's cells (observer x demonstrator), in the order literal/pragmatic x doing/showing[/belief]."""
    import numpy as np

    from pedirl_ros.core.observer import log_posterior_path
    from pedirl_ros.core.pragmatic import PragmaticObserver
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
    (core.belief_planner.doing_path: the most probable, or sampled given completion within the horizon)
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


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_model_arguments(parser)
    parser.add_argument("--samples", type=int, default=200,
                        help="demonstrations sampled per hypothesis and demonstrator (default 200)")
    parser.add_argument("--selection", choices=("sample", "best"), default="sample",
                        help="sample demonstrations (default) or take each demonstrator's most probable one")
    parser.add_argument("--threshold", type=float, default=0.8,
                        help="posterior threshold for 'steps to threshold', in (0, 1] (default 0.8)")
    parser.add_argument("--belief", action="store_true",
                        help="add the belief-space showing planner as a third demonstrator (horizon = lmax)")
    parser.add_argument("--planner", choices=PLANNER_CHOICES, default=DEFAULT_PLANNER,
                        help="exact: enumerate the kept set; belief: no enumeration, for worlds where it cannot "
                        "finish (literal observer only); auto (default): exact when its estimated size fits the "
                        "budget, else belief (docs/planners.md)")
    parser.add_argument("--horizon", type=int, default=None,
                        help="belief planner: most actions per demonstration (default: chosen from the gain)")
    parser.add_argument("--weight", type=float, default=BeliefParams.weight,
                        help=f"belief planner: weight of the log-posterior gain (default {BeliefParams.weight:g})")
    parser.add_argument("--json", action="store_true", help="print the cells as JSON")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from pedirl_ros.core.belief_planner import BeliefPlanner
    from pedirl_ros.core.planner_choice import build_planner
    from pedirl_ros.core.world import load_world
    if args.samples < 1:
        raise ModelError(f"--samples: expected an integer >= 1, got {args.samples}")
    if not 0.0 < args.threshold <= 1.0:
        raise ModelError(f"--threshold: expected a number in (0, 1], got {args.threshold}")
    world = load_world(args.world)
    params = model_params(args)
    rng = np.random.default_rng(args.seed)
    choice, built = build_planner(world, params, args.planner,
                                  BeliefParams(weight=args.weight, horizon=args.horizon))
    if not args.json:
        print(f"planner {choice.planner}: {choice.reason}")
    if isinstance(built, BeliefPlanner):
        return _run_belief(args, world, params, rng, built, choice.event_fields())
    model = built
    belief = None
    if args.belief:
        belief = BeliefPlanner(world, params, BeliefParams(weight=args.weight, horizon=params.l_max,
                                                           p_min=params.p_min, include_cutoff=params.include_cutoff))
    cells = evaluate_model(model, n_samples=args.samples, selection=args.selection, threshold=args.threshold,
                           rng=rng, belief=belief)
    if args.json:
        print(json.dumps({"world": world.name, **choice.event_fields(), "selection": args.selection,
                          "samples": args.samples,
                          "seed": args.seed, "threshold": args.threshold,
                          "params": {k: v for k, v in asdict(params).items() if k not in ("prior", "max_model_mb")},
                          "cells": [asdict(c) for c in cells]}, indent=2))
        return 0
    per = "1 (the most probable)" if args.selection == "best" else f"{args.samples} sampled (seed {args.seed})"
    print(f"world {world.name}: {world.n_hypotheses} hypotheses x {per} demonstrations each; "
          f"{model.trajectories.n_trajectories} kept trajectories (lambda={params.temperature:g}, "
          f"alpha={params.alpha:g}, l_max={params.l_max}, p_min={params.p_min:g})")
    _print_cells(cells, args.threshold)
    return 0


def _run_belief(args: argparse.Namespace, world, params, rng: np.random.Generator, planner: BeliefPlanner,
                planner_fields: dict) -> int:
    cells = evaluate_belief(planner, n_samples=args.samples, selection=args.selection, threshold=args.threshold,
                            rng=rng)
    if args.json:
        print(json.dumps({"world": world.name, **planner_fields, "selection": args.selection,
                          "samples": args.samples, "seed": args.seed, "threshold": args.threshold,
                          "horizon": planner.horizon, "cells": [asdict(c) for c in cells]}, indent=2))
        return 0
    per = "1 (the most probable)" if args.selection == "best" else f"{args.samples} sampled (seed {args.seed})"
    print(f"world {world.name}: {world.n_hypotheses} hypotheses; doing: {per} demonstrations each, showing: the "
          f"belief planner's demonstration (horizon {planner.horizon}, weight {args.weight:g}, "
          f"lambda={params.temperature:g}); no enumeration, so no pragmatic observer")
    _print_cells(cells, args.threshold)
    return 0


def _print_cells(cells: list[CellResult], threshold: float) -> None:
    t = f"{threshold:g}"
    rows = [[c.observer, c.demonstrator, f"{c.final_mean:.4f}", f"{c.final_se:.4f}", f"{c.legibility_mean:.4f}",
             f"{c.legibility_se:.4f}", f"{c.steps_mean:.2f}", f"{c.steps_se:.2f}", f"{c.reached:.3f}",
             f"{c.off_tree:.3f}"] for c in cells]
    print(format_table(["observer", "demonstrator", "final P(R*)", "se", "legibility", "se", f"steps to {t}", "se",
                        "reached", "off-tree"], rows))
