"""Drawing gridworlds and demonstrations with matplotlib (Agg): tiles, smooth jittered paths, markers.

The only package module (with plotting.figures) that imports matplotlib; the CLI imports it lazily.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.patheffects as path_effects
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Rectangle

from pedirl_ros.core.world import World

OUTLINE = [path_effects.withStroke(linewidth=2.5, foreground="black")]


def draw_world(
    ax: Axes,
    world: World,
    *,
    hypothesis: int | None = None,
    shade: np.ndarray | None = None,
    shade_max: float = 1.0,
    show_labels: bool = True,
    show_start: bool = True,
) -> None:
    """Tiles in their feature colours, goal labels and the start.

    hypothesis: mark the cells that are dangerous (reward < 0) under it with a dark cross.
    shade: float[n_features], darken each tile by shade[feature] / shade_max (for learned penalties).
    """
    ax.set_xlim(-0.5, world.width - 0.5)
    ax.set_ylim(-0.5, world.height - 0.5)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for side in ax.spines.values():
        side.set_visible(False)
    free = {world.cell(s) for s in range(world.n_states)}
    for x in range(world.width):
        for y in range(world.height):
            if (x, y) not in free:
                ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, facecolor="#4a4a4a", edgecolor="white", lw=1.5))
    for s in range(world.n_states):
        x, y = world.cell(s)
        f = int(world.state_feature[s])
        ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, facecolor=world.feature_colors[f], edgecolor="white",
                               lw=1.5, zorder=1))
        if shade is not None and not world.absorbing[s]:
            level = float(np.clip(shade[f] / shade_max, 0.0, 1.0))
            if level > 0:
                ax.add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, facecolor="black", alpha=0.75 * level, lw=0,
                                       zorder=1.5))
        if hypothesis is not None and world.reward[hypothesis, s] < 0:
            ax.plot([x - 0.22, x + 0.22], [y - 0.22, y + 0.22], color="#3a0d0d", lw=2.2, alpha=0.8, zorder=2)
            ax.plot([x - 0.22, x + 0.22], [y + 0.22, y - 0.22], color="#3a0d0d", lw=2.2, alpha=0.8, zorder=2)
        label = world.labels.get((x, y))
        if show_labels and label and world.absorbing[s]:
            ax.text(x, y, label, ha="center", va="center", fontsize=15, fontweight="bold", color="white",
                    path_effects=OUTLINE, zorder=6)
    if show_start:
        sx, sy = world.cell(world.start)
        ax.add_patch(Rectangle((sx - 0.5, sy - 0.5), 1, 1, fill=False, edgecolor="black", lw=2.2, zorder=2.5))


def catmull_rom(points: np.ndarray, samples: int = 14) -> np.ndarray:
    """A smooth curve through every point (uniform Catmull-Rom spline): float[n_curve, 2]."""
    if len(points) < 3:
        t = np.linspace(0, 1, samples)[:, None]
        return points[0] + t * (points[-1] - points[0]) if len(points) == 2 else points
    padded = np.vstack([2 * points[0] - points[1], points, 2 * points[-1] - points[-2]])
    t = np.linspace(0, 1, samples, endpoint=False)[:, None]
    pieces = []
    for i in range(1, len(padded) - 2):
        p0, p1, p2, p3 = padded[i - 1], padded[i], padded[i + 1], padded[i + 2]
        pieces.append(0.5 * (2 * p1 + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                             + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3))
    pieces.append(points[-1:])
    return np.vstack(pieces)


def path_points(
    world: World, states: Sequence[int], rng: np.random.Generator, *, offset: float = 0.12, wobble: float = 0.06
) -> np.ndarray:
    """Cell centres of a path, float[n, 2], shifted by one seeded offset per path (so overlapping paths
    separate) and a small seeded wobble per visit. A reversal (a -> b -> a) comes back on a parallel lane
    and a later revisit of a cell is pushed aside, so that loops show as loops rather than retraced lines."""
    pts = np.array([world.cell(int(s)) for s in states], dtype=float)
    out = pts + rng.uniform(-offset, offset, size=2) + rng.uniform(-wobble, wobble, size=pts.shape)
    out[0] = pts[0] + 0.5 * (out[0] - pts[0])
    side = 1.0 if rng.random() < 0.5 else -1.0
    centre = np.array([(world.width - 1) / 2, (world.height - 1) / 2])
    seen: dict[tuple[float, float], int] = {}
    for i, p in enumerate(pts):
        key = (float(p[0]), float(p[1]))
        k = seen.get(key, 0)
        seen[key] = k + 1
        if k == 0 or i == 0:
            continue
        # the k-th return to a cell: a lane k * 0.15 to the side of the move, towards the grid's inside
        d = pts[i] - pts[i - 1]
        perp = np.array([-d[1], d[0]])
        towards = float(perp @ (centre - p))
        sign = np.sign(towards) if abs(towards) > 1e-9 else side
        out[i] += sign * min(0.15 * k, 0.36) * perp
    return np.clip(out, [-0.4, -0.4], [world.width - 0.6, world.height - 0.6])


def draw_path(
    ax: Axes,
    world: World,
    states: Sequence[int],
    *,
    color: str,
    rng: np.random.Generator,
    lw: float = 2.6,
    alpha: float = 0.95,
    linestyle: str = "-",
    label: str | None = None,
    zorder: float = 4,
) -> None:
    """A demonstration as a smooth curve through the (jittered) cell centres, a dot at its start and an
    arrowhead on its last move."""
    pts = path_points(world, states, rng)
    curve = catmull_rom(pts)
    ax.plot(curve[:, 0], curve[:, 1], color=color, lw=lw, alpha=alpha, linestyle=linestyle, label=label,
            solid_capstyle="round", zorder=zorder, path_effects=[path_effects.withStroke(linewidth=lw + 1.6,
                                                                                         foreground="white")])
    ax.plot(pts[0, 0], pts[0, 1], "o", color=color, ms=6, mec="white", mew=1.2, zorder=zorder + 0.1)
    if len(curve) >= 3:
        tail = curve[max(0, len(curve) - 5)]
        ax.annotate("", xy=curve[-1], xytext=tail, zorder=zorder + 0.2,
                    arrowprops={"arrowstyle": "-|>", "color": color, "lw": lw, "mutation_scale": 16,
                                "shrinkA": 0, "shrinkB": 0})


def cell_text(ax: Axes, world: World, cell: tuple[int, int], text: str, *, color: str = "#ffd21f",
              dx: float = 0.0, dy: float = 0.0, size: float = 13) -> None:
    """A bold outlined number or note in a cell (e.g. the penultimate-cell counts of Figure 1)."""
    ax.text(cell[0] + dx, cell[1] + dy, text, ha="center", va="center", fontsize=size, fontweight="bold",
            color=color, path_effects=OUTLINE, zorder=7)
