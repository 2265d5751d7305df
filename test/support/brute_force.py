"""An independent, deliberately plain reference implementation of the model for small worlds.

No numpy in the maths, no pruning: value iteration over dicts, every action sequence up to l_max.
Used only by the tests to check the fast array path.
"""

from __future__ import annotations

import math
from itertools import product

from pedirl_ros.core.world import World

MOVES = {"^": (0, 1), "v": (0, -1), "<": (-1, 0), ">": (1, 0)}


def _cells(world: World) -> list[tuple[int, int]]:
    return [world.cell(s) for s in range(world.n_states)]


def _step(world: World, cell: tuple[int, int], symbol: str) -> tuple[int, int] | None:
    dx, dy = MOVES[symbol]
    nxt = (cell[0] + dx, cell[1] + dy)
    return nxt if world.has_cell(nxt) else None


def _absorbing(world: World, cell: tuple[int, int]) -> bool:
    return bool(world.absorbing[world.state(cell)])


def ends_for(world: World, h: int, cell: tuple[int, int]) -> bool:
    """Does entering `cell` end hypothesis h's episode? Goal reading "own": only the absorbing cells whose
    reward under h is the highest any hypothesis gives them."""
    if not _absorbing(world, cell):
        return False
    if world.goal_reading == "all":
        return True
    rewards = [_reward(world, k, cell) for k in range(world.n_hypotheses)]
    return rewards[h] >= max(rewards)


def _reward(world: World, h: int, cell: tuple[int, int]) -> float:
    return float(world.feature_reward[h][world.state_feature[world.state(cell)]])


def q_values(world: World, h: int, discount: float, sweeps: int = 5000) -> dict:
    value = {c: 0.0 for c in _cells(world)}
    q: dict = {}
    for _ in range(sweeps):
        q = {}
        for c in _cells(world):
            if ends_for(world, h, c):
                continue
            for sym in MOVES:
                nxt = _step(world, c, sym)
                if nxt is None:
                    continue
                cont = 0.0 if ends_for(world, h, nxt) else value[nxt]
                q[(c, sym)] = _reward(world, h, nxt) + discount * cont
        new = dict(value)
        for c in _cells(world):
            opts = [v for (cc, _s), v in q.items() if cc == c]
            if opts and not ends_for(world, h, c):
                new[c] = max(opts)
        if max(abs(new[c] - value[c]) for c in value) < 1e-13:
            value = new
            break
        value = new
    return q


def policy(world: World, h: int, temperature: float, discount: float) -> dict:
    q = q_values(world, h, discount)
    out = {}
    for c in _cells(world):
        opts = {s: v for (cc, s), v in q.items() if cc == c}
        if not opts:
            continue
        top = max(opts.values())
        norm = sum(math.exp((v - top) / temperature) for v in opts.values())
        for s, v in opts.items():
            out[(c, s)] = math.exp((v - top) / temperature) / norm
    return out


def enumerate_all(world: World, temperature: float, l_max: int, p_min: float, discount: float,
                  include_cutoff: bool = False) -> dict[str, list[float]]:
    """actions string -> [P_doing(j | R_h) for each h], for every kept trajectory (Algorithm 1 line 6)."""
    pols = [policy(world, h, temperature, discount) for h in range(world.n_hypotheses)]
    start = world.cell(world.start)
    kept: dict[str, list[float]] = {}
    for length in range(1, l_max + 1):
        for seq in product(MOVES, repeat=length):
            cell = start
            probs = [1.0] * world.n_hypotheses
            ok = True
            for i, sym in enumerate(seq):
                nxt = _step(world, cell, sym)
                if nxt is None or _absorbing(world, cell):
                    ok = False
                    break
                probs = [p * pol[(cell, sym)] for p, pol in zip(probs, pols, strict=True)]
                cell = nxt
                if _absorbing(world, cell) and i != length - 1:
                    ok = False
                    break
            if not ok:
                continue
            complete = _absorbing(world, cell)
            if not complete and not (include_cutoff and length == l_max):
                continue
            if max(probs) > p_min:
                kept["".join(seq)] = probs
    return kept


def observing(probs: list[float]) -> list[float]:
    total = sum(probs)
    return [p / total for p in probs]


def final_cell(world: World, actions: str) -> tuple[int, int]:
    cell = world.cell(world.start)
    for sym in actions:
        cell = _step(world, cell, sym)
    return cell


def demonstrable(world: World, actions: str, h: int) -> bool:
    """Can h's demonstrator produce this kept trajectory: it ends in a cell that ends h's episode, or is cut off."""
    cell = final_cell(world, actions)
    return ends_for(world, h, cell) or not _absorbing(world, cell)


def showing(kept: dict[str, list[float]], h: int, alpha: float, world: World | None = None) -> dict[str, float]:
    """Eq. 5 over the trajectories h's teacher can demonstrate (all of them without a world)."""
    scores = {j: observing(p)[h] ** alpha if world is None or demonstrable(world, j, h) else 0.0
              for j, p in kept.items()}
    total = sum(scores.values())
    return {j: s / total for j, s in scores.items()}
