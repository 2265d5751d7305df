"""`pedirl plan`: the most probable (or sampled) demonstrations of one reward, showing or doing."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from typing import TYPE_CHECKING

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.cli.options import add_model_arguments, model_params
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.params import DEFAULT_PLANNER, MODES, PLANNER_CHOICES, BeliefParams

if TYPE_CHECKING:
    from pedirl_ros.core.belief_planner import BeliefPlanner
    from pedirl_ros.core.model import TrajectoryModel
    from pedirl_ros.core.world import World


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_model_arguments(parser)
    parser.add_argument("--reward", required=True, help="name of the hypothesis to demonstrate, e.g. oxo")
    parser.add_argument("--mode", choices=MODES, default="showing", help="showing (Eq. 5) or doing (default showing)")
    parser.add_argument("--top", type=int, default=5, help="how many trajectories to print (default 5)")
    parser.add_argument("--sample", type=int, default=0, metavar="N",
                        help="print N demonstrations sampled with --seed instead of the top ones")
    parser.add_argument("--planner", choices=PLANNER_CHOICES, default=DEFAULT_PLANNER,
                        help="exact: enumerate the kept set (Algorithm 1); belief: belief-space search, no "
                        "enumeration; auto (default): exact when its estimated size fits the budget "
                        "(--max-model-mb), else belief (docs/planners.md)")
    parser.add_argument("--horizon", type=int, default=None,
                        help="belief planner: most actions per demonstration (default: chosen from the gain)")
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON (fields in docs/cli.md)")


def plan_report(args: argparse.Namespace) -> dict:
    """The plan as a JSON-ready dict (docs/cli.md documents every field)."""
    from pedirl_ros.core.model import TrajectoryModel
    from pedirl_ros.core.planner_choice import build_planner
    from pedirl_ros.core.world import load_world
    world = load_world(args.world)
    h = world.hypothesis_index(args.reward)
    params = model_params(args)
    if args.horizon is not None and args.horizon < 1:
        raise ModelError(f"--horizon: expected an integer >= 1, got {args.horizon}")
    choice, planner = build_planner(world, params, args.planner, BeliefParams(horizon=args.horizon))
    if isinstance(planner, TrajectoryModel):
        rows, n_trajectories = _exact_rows(planner, world, h, args)
    else:
        rows, n_trajectories = _belief_rows(planner, world, h, args), None
    return {
        "world": world.name,
        "reward": args.reward,
        "mode": args.mode,
        "planner": choice.planner,
        "planner_reason": choice.reason,
        "params": {"lambda": params.temperature}
        | {k: v for k, v in asdict(params).items() if k not in ("temperature", "prior", "max_model_mb")},
        "discount": world.discount if params.discount is None else params.discount,
        "n_trajectories": n_trajectories,
        "trajectories": rows,
    }


def _exact_rows(model: TrajectoryModel, world: World, h: int, args: argparse.Namespace) -> tuple[list, int]:
    import numpy as np
    ts = model.trajectories
    if args.sample > 0:
        chosen = model.sample(h, args.mode, np.random.default_rng(args.seed), n=args.sample)
    else:
        chosen = model.top(h, args.mode, args.top)
    log_p = model.log_distribution(args.mode)
    rows = []
    for rank, j in enumerate(chosen, start=1):
        j = int(j)
        rows.append({
            "rank": rank,
            "index": j,
            "actions": ts.actions(j),
            "cells": [list(world.cell(s)) for s in ts.states(j)],
            "length": int(ts.lengths[j]),
            "complete": bool(ts.complete[j]),
            "p": float(np.exp(log_p[h, j])),
            "p_showing": float(np.exp(model.log_p_showing[h, j])),
            "p_doing_set": float(np.exp(model.log_distribution("doing")[h, j])),
            "p_doing_product": float(np.exp(model.log_p_doing[h, j])),
            "posterior_true": float(np.exp(model.log_p_observing[h, j])),
        })
    return rows, ts.n_trajectories


def _belief_rows(planner: BeliefPlanner, world: World, h: int, args: argparse.Namespace) -> list:
    """One demonstration (the best), or --sample N seeded draws; probabilities over a kept set do not exist
    here, so `p`, `p_showing` and `p_doing_set` are null."""
    import numpy as np
    rng = np.random.default_rng(args.seed)
    demos = ([planner.plan(h, args.mode, "sample", rng) for _ in range(args.sample)] if args.sample > 0
             else [planner.plan(h, args.mode, "best")])
    rows = []
    for rank, demo in enumerate(demos, start=1):
        steps = planner.log_pi[h, demo.states[:-1], demo.actions]
        rows.append({
            "rank": rank, "index": None, "actions": demo.action_string,
            "cells": [list(world.cell(int(s))) for s in demo.states], "length": len(demo.actions),
            "complete": demo.complete, "p": None, "p_showing": None, "p_doing_set": None,
            "p_doing_product": float(np.exp(np.sum(steps))),
            "posterior_true": float(np.exp(demo.log_posterior[-1, h])),
        })
    return rows


def run(args: argparse.Namespace) -> int:
    if args.top < 1 or args.sample < 0:
        raise ModelError("--top must be >= 1 and --sample >= 0")
    report = plan_report(args)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    p = report["params"]
    size = (f"{report['n_trajectories']} trajectories" if report["n_trajectories"] is not None
            else "belief-space search")
    print(f"world {report['world']}, reward {report['reward']}, mode {report['mode']}: "
          f"{size} (lambda={p['lambda']:g}, alpha={p['alpha']:g}, "
          f"l_max={p['l_max']}, p_min={p['p_min']:g}, discount={report['discount']:g})")
    print(f"planner {report['planner']}: {report['planner_reason']}")
    label = "P_showing(j|R)" if report["mode"] == "showing" else "P_doing(j|R)"
    rows = [[r["rank"], r["actions"], r["length"], "-" if r["p"] is None else f"{r['p']:.4g}",
             f"{r['p_doing_product']:.4g}", f"{r['posterior_true']:.4f}"] for r in report["trajectories"]]
    print(format_table(["rank", "actions", "steps", label, "prod P_doing", "P_obs(R|j)"], rows))
    return 0
