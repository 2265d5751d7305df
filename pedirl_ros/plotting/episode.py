"""One figure per analysed episode: the grid with the path, and the posterior over time under it."""

from __future__ import annotations

import itertools
import os

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator

from pedirl_ros.analysis.replay import EpisodeResult
from pedirl_ros.bag.episodes import Episode
from pedirl_ros.core.textfile import save_figure
from pedirl_ros.core.world import World

WALL_COLOR = "#404040"
TRUE_COLOR = "#d62728"


def draw_grid(ax, world: World, states: np.ndarray) -> None:
    """Tiles in their feature colours (walls dark), labels, the start, and the path through cell centres."""
    free = {world.cell(s): s for s in range(world.n_states)}
    for y in range(world.height):
        for x in range(world.width):
            s = free.get((x, y))
            color = WALL_COLOR if s is None else world.feature_colors[world.state_feature[s]]
            ax.add_patch(Rectangle((x, y), 1, 1, facecolor=color, edgecolor="white", linewidth=1.5))
    for (x, y), text in world.labels.items():
        ax.text(x + 0.12, y + 0.86, text, ha="left", va="center", fontsize=12, fontweight="bold")
    sx, sy = world.cell(world.start)
    ax.text(sx + 0.5, sy + 0.1, "start", ha="center", va="center", fontsize=7, color="#333333")
    if len(states):
        cells = np.array([world.cell(int(s)) for s in states], dtype=float) + 0.5
        # Each segment is drawn on its own; a segment that retraces an earlier one (a loop, a step back)
        # is shifted sideways so that both stay visible.
        used: dict[frozenset, int] = {}
        for a, b in itertools.pairwise(cells):
            key = frozenset((tuple(a), tuple(b)))
            k = used.get(key, 0)
            used[key] = k + 1
            direction = b - a
            lo, hi = sorted((tuple(a), tuple(b)))
            edge = np.array(hi) - np.array(lo)  # the same side for both ways along an edge
            offset = 0.14 * k * np.array([edge[1], -edge[0]])
            p, q = a + offset, b + offset
            ax.plot([p[0], q[0]], [p[1], q[1]], "-", color="black", linewidth=2.2, zorder=3,
                    solid_capstyle="round")
            mid = (p + q) / 2
            ax.annotate("", xy=mid + direction * 0.14, xytext=mid - direction * 0.14,
                        arrowprops={"arrowstyle": "-|>", "color": "black", "lw": 1.5}, zorder=4)
        ax.plot(*cells[0], "o", color="white", markeredgecolor="black", markersize=9, zorder=5)
        ax.plot(*cells[-1], "s", color="black", markersize=7, zorder=5)
    ax.set_xlim(0, world.width)
    ax.set_ylim(0, world.height)
    ax.set_aspect("equal")
    ax.set_xticks(np.arange(world.width) + 0.5, [str(i) for i in range(world.width)], fontsize=7)
    ax.set_yticks(np.arange(world.height) + 0.5, [str(i) for i in range(world.height)], fontsize=7)
    ax.tick_params(length=0)
    for spine in ax.spines.values():
        spine.set_visible(False)


def plot_episode(world: World, episode: Episode, result: EpisodeResult, path: str | os.PathLike,
                 *, threshold: float = 0.8) -> None:
    """Write the PNG: grid and path on top, P(R | first t steps) of every hypothesis below, the true
    one highlighted; the recorded (online) beliefs are drawn as dots on the offline curves."""
    fig, (ax_grid, ax_post) = plt.subplots(
        2, 1, figsize=(6.4, 8.4), gridspec_kw={"height_ratios": [world.height / world.width * 1.1, 1.0]})
    draw_grid(ax_grid, world, result.states)
    mode = episode.mode or "?"
    truth = episode.hypothesis or "unknown"
    ident = episode.episode_id if episode.episode_id is not None else "?"
    ax_grid.set_title(f"{episode.condition or '/'} episode {ident} (#{episode.index} of the recording): "
                      f"{mode}, true reward {truth}" + ("" if episode.complete else "  [INCOMPLETE]"),
                      fontsize=10)

    post = result.posterior
    steps = np.arange(len(post))
    h_true = world.hypotheses.index(truth) if truth in world.hypotheses else None
    palette = [c for i, c in enumerate(plt.get_cmap("tab10").colors) if i != 3]  # no red: red is the truth
    others = [h for h in range(world.n_hypotheses) if h != h_true]
    for k, h in enumerate(others):
        ax_post.plot(steps, post[:, h], "-", color=palette[k % len(palette)], alpha=0.6, linewidth=1.2,
                     label=world.hypotheses[h])
    if h_true is not None:
        ax_post.plot(steps, post[:, h_true], "-", color=TRUE_COLOR, linewidth=3.0,
                     label=f"{truth} (true)", zorder=5)
    if len(result.recorded) and len(result.recorded_steps) == len(result.recorded):
        ok = result.recorded_steps >= 0
        rec_h = h_true if h_true is not None else int(np.argmax(post[-1]))
        ax_post.plot(result.recorded_steps[ok], result.recorded[ok, rec_h], "o", markersize=5,
                     markerfacecolor="white", markeredgecolor="black", zorder=6,
                     label="recorded belief (online)")
    ax_post.axhline(threshold, color="gray", linestyle=":", linewidth=1)
    if result.steps_to_threshold is not None:
        ax_post.axvline(result.steps_to_threshold, color=TRUE_COLOR, linestyle="--", linewidth=1, alpha=0.6)
    ax_post.set_xlim(0, max(len(post) - 1, 1))
    ax_post.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax_post.set_ylim(-0.02, 1.02)
    ax_post.set_xlabel("step t (actions observed)")
    ax_post.set_ylabel("P(R | first t steps)")
    reach = "never" if result.steps_to_threshold is None else f"from step {result.steps_to_threshold} on"
    ax_post.set_title(f"final P(R*) {result.final_p_true:.3f}, legibility {result.legibility:.3f}, "
                      f"P(R*) >= {threshold:g}: {reach}", fontsize=9)
    ax_post.legend(fontsize=7, ncol=5, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    ax_post.grid(alpha=0.25)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
