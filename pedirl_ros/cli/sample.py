"""`pedirl sample`: the model's own demonstrations, written in the demonstrations file format.

So that the model and people are analysed by one code path (`pedirl metrics`, `pedirl mlirl`, `pedirl fit`).
"""

from __future__ import annotations

import argparse

from pedirl_ros.cli.options import add_model_arguments, model_params
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.params import MODES

CONDITION_OF_MODE = {"showing": "show", "doing": "do"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_model_arguments(parser, l_max=11)
    parser.add_argument("--mode", choices=MODES, default="showing", help="showing (Eq. 5) or doing (default showing)")
    parser.add_argument("--n", type=int, default=100,
                        help="demonstrations per hypothesis (default 100): participant i demonstrates every "
                             "hypothesis once, as in the experiments")
    parser.add_argument("--reward", default=None, help="only this hypothesis (default: every hypothesis)")
    parser.add_argument("--condition", default=None, help="condition label (default: show / do by mode)")
    parser.add_argument("--out", required=True, help="output file, .jsonl or .csv")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from pedirl_ros.core.demonstrations import WorldCache, demonstration_from_states, write_demonstrations
    from pedirl_ros.core.model import build_model
    from pedirl_ros.core.world import load_world
    if args.n < 1:
        raise ModelError(f"--n: expected an integer >= 1, got {args.n}")
    world = load_world(args.world)
    hypotheses = [args.reward] if args.reward else list(world.hypotheses)
    for name in hypotheses:
        world.hypothesis_index(name)
    model = build_model(world, model_params(args))
    rng = np.random.default_rng(args.seed)
    condition = args.condition or CONDITION_OF_MODE[args.mode]
    ts = model.trajectories
    demos = []
    draws = {name: model.sample(name, args.mode, rng, n=args.n) for name in hypotheses}
    p = model.params
    meta = {"source": "pedirl sample", "mode": args.mode, "lambda": p.temperature, "alpha": p.alpha,
            "l_max": p.l_max, "p_min": p.p_min, "seed": args.seed}
    for i in range(args.n):
        for name in hypotheses:
            j = int(draws[name][i])
            demos.append(demonstration_from_states(
                world, ts.states(j), demo=f"{condition}-{i:04d}-{name}", hypothesis=name, condition=condition,
                participant=f"model-{condition}-{i:04d}", meta=meta))
    n = write_demonstrations(args.out, demos, WorldCache({args.world: world, world.name: world}))
    print(f"wrote {n} {args.mode} demonstrations ({len(hypotheses)} hypotheses x {args.n}) of world {world.name} "
          f"to {args.out}")
    return 0
