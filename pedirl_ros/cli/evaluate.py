"""`pedirl evaluate`: does a savvy observer learn more from showing? The 2 x 2 table (analysis.evaluate).

{literal, pragmatic observer} x {doing, showing demonstrator}, demonstrations drawn per hypothesis (seeded);
per cell the final P(R* | j), the legibility and the steps until P(R*) stays >= the threshold, with their
standard errors; --belief adds the belief-space showing planner. pedirl_ros/analysis/evaluate.py says how
each number is computed.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from typing import TYPE_CHECKING

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.cli.options import add_model_arguments, planner_params
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.params import DEFAULT_PLANNER, PLANNER_CHOICES, BeliefParams

if TYPE_CHECKING:
    import numpy as np

    from pedirl_ros.analysis.evaluate import CellResult
    from pedirl_ros.core.belief_planner import BeliefPlanner


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_model_arguments(parser, belief=True)
    parser.add_argument("--samples", type=int, default=200,
                        help="demonstrations sampled per hypothesis and demonstrator (default 200)")
    parser.add_argument("--selection", choices=("sample", "best"), default="sample",
                        help="sample demonstrations (default) or take each demonstrator's most probable one")
    parser.add_argument("--threshold", type=float, default=0.8,
                        help="posterior threshold for 'steps to threshold', in (0, 1] (default 0.8)")
    parser.add_argument("--belief", action="store_true",
                        help="add the belief-space showing planner as a third demonstrator (at the same l_max)")
    parser.add_argument("--planner", choices=PLANNER_CHOICES, default=DEFAULT_PLANNER,
                        help="exact: enumerate the kept set; belief: no enumeration, for worlds where it cannot "
                        "finish (literal observer only); auto (default): exact when its estimated size fits the "
                        "budget, else belief (docs/planners.md)")
    parser.add_argument("--weight", type=float, default=BeliefParams.weight,
                        help=f"belief planner: weight of the log-posterior gain (default {BeliefParams.weight:g})")
    parser.add_argument("--json", action="store_true", help="print the cells as JSON")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from pedirl_ros.analysis.evaluate import evaluate_model
    from pedirl_ros.core.belief_planner import BeliefPlanner
    from pedirl_ros.core.planner_choice import build_planner
    from pedirl_ros.core.world import load_world
    if args.samples < 1:
        raise ModelError(f"--samples: expected an integer >= 1, got {args.samples}")
    if not 0.0 < args.threshold <= 1.0:
        raise ModelError(f"--threshold: expected a number in (0, 1], got {args.threshold}")
    world = load_world(args.world)
    params, belief_params = planner_params(args, weight=args.weight)
    rng = np.random.default_rng(args.seed)
    choice, built = build_planner(world, params, args.planner, belief_params)
    if not args.json:
        print(f"planner {choice.planner}: {choice.reason}")
    if isinstance(built, BeliefPlanner):
        return _run_belief(args, world, params, rng, built, choice.event_fields())
    model = built
    belief = None
    if args.belief:
        belief = BeliefPlanner(world, params, BeliefParams(weight=args.weight, l_max=params.l_max,
                                                           p_min=params.p_min, include_cutoff=params.include_cutoff))
    cells = evaluate_model(model, n_samples=args.samples, selection=args.selection, threshold=args.threshold,
                           rng=rng, belief=belief)
    if args.json:
        print(json.dumps({"world": world.name, **choice.event_fields(), "selection": args.selection,
                          "samples": args.samples,
                          "seed": args.seed, "threshold": args.threshold,
                          "params": {"lambda": params.temperature} | {k: v for k, v in asdict(params).items()
                                                                      if k not in ("temperature", "prior",
                                                                                   "max_model_mb")},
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
    from pedirl_ros.analysis.evaluate import evaluate_belief
    cells = evaluate_belief(planner, n_samples=args.samples, selection=args.selection, threshold=args.threshold,
                            rng=rng)
    if args.json:
        print(json.dumps({"world": world.name, **planner_fields, "selection": args.selection,
                          "samples": args.samples, "seed": args.seed, "threshold": args.threshold,
                          "l_max": planner.l_max, "cells": [asdict(c) for c in cells]}, indent=2))
        return 0
    per = "1 (the most probable)" if args.selection == "best" else f"{args.samples} sampled (seed {args.seed})"
    print(f"world {world.name}: {world.n_hypotheses} hypotheses; doing: {per} demonstrations each, showing: the "
          f"belief planner's demonstration (l_max {planner.l_max}, weight {args.weight:g}, "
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
