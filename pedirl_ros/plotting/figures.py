"""Figures 1 and 2 of the paper, drawn from `pedirl reproduce`'s results (Agg backend, PNG)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D

from pedirl_ros.core.measures import mean_se
from pedirl_ros.core.textfile import save_figure
from pedirl_ros.plotting.gridworld import cell_text, draw_path, draw_world

SHOW_COLORS = ("#c2185b", "#7b1fa2")  # showing rank 1, rank 2
DO_COLORS = ("#263238", "#78909c")  # doing rank 1, rank 2


def _caption(fig: plt.Figure, text: str, y: float = 0.01, width: int = 170) -> None:
    fig.text(0.5, y, "\n".join(textwrap.wrap(text, width)), ha="center", va="bottom", fontsize=10.5,
             color="#222222")


def figure1(results, path: Path, *, seed: int = 0) -> Path:
    """Figure 1, one row per goal reading: per goal the two most probable showing paths and the most probable
    doing path (all ending in that goal), penultimate cell counts (showing in yellow, doing in grey), and a
    looping showing path chosen by the paper's mechanism, with each step's signal."""
    results = list(results) if isinstance(results, (list, tuple)) else [results]
    first = results[0]
    order_names = [name for name in ("&", "%", "#") if name in first.world.hypotheses]
    order_names += [name for name in first.world.hypotheses if name not in order_names]
    n = len(order_names) + 1
    fig, axes = plt.subplots(len(results), n, figsize=(4.3 * n, 5.9 * len(results)), squeeze=False)
    rng = np.random.default_rng(seed)
    letters = "abcdefgh"
    for row, result in zip(axes, results, strict=True):
        world = result.world
        goals = {g.hypothesis: g for g in result.goals}
        for i, name in enumerate(order_names):
            ax, g = row[i], goals[name]
            draw_world(ax, world)
            for r, color in zip(g.doing, DO_COLORS, strict=False):
                draw_path(ax, world, r.states, color=color, rng=rng, linestyle=(0, (4, 2)), lw=2.2, zorder=3)
            for r, color in zip(g.showing, SHOW_COLORS, strict=False):
                draw_path(ax, world, r.states, color=color, rng=rng)
            for cell, count in g.penultimate_showing.items():
                cell_text(ax, world, cell, str(count), dy=0.18)
            for cell, count in g.penultimate_doing.items():
                cell_text(ax, world, cell, f"({count})", color="#d9d9d9", dy=-0.24, size=10)
            ax.set_title(f"({letters[i]}) goal {g.hypothesis}  [goals: {result.reading}]", fontsize=13,
                         fontweight="bold")
            handles = [Line2D([], [], color=c, lw=2.6, label=f"show #{r.rank}  {r.actions}  p={r.p:.3f}")
                       for r, c in zip(g.showing, SHOW_COLORS, strict=False)]
            handles += [Line2D([], [], color=c, lw=2.2, ls=(0, (4, 2)),
                               label=f"do #{r.rank}  {r.actions}  p={r.p:.3f}")
                        for r, c in zip(g.doing, DO_COLORS, strict=False)]
            e = result.effect
            if e is not None and e.hypothesis == g.hypothesis:
                handles.append(Line2D([], [], ls="", label=f"P({e.up_then_right})/P({e.right_then_up}): show "
                                      f"{e.ratio_showing:.3f}, do {e.ratio_doing:.3f}"))
                handles.append(Line2D([], [], ls="", label=f"show/do x{e.ratio_of_ratios:.2f}; showing "
                                      f"{'prefers' if e.ratio_showing > 1 else 'does not prefer'} "
                                      f"{e.up_then_right}"))
            ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.01), fontsize=9.5,
                      frameon=False)
        ax = row[len(order_names)]
        draw_world(ax, world)
        if result.loop is not None:
            lp = result.loop
            draw_path(ax, world, lp.ranked.states, color=SHOW_COLORS[0], rng=rng)
            i, k = lp.loop
            steps = " ".join(f"{a}{v:+.2f}" for a, v in zip(lp.ranked.actions, lp.signals, strict=True))
            labels = [f"show #{lp.ranked.rank}  {lp.ranked.actions}  (l_max {result.loop_l_max})",
                      f"loop: steps {i}-{k - 1} return to {world.cell(lp.ranked.states[k])}",
                      "signal per step (nats):", *textwrap.wrap(steps, 40)]
            ax.legend(handles=[Line2D([], [], color=SHOW_COLORS[0], lw=2.6, label=labels[0])] +
                      [Line2D([], [], ls="", label=t) for t in labels[1:]],
                      loc="upper center", bbox_to_anchor=(0.5, -0.01), fontsize=9.5, frameon=False)
        ax.set_title(f"({letters[len(order_names)]}) looping, goal {result.loop_hypothesis}  "
                     f"[goals: {result.reading}]", fontsize=13, fontweight="bold")
    p = first.params
    _caption(fig, f"Figure 1 (model, world {first.world.name}; no human data). Top row: every goal is absorbing "
             "under every hypothesis; bottom row: under each hypothesis only its own goal is (the other goals are "
             "ordinary cells to that doer). Solid: the two most probable showing trajectories that end in the "
             f"goal (lambda={p.temperature:g}, alpha={p.alpha:g}, p_min={p.p_min:g}, l_max={p.l_max}); dashed: "
             f"the most probable doing one. Yellow numbers: penultimate cells of {first.n_samples} sampled showing "
             "demonstrations per goal that end in it (grey, in parentheses: doing). Last panel: the most probable "
             f"showing trajectory at l_max={first.loop_l_max} that returns to a state, through steps that signal "
             "no other goal (signal >= 0), to take a step of positive signal at least that of the loop's steps; "
             "signal = log P_doing(a|s, goal) - log mean over goals. Seed "
             f"{first.seed}; paths are jittered so that overlapping ones separate.", width=190)
    fig.subplots_adjust(left=0.02, right=0.98, top=0.95, bottom=0.2, wspace=0.12, hspace=0.55)
    save_figure(fig, path, dpi=100)
    plt.close(fig)
    return Path(path)


def figure2(result, path: Path, *, seed: int = 0) -> Path:
    """Figure 2: (a) per reward code the true reward, the model's doing and showing demonstrations, the mean
    MLIRL reward learned from each; (b) mean distance between learned and true colored-tile weights."""
    world = result.world
    codes = result.codes
    n = len(codes)
    bound = result.mlirl.weight_bound
    fig = plt.figure(figsize=(2.35 * n + 5.5, 14.2))
    grid = fig.add_gridspec(5, n + 2, width_ratios=[1] * n + [0.25, 2.1], left=0.06, right=0.985, top=0.93,
                            bottom=0.13, wspace=0.06, hspace=0.42)
    rng = np.random.default_rng(seed)
    row_names = ["true reward", "doing (model)", "showing (model)", "MLIRL from doing", "MLIRL from showing"]
    feature_index = {f: world.features.index(f) for f in ("orange", "purple", "cyan")}
    for c, code in enumerate(codes):
        h = world.hypothesis_index(code.hypothesis)
        for row in range(5):
            ax = fig.add_subplot(grid[row, c])
            if row == 0:
                draw_world(ax, world, hypothesis=h)
                ax.set_title(code.hypothesis, fontsize=16, fontweight="bold", family="monospace")
            elif row in (1, 2):
                mode = "doing" if row == 1 else "showing"
                colors = DO_COLORS if mode == "doing" else SHOW_COLORS
                draw_world(ax, world, hypothesis=h)
                for d, color in zip(code.of(mode), colors, strict=False):
                    draw_path(ax, world, d.ranked.states, color=color, rng=rng, lw=2.2)
            else:
                mode = "doing" if row == 3 else "showing"
                w = result.mean_weights(code.hypothesis, mode)
                draw_world(ax, world, shade=-w, shade_max=bound)
                dist = np.mean([d.distance for d in code.of(mode)])
                ax.set_xlabel(" ".join(f"{f[0]}{w[i]:+.1f}" for f, i in feature_index.items()) + f"\nd={dist:.2f}",
                              fontsize=9.5, family="monospace")
            if c == 0:
                ax.set_ylabel(row_names[row], fontsize=12.5, fontweight="bold")
    fig.text(0.01, 0.955, "(a)", fontsize=16, fontweight="bold")

    # (b) mean distance, doing vs showing: human bars (when given) beside the model's
    ax = fig.add_subplot(grid[1:4, n + 1])
    bars = []  # (label, distances, color)
    human = result.human
    if human is not None:
        for cond, color in (("do", DO_COLORS[1]), ("show", SHOW_COLORS[1])):
            if cond in human.distances:
                bars.append((f"{cond.capitalize()}\n(human)", human.distances[cond], color))
    bars += [("Do\n(model)", result.distances("doing"), DO_COLORS[0]),
             ("Show\n(model)", result.distances("showing"), SHOW_COLORS[0])]
    top = max(float(np.max(b[1])) for b in bars) * 1.15
    ticks = []
    for i, (label, pts, color) in enumerate(bars):
        mean, se = mean_se(pts)
        ax.bar(i, mean, 0.6, color=color, alpha=0.85, yerr=np.nan_to_num(se), capsize=8, error_kw={"lw": 1.6})
        ax.scatter(i + rng.uniform(-0.18, 0.18, len(pts)), pts, s=14 if len(pts) > 50 else 22, color="white",
                   edgecolor=color, zorder=3, alpha=0.7 if len(pts) > 50 else 1.0)
        # the mean under its bar, where no dot can cover it
        ticks.append(f"{label}\nmean {mean:.2f}")
    ax.set_xticks(range(len(bars)), ticks, fontsize=11)
    ax.set_ylabel("distance |w_learned - w_true| (orange, purple, cyan)", fontsize=11)
    what = "human demonstrations (each alone)\nand the model's top-" if human is not None else "the model's top-"
    ax.set_title(f"(b) MLIRL on {what}{result.top_k}\ndemonstrations per code", fontsize=13, fontweight="bold")
    ax.spines[["top", "right"]].set_visible(False)
    ax.set_ylim(0, top)

    p, o = result.params, result.mlirl
    legend = [Line2D([], [], color=DO_COLORS[0], lw=2.2, label="doing #1"),
              Line2D([], [], color=DO_COLORS[1], lw=2.2, label="doing #2"),
              Line2D([], [], color=SHOW_COLORS[0], lw=2.2, label="showing #1"),
              Line2D([], [], color=SHOW_COLORS[1], lw=2.2, label="showing #2"),
              Line2D([], [], color="#3a0d0d", marker="x", ls="", ms=9, mew=2, label="dangerous tile (-2)")]
    fig.legend(handles=legend, loc="lower left", bbox_to_anchor=(0.06, 0.075), ncol=5, fontsize=11, frameon=False)
    goal = "fixed at the true +10" if not o.learn_goal else f"learned in [0, {o.weight_bound:g}]"
    if human is not None:
        counts = ", ".join(f"{len(v)} {c}" for c, v in human.distances.items())
        data = f"model and human; human bars: {counts} demonstrations from {Path(human.source).name}"
    else:
        data = "model only"
    _caption(fig, f"Figure 2 ({data}; world {world.name}). Columns: reward codes over (orange, purple, cyan), "
             "o = safe (0), x = dangerous (-2). Rows 2-3: the model's two most probable demonstrations "
             f"(lambda={p.temperature:g}, alpha={p.alpha:g}, p_min={p.p_min:g}, l_max={p.l_max}). Rows 4-5: mean "
             "reward MLIRL learns from each demonstration alone (darker = more negative weight; weights and mean "
             f"distance d below). MLIRL: temperature {o.temperature:g}, {o.backup} backup, goal weight {goal}, "
             f"non-goal weights in [-{o.weight_bound:g}, 0], {o.restarts} restarts. (b) mean and standard error "
             "of the distance over demonstrations (model: codes x ranks; human: every demonstration of the "
             "condition, MLIRL on each alone, same settings); dots are single demonstrations.", y=0.012, width=190)
    save_figure(fig, path, dpi=100)
    plt.close(fig)
    return Path(path)


def figure3(result, path: Path, *, title: str = "") -> Path:
    """Figure 3: normalised median fit of the doing and showing models per condition (from `pedirl fit`),
    with each hypothesis's value as a dot."""
    by = result.by_condition()
    conditions = list(by)
    fig, ax = plt.subplots(figsize=(3.2 + 2.0 * len(conditions), 5.4))
    width = 0.38
    rng = np.random.default_rng(0)
    for k, (model, color) in enumerate((("doing", DO_COLORS[0]), ("showing", SHOW_COLORS[0]))):
        for i, cond in enumerate(conditions):
            x = i + (k - 0.5) * width
            value = by[cond][k]
            ax.bar(x, value, width * 0.92, color=color, alpha=0.85, label=f"{model} model" if i == 0 else None)
            pts = [g.normalized[k] for g in result.groups if g.condition == cond and not np.isnan(g.normalized[k])]
            ax.scatter(x + rng.uniform(-0.08, 0.08, len(pts)), pts, s=16, color="white", edgecolor=color, zorder=3)
            ax.text(x, 1.05, f"{value:.2f}", ha="center", va="center", fontsize=11, fontweight="bold", color=color)
    ax.set_xticks(range(len(conditions)), conditions, fontsize=12)
    ax.set_ylim(0, 1.1)
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.set_ylabel("normalised median fit", fontsize=11)
    ax.spines[["top", "right"]].set_visible(False)
    ax.legend(frameon=False, loc="upper center", ncol=2, bbox_to_anchor=(0.5, 1.14))
    g = result.grid
    ax.set_title(title or "model fits per condition", fontsize=11, pad=28)

    def span(values: tuple) -> str:
        return ",".join(f"{v:g}" for v in values)

    from pedirl_ros.core.fitting import DOING_LAMBDA_RANGE

    edges = sum(len(grp.edges) for grp in result.groups)
    fig.text(0.5, 0.01, "\n".join(textwrap.wrap(
        f"Best median likelihood of each model over the sum of both, per hypothesis (dots), mean per condition "
        f"(bars). Doing: lambda optimised per group in [{DOING_LAMBDA_RANGE[0]:g}, {DOING_LAMBDA_RANGE[1]:g}]. "
        f"Showing: lambda {span(g.temperatures)}; l_max {span(g.l_maxes)}; p_min {span(g.p_mins)}; alpha "
        f"{span(g.alphas)}; epsilon {result.epsilon:g}. Best fits at an edge of the search with the likelihood "
        f"still changing: {edges}.", 78)), ha="center", va="bottom", fontsize=8)
    fig.subplots_adjust(bottom=0.3, top=0.84)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)
