"""`pedirl worlds`: the shipped worlds, their size and hypotheses; one world's grid as ASCII."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from pedirl_ros.analysis.tables import format_table

if TYPE_CHECKING:
    from pedirl_ros.core.world import World

BLOCKED, START = "#", "S"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("world", nargs="?", help="a shipped world's name or a world file: print its grid")


def feature_symbols(world: World) -> list[str]:
    """One character per feature: '.' for the first, then a one-letter label or the name's first free letter."""
    taken = {BLOCKED, START, "."}
    symbols = ["."]
    label_of = {}
    for cell, text in world.labels.items():
        if world.has_cell(cell):
            label_of.setdefault(int(world.state_feature[world.state(cell)]), text)
    for f, name in enumerate(world.features[1:], start=1):
        candidates = [label_of.get(f, "")] if len(label_of.get(f, "")) == 1 else []
        candidates += [c for c in name + name.upper() if c.isalnum()] + list("abcdefghijklmnopqrstuvwxyz0123456789")
        symbol = next((c for c in candidates if c and c not in taken), "?")
        taken.add(symbol)
        symbols.append(symbol)
    return symbols


def ascii_grid(world: World) -> list[str]:
    """The grid, top row first: a feature symbol per free cell, '#' blocked, 'S' the start."""
    symbols = feature_symbols(world)
    rows = [[BLOCKED] * world.width for _ in range(world.height)]
    for s, (x, y) in enumerate(world.state_cells):
        rows[world.height - 1 - int(y)][int(x)] = symbols[int(world.state_feature[s])]
    x, y = world.cell(world.start)
    rows[world.height - 1 - y][x] = START
    return ["".join(row) for row in rows]


def legend(world: World) -> list[str]:
    symbols = feature_symbols(world)
    start_feature = world.features[int(world.state_feature[world.start])]
    lines = [f"  {START}  start, cell {world.cell(world.start)} ({start_feature})",
             f"  {BLOCKED}  blocked (wall or occupied/unknown map cell)"]
    for f, (name, symbol) in enumerate(zip(world.features, symbols, strict=True)):
        absorbing = world.absorbing[world.state_feature == f]
        note = ", absorbing" if absorbing.size and absorbing.all() else ""
        rewards = ", ".join(f"{h} {world.feature_reward[i, f]:g}" for i, h in enumerate(world.hypotheses))
        lines.append(f"  {symbol}  {name}{note}: {int((world.state_feature == f).sum())} cells; reward {rewards}")
    return lines


def run(args: argparse.Namespace) -> int:
    from pedirl_ros.core.world import load_world, shipped_worlds
    if args.world:
        w = load_world(args.world)
        print(f"{w.name} ({w.source}): {w.width}x{w.height} cells, {w.n_states} free, start {w.cell(w.start)}, "
              f"discount {w.discount:g}")
        if w.frame is not None:
            f = w.frame
            print(f"map frame: cell {f.cell_size:g} m, origin ({f.origin_x:g}, {f.origin_y:g}) m, yaw {f.yaw:g} rad")
        print(f"hypotheses: {', '.join(w.hypotheses)}")
        if w.description:
            print(w.description.strip())
        print()
        print("\n".join(ascii_grid(w)))
        print()
        print("legend (x to the right, y up; the top row printed first):")
        print("\n".join(legend(w)))
        return 0
    rows = []
    for name in shipped_worlds():
        w = load_world(name)
        rows.append([name, f"{w.width}x{w.height}", w.n_states, ", ".join(w.hypotheses)])
    print(format_table(["world", "size", "states", "hypotheses"], rows))
    return 0
