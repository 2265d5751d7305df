"""`pedirl worlds`: the shipped worlds, their size and hypotheses."""

from __future__ import annotations

import argparse

from pedirl_ros.cli.table import format_table
from pedirl_ros.core.world import load_world, shipped_worlds


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("world", nargs="?", help="show one world's grid instead of the list")


def run(args: argparse.Namespace) -> int:
    if args.world:
        w = load_world(args.world)
        print(f"{w.name} ({w.source}): {w.width}x{w.height}, start {w.cell(w.start)}, discount {w.discount:g}")
        print(f"features: {', '.join(w.features)}; hypotheses: {', '.join(w.hypotheses)}")
        if w.description:
            print(w.description.strip())
        return 0
    rows = []
    for name in shipped_worlds():
        w = load_world(name)
        rows.append([name, f"{w.width}x{w.height}", w.n_states, ", ".join(w.hypotheses)])
    print(format_table(["world", "size", "states", "hypotheses"], rows))
    return 0
