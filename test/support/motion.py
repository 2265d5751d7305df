"""Discrete cell paths rendered as a robot's continuous motion (for the observation pipeline's tests).

`render(path, ...)` walks the polyline through the cell centres at a constant spacing between two
positions, rounds each 90-degree corner with a quarter circle of the given radius (U-turns and straight
moves go through the centre), dwells a few positions at both ends, adds noise bounded per axis, drops
messages (never more than `max_run` in a row) and places the result with a GridFrame.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from pedirl_ros.core.errors import WorldError
from pedirl_ros.core.world import GridFrame, World, world_from_dict


def polyline(cells: list[tuple[int, int]], radius: float) -> list[tuple[float, float]]:
    """Dense points (grid units) along the path through the centres, corners rounded by `radius`."""
    centres = [(cx + 0.5, cy + 0.5) for cx, cy in cells]
    points: list[tuple[float, float]] = [centres[0]]
    for k in range(1, len(centres) - 1):
        a, b, c = np.array(centres[k - 1]), np.array(centres[k]), np.array(centres[k + 1])
        d1, d2 = b - a, c - b
        if radius > 0 and abs(float(np.dot(d1, d2))) < 1e-9:  # a 90-degree corner
            p1 = b - d1 * radius
            centre = p1 + d2 * radius
            for t in np.linspace(0.0, 1.0, 9):
                ang = t * math.pi / 2
                point = centre - d2 * radius * math.cos(ang) + d1 * radius * math.sin(ang)
                points.append((float(point[0]), float(point[1])))
        else:
            points.append((float(b[0]), float(b[1])))
    points.append(centres[-1])
    return points


def resample(points: list[tuple[float, float]], spacing: float) -> list[tuple[float, float]]:
    """Positions every `spacing` (grid units) of arc length along the points."""
    out = [points[0]]
    carried = 0.0
    for (x0, y0), (x1, y1) in itertools.pairwise(points):
        seg = math.hypot(x1 - x0, y1 - y0)
        s = spacing - carried
        while s <= seg:
            t = s / seg
            out.append((x0 + t * (x1 - x0), y0 + t * (y1 - y0)))
            s += spacing
        carried = seg - (s - spacing)
    out.append(points[-1])
    return out


def render(cells: list[tuple[int, int]], placement: GridFrame, *, spacing: float, radius: float, noise: float,
           drop: float, rng: np.random.Generator, dwell: int = 5, max_run: int = 2,
           rate: float = 30.0) -> list[tuple[float, float, int]]:
    """(x, y, stamp_ns) in the placement's frame; noise <= `noise` cells per axis (clipped Gaussian)."""
    grid = resample(polyline(cells, radius), spacing)
    grid = [grid[0]] * dwell + grid + [grid[-1]] * dwell
    out = []
    run = 0
    period_ns = int(1e9 / rate)
    for i, (u, v) in enumerate(grid):
        if rng.random() < drop and run < max_run and 0 < i < len(grid) - 1:
            run += 1
            continue
        run = 0
        nu, nv = np.clip(rng.normal(0.0, noise / 2, 2), -noise, noise) if noise > 0 else (0.0, 0.0)
        x, y = placement.grid_to_point(u + float(nu), v + float(nv))
        out.append((x, y, 1_000_000_000 + i * period_ns))
    return out


def random_world(rng: np.random.Generator, width: int, height: int, wall_fraction: float) -> World:
    """A world with random walls, one absorbing goal and the start at a free corner-most cell."""
    while True:
        walls = rng.random((height, width)) < wall_fraction
        free = [(x, y) for y in range(height) for x in range(width) if not walls[y, x]]
        if len(free) >= 3:
            try:
                return _world(walls, free, rng, width, height)
            except WorldError:  # the goal cannot be reached: draw again
                continue


def _world(walls: np.ndarray, free: list[tuple[int, int]], rng: np.random.Generator, width: int,
           height: int) -> World:
    start = free[0]
    goal = free[int(rng.integers(1, len(free)))]
    rows = []
    for y in reversed(range(height)):
        row = []
        for x in range(width):
            row.append("#" if walls[y, x] else "g" if (x, y) == goal else "a" if (x + y) % 2 else ".")
        rows.append(" ".join(row))
    return world_from_dict({
        "name": "random",
        "grid": "\n".join(rows),
        "legend": {".": {"feature": "white"}, "a": {"feature": "red"}, "#": {"wall": True},
                   "g": {"feature": "goal", "absorbing": True}},
        "start": list(start),
        "rewards": {"goal": 5},
        "hypotheses": {"plain": {}, "red_bad": {"red": -2}},
    }, source="random")


def random_walk(world: World, rng: np.random.Generator, n_steps: int) -> list[tuple[int, int]]:
    """A 4-connected walk from the world's start; stops early on entering an absorbing cell."""
    cell = world.cell(world.start)
    path = [cell]
    for _ in range(n_steps):
        moves = [(cell[0] + dx, cell[1] + dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))]
        moves = [m for m in moves if world.has_cell(m)]
        if not moves:
            break
        cell = moves[int(rng.integers(len(moves)))]
        path.append(cell)
        if world.absorbing[world.state(cell)]:
            break
    return path
