"""The Experiment 1 layout sweep quoted in config/worlds/exp1.yaml (an analysis, not a timing benchmark).

The paper does not publish Figure 1's grid. This script builds every layout of at most 5 x 5 that fits
Section 3's description (geometry only, no model output):
- the start S on the bottom row; # in the lower-right corner;
- & up and to the right of S, left of #'s column, so that up-then-right (^..^>..>, entering & from the left)
  and right-then-up (>..>^..^, entering from below, moving first along #'s row) both exist, within
  Figure 1's l_max = 4 actions (the model's trajectories there are at most 4 long);
- % left of S, not on the top row (so that it can be entered from above, Section 3.2's "showing" entrance);
and, under both goal readings, prints the showing ratio P(up-then-right)/P(right-then-up) for & (the paper's
claim), doing's, and how many layouts have showing > 1, at Figure 1's parameters.

    .venv/bin/python benchmarks/exp1_layouts.py
"""

from __future__ import annotations

import sys

import numpy as np

from pedirl_ros.analysis.reproduce import EXP1_PARAMS, up_right_effect
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.model import build_model
from pedirl_ros.core.world import GOAL_READINGS, load_world, with_goal_reading, world_from_dict


def layouts(max_w: int = 5, max_h: int = 5, pct_on_start_row: bool = False):
    base = load_world("exp1")
    legend = {".": {"feature": "white"}, "S": {"feature": "white", "label": "S"},
              "%": {"feature": "goal_pct", "absorbing": True, "label": "%"},
              "#": {"feature": "goal_hash", "absorbing": True, "label": "#"},
              "&": {"feature": "goal_amp", "absorbing": True, "label": "&"}}
    for w in range(4, max_w + 1):
        for h in range(2, max_h + 1):
            for xs in range(1, w - 2):
                for xa in range(xs + 1, w - 1):
                    for ya in range(1, min(h, 1 + EXP1_PARAMS.l_max - (xa - xs))):
                        for xp in range(0, xs):
                            for yp in range(0, 1 if pct_on_start_row else h - 1):
                                rows = [["."] * w for _ in range(h)]
                                for (x, y), sym in (((xs, 0), "S"), ((w - 1, 0), "#"), ((xa, ya), "&"),
                                                    ((xp, yp), "%")):
                                    if rows[h - 1 - y][x] != ".":
                                        break
                                    rows[h - 1 - y][x] = sym
                                else:
                                    grid = "\n".join(" ".join(r) for r in rows)
                                    yield grid, world_from_dict({
                                        "name": "layout", "grid": grid, "legend": legend, "start": [xs, 0],
                                        "rewards": {"white": 0, "goal_pct": 0, "goal_hash": 0, "goal_amp": 0},
                                        "hypotheses": {"%": {"goal_pct": 10}, "#": {"goal_hash": 10},
                                                       "&": {"goal_amp": 10}},
                                        "discount": base.discount})


def sweep(pct_on_start_row: bool) -> None:
    shipped = load_world("exp1")
    results: dict[str, list[tuple[float, float]]] = {r: [] for r in GOAL_READINGS}
    shipped_index = None
    skipped = 0
    for _grid, world in layouts(pct_on_start_row=pct_on_start_row):
        try:
            effects = [up_right_effect(wr, build_model(wr, EXP1_PARAMS), "&")
                       for wr in (with_goal_reading(world, r) for r in GOAL_READINGS)]
        except ModelError:  # a goal farther than l_max from the start under the "own" reading
            skipped += 1
            continue
        for reading, e in zip(GOAL_READINGS, effects, strict=True):
            results[reading].append((e.ratio_showing, e.ratio_doing))
        if np.array_equal(world.state_cells, shipped.state_cells) and world.labels == {
                c: v for c, v in shipped.labels.items()}:
            shipped_index = len(results["all"]) - 1
    n = len(results["all"])
    where = "on the start's row" if pct_on_start_row else "anywhere left of S, not on the top row"
    print(f"\n% {where}: {n} layouts of at most 5x5 ({skipped} more with a goal beyond l_max left out); "
          f"lambda={EXP1_PARAMS.temperature:g}, alpha={EXP1_PARAMS.alpha:g}, p_min={EXP1_PARAMS.p_min:g}, "
          f"l_max={EXP1_PARAMS.l_max}")
    print("goal reading  showing ratio > 1  min showing  median showing  max showing  median doing"
          "  median show/do  shipped layout (show, do)")
    for reading, rows in results.items():
        show = np.array([r[0] for r in rows])
        do = np.array([r[1] for r in rows])
        at = "" if shipped_index is None else f"({show[shipped_index]:.4f}, {do[shipped_index]:.4f})"
        print(f"{reading:12}  {int((show > 1).sum()):>8} of {n:<5}  {show.min():11.4f}  {np.median(show):14.4f}  "
              f"{show.max():11.4f}  {np.median(do):12.4f}  {np.median(show / do):14.3f}  {at}")


def main() -> int:
    sweep(pct_on_start_row=False)
    sweep(pct_on_start_row=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
