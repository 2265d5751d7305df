"""The learners figure: human accuracy beside each observer model's predicted accuracy, per
demonstrator condition x learner condition (from analysis.learners.accuracy_table)."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from pedirl_ros.core.textfile import save_figure

BAR_COLORS = {"human": "#37474f", "literal": "#78909c", "pragmatic": "#c2185b"}


def learners_figure(
    cells: Sequence, models: Sequence[str], path: Path, *, caption: str, chance: float = 0.5, title: str = ""
) -> Path:
    """Grouped bars with +-1 SE: one group per (demonstrator, learner) cell, bars human then each model.

    cells: analysis.learners.Cell of one question kind.
    """
    series = ["human", *models]
    fig, ax = plt.subplots(figsize=(2.0 + 2.3 * len(cells), 5.6))
    width = 0.8 / len(series)
    for k, name in enumerate(series):
        xs = np.arange(len(cells)) + (k - (len(series) - 1) / 2) * width
        means = [c.human[0] if name == "human" else c.model[name][0] for c in cells]
        ses = [c.human[1] if name == "human" else c.model[name][1] for c in cells]
        label = "people" if name == "human" else f"{name} observer"
        ax.bar(xs, means, width * 0.92, yerr=np.nan_to_num(ses), capsize=3, color=BAR_COLORS.get(name, "#999999"),
               label=label, error_kw={"elinewidth": 1.1, "ecolor": "#222222"})
        for x, m, se in zip(xs, means, np.nan_to_num(ses), strict=True):
            ax.text(x, m + se + 0.015, f"{m:.2f}", ha="center", va="bottom", fontsize=9)
    ax.axhline(chance, color="#999999", lw=1, ls=(0, (3, 3)), label="chance", zorder=0)
    ax.set_xticks(range(len(cells)), [f"demonstrator {c.teacher}\nlearner told {c.learner}\n({c.n_learners} learners)"
                                      for c in cells], fontsize=10)
    ax.set_xlim(-0.55, len(cells) - 0.45)
    ax.set_ylim(0, 1.08)
    ax.set_ylabel("proportion correct (people) / predicted P(correct) (models)", fontsize=10)
    ax.spines[["top", "right"]].set_visible(False)
    ax.legend(frameon=False, loc="upper center", ncol=len(series) + 1, bbox_to_anchor=(0.5, 1.1))
    ax.set_title(title or "What learners infer from a demonstration", fontsize=12, pad=30)
    fig.text(0.5, 0.01, "\n".join(textwrap.wrap(caption, 110)), ha="center", va="bottom", fontsize=8.5)
    fig.subplots_adjust(bottom=0.34, top=0.85, left=0.1, right=0.98)
    try:
        save_figure(fig, path, dpi=110)
    finally:
        plt.close(fig)
    return Path(path)
