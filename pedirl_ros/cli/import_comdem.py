"""`pedirl import comdem PATH --out FILE`: the paper's Experiment 2 human demonstrations, read in place.

PATH is the user's copy of `experiments/data/exp1-demon_trajs.pd.pkl` from the GitHub repository
markkho/comdem-data-code (that repository's "exp1" is the paper's colored-tile Experiment 2). The data has
no licence: it is read where the user keeps it and converted to our demonstrations format (world exp2).
Needs pandas: pip install 'pedirl_ros[data]'.
"""

from __future__ import annotations

import argparse
from collections import Counter


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="exp1-demon_trajs.pd.pkl of comdem-data-code (the colored-tile experiment)")
    parser.add_argument("--out", required=True, help="demonstrations file to write, .jsonl or .csv")
    parser.add_argument("--world", default="exp2",
                        help="world the demonstrations are checked against (default exp2, the same grid)")


def run(args: argparse.Namespace) -> int:
    from pedirl_ros.core.comdem import read_comdem
    from pedirl_ros.core.demonstrations import WorldCache, write_demonstrations
    from pedirl_ros.core.world import load_world
    world = load_world(args.world)
    demos = read_comdem(args.path, world, world_ref=args.world)
    n = write_demonstrations(args.out, demos, WorldCache({args.world: world, world.name: world}))
    counts = Counter(d.condition for d in demos)
    participants = len({d.participant for d in demos})
    by_condition = ", ".join(f"{c} {k}" for c, k in sorted(counts.items()))
    print(f"wrote {n} demonstrations ({by_condition}; {participants} participants) of world {world.name} "
          f"to {args.out}")
    return 0
