"""`pedirl mlirl FILE`: maximum-likelihood IRL weights from a demonstrations file (Section 4.3)."""

from __future__ import annotations

import argparse
import json

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.cli.options import seed_arg
from pedirl_ros.core.errors import DemonstrationError
from pedirl_ros.core.params import BACKUPS, MLIRLOptions


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="demonstrations file (.jsonl or .csv; format in docs/demonstrations.md)")
    parser.add_argument("--by", choices=("group", "demo", "all"), default="group",
                        help="one fit per hypothesis x condition group (default), per demonstration, or one for all "
                             "demonstrations of a world")
    d = MLIRLOptions()
    parser.add_argument("--lambda", dest="temperature", type=float, default=d.temperature,
                        help=f"Boltzmann temperature lambda of the demonstrator model, > 0 (default {d.temperature:g})")
    parser.add_argument("--bound", type=float, default=d.weight_bound,
                        help=f"non-goal weights are learned in [-bound, 0] (default {d.weight_bound:g}, our choice: "
                             "the paper only says non-positive)")
    goal = parser.add_mutually_exclusive_group()
    goal.add_argument("--goal-weight", type=float, default=None,
                      help="fix the goal weights at this value (default: a goal reward shared by every "
                           "hypothesis is fixed at it, as exp2's +10; goals that differ, as exp1's, are learned)")
    goal.add_argument("--learn-goal", action="store_true", help="learn the goal weight in [0, bound]")
    parser.add_argument("--backup", choices=BACKUPS, default=d.backup,
                        help="soft value backup: boltzmann (default, the cited MLIRL's) or mellowmax (a contraction)")
    parser.add_argument("--restarts", type=int, default=d.restarts, help=f"starting points (default {d.restarts})")
    parser.add_argument("--seed", type=seed_arg, default=0, help="seed of the random restarts (default 0)")
    parser.add_argument("--allow-incomplete", action="store_true",
                        help="accept demonstrations that do not end in an absorbing cell")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from pedirl_ros.core import measures
    from pedirl_ros.core.demonstrations import WorldCache, read_demonstrations
    from pedirl_ros.core.mlirl import mlirl
    worlds = WorldCache()
    demos = read_demonstrations(args.file, worlds=worlds, allow_incomplete=args.allow_incomplete)
    if not demos:
        raise DemonstrationError(f"{args.file}: no demonstrations")
    options = MLIRLOptions(temperature=args.temperature, weight_bound=args.bound, goal_weight=args.goal_weight,
                           learn_goal=args.learn_goal, restarts=args.restarts, backup=args.backup)
    groups: dict[tuple, list] = {}
    for d in demos:
        key = {"group": (d.world, d.hypothesis, d.condition), "demo": (d.world, d.hypothesis, d.condition, d.demo),
               "all": (d.world,)}[args.by]
        groups.setdefault(key, []).append(d)
    rng = np.random.default_rng(args.seed)
    results = []
    for key, members in groups.items():
        world = worlds.get(key[0])
        fit = mlirl(world, members, options=options, rng=rng)
        colored = measures.colored_features(world)
        distance = None
        if args.by != "all" and colored:
            true = world.feature_reward[world.hypothesis_index(key[1]), list(colored)]
            distance = float(np.linalg.norm(fit.weights[list(colored)] - true))
        results.append({
            "world": world.name,
            "hypothesis": key[1] if len(key) > 1 else None,
            "condition": key[2] if len(key) > 2 else None,
            "demo": key[3] if len(key) > 3 else None,
            "n_demonstrations": len(members),
            "n_steps": fit.n_steps,
            "weights": {f: float(w) for f, w in zip(fit.features, fit.weights, strict=True)},
            "distance_to_true": distance,
            "log_likelihood": fit.log_likelihood,
            "gradient_norm": fit.gradient_norm,
            "iterations": fit.iterations,
            "converged": fit.converged,
        })
    if args.json:
        print(json.dumps({"options": {"lambda": options.temperature, "bound": options.weight_bound,
                                      "goal_weight": options.goal_weight, "learn_goal": options.learn_goal,
                                      "backup": options.backup, "restarts": options.restarts},
                          "fits": results}, indent=2))
        return 0
    features = list(results[0]["weights"])
    header = ["hypothesis", "condition"] + (["demo"] if args.by == "demo" else []) + ["n", "steps"]
    header += [f"w_{f}" for f in features] + ["dist(true)", "log-lik", "|grad|", "iters", "converged"]
    rows = []
    for r in results:
        row = [r["hypothesis"] or "-", r["condition"] or "-"] + ([r["demo"]] if args.by == "demo" else [])
        row += [r["n_demonstrations"], r["n_steps"]] + [f"{r['weights'][f]:.3f}" for f in features]
        row += ["-" if r["distance_to_true"] is None else f"{r['distance_to_true']:.3f}", f"{r['log_likelihood']:.3f}",
                f"{r['gradient_norm']:.1e}", r["iterations"], "yes" if r["converged"] else "no"]
        rows.append(row)
    print(f"MLIRL on {len(demos)} demonstrations from {args.file}: lambda={options.temperature:g} (temperature), "
          f"{options.backup} backup, non-goal weights in [-{options.weight_bound:g}, 0], goal "
          f"{'learned' if options.learn_goal else 'fixed where every hypothesis shares it, else learned'}; "
          "dist(true) = |w - w_true| over the colored features")
    print(format_table(header, rows))
    return 0
