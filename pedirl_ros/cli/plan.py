"""`pedirl plan`: the most probable (or sampled) demonstrations of one reward, showing or doing."""

from __future__ import annotations

import argparse
import json

from pedirl_ros.cli.options import add_model_arguments, planner_params
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.params import DEFAULT_PLANNER, MODES, PLANNER_CHOICES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_model_arguments(parser, belief=True)
    parser.add_argument("--reward", required=True, help="name of the hypothesis to demonstrate, e.g. oxo")
    parser.add_argument("--mode", choices=MODES, default="showing", help="showing (Eq. 5) or doing (default showing)")
    parser.add_argument("--top", type=int, default=5, help="how many trajectories to print (default 5)")
    parser.add_argument("--sample", type=int, default=0, metavar="N",
                        help="print N demonstrations sampled with --seed instead of the top ones")
    parser.add_argument("--planner", choices=PLANNER_CHOICES, default=DEFAULT_PLANNER,
                        help="exact: enumerate the kept set (Algorithm 1); belief: belief-space search, no "
                        "enumeration; auto (default): exact when its estimated size fits the budget "
                        "(--max-model-mb), else belief (docs/planners.md); --lmax bounds both")
    parser.add_argument("--json", action="store_true", help="print machine-readable JSON (fields in docs/cli.md)")


def run(args: argparse.Namespace) -> int:
    if args.top < 1 or args.sample < 0:
        raise ModelError("--top must be >= 1 and --sample >= 0")
    from pedirl_ros.analysis.plan import plan_report
    from pedirl_ros.core.world import load_world

    params, belief = planner_params(args)
    report = plan_report(load_world(args.world), args.reward, args.mode, params, planner=args.planner, belief=belief,
                         top=args.top, sample=args.sample, seed=args.seed)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    p = report["params"]
    size = (f"{report['n_trajectories']} trajectories" if report["n_trajectories"] is not None
            else "belief-space search")
    l_max = "from the gain" if p["l_max"] is None else p["l_max"]
    print(f"world {report['world']}, reward {report['reward']}, mode {report['mode']}: "
          f"{size} (lambda={p['lambda']:g}, alpha={p['alpha']:g}, "
          f"l_max={l_max}, p_min={p['p_min']:g}, discount={report['discount']:g})")
    print(f"planner {report['planner']}: {report['planner_reason']}")
    from pedirl_ros.analysis.tables import format_table  # here: the JSON output does not need it

    label = "P_showing(j|R)" if report["mode"] == "showing" else "P_doing(j|R)"
    rows = [[r["rank"], r["actions"], r["length"], "-" if r["p"] is None else f"{r['p']:.4g}",
             f"{r['p_doing_product']:.4g}", f"{r['posterior_true']:.4f}"] for r in report["trajectories"]]
    print(format_table(["rank", "actions", "steps", label, "prod P_doing", "P_obs(R|j)"], rows))
    return 0
