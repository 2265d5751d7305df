"""`pedirl plan` as one call: the chosen planner's most probable (or sampled) demonstrations of one reward,
as the JSON-ready report docs/cli.md documents (every field)."""

from __future__ import annotations

from dataclasses import asdict
from typing import TYPE_CHECKING

import numpy as np

from pedirl_ros.core.model import TrajectoryModel
from pedirl_ros.core.params import BeliefParams, ModelParams
from pedirl_ros.core.planner_choice import build_planner
from pedirl_ros.core.world import World

if TYPE_CHECKING:  # imported by build_planner only when it is chosen (start-up)
    from pedirl_ros.core.belief_planner import BeliefPlanner


def plan_report(world: World, reward: str, mode: str, params: ModelParams, *, planner: str, belief: BeliefParams,
                top: int = 5, sample: int = 0, seed: int = 0) -> dict:
    """The plan of `reward` under `mode` (docs/cli.md): the `top` most probable demonstrations, or `sample`
    seeded draws. planner: auto | exact | belief (core.planner_choice); belief: the belief planner's
    parameters. `params.l_max` reports the l_max used: the belief planner's (None when chosen from the gain)
    when it planned."""
    h = world.hypothesis_index(reward)
    choice, built = build_planner(world, params, planner, belief)
    # numpy.random only for sampling: importing it costs start-up the top demonstrations do not need
    rng = np.random.default_rng(seed) if sample > 0 else None
    if isinstance(built, TrajectoryModel):
        rows, n_trajectories, l_max = _exact_rows(built, world, h, mode, top, sample, rng), \
            built.trajectories.n_trajectories, params.l_max
    else:
        rows, n_trajectories, l_max = _belief_rows(built, world, h, mode, sample, rng), None, belief.l_max
    return {
        "world": world.name,
        "reward": reward,
        "mode": mode,
        "planner": choice.planner,
        "planner_reason": choice.reason,
        "params": {"lambda": params.temperature}
        | {k: v for k, v in asdict(params).items() if k not in ("temperature", "prior", "max_model_mb")}
        | {"l_max": l_max},
        "discount": world.discount if params.discount is None else params.discount,
        "n_trajectories": n_trajectories,
        "trajectories": rows,
    }


def _exact_rows(model: TrajectoryModel, world: World, h: int, mode: str, top: int, sample: int,
                rng: np.random.Generator | None) -> list[dict]:
    ts = model.trajectories
    chosen = model.sample(h, mode, rng, n=sample) if sample > 0 else model.top(h, mode, top)
    log_p = model.log_distribution(mode)
    rows = []
    for rank, j in enumerate(chosen, start=1):
        j = int(j)
        rows.append({
            "rank": rank,
            "index": j,
            "actions": ts.actions(j),
            "cells": [list(world.cell(s)) for s in ts.states(j)],
            "length": int(ts.lengths[j]),
            "complete": bool(ts.complete[j]),
            "p": float(np.exp(log_p[h, j])),
            "p_showing": float(np.exp(model.log_p_showing[h, j])),
            "p_doing_set": float(np.exp(model.log_distribution("doing")[h, j])),
            "p_doing_product": float(np.exp(model.log_p_doing[h, j])),
            "posterior_true": float(np.exp(model.log_p_observing[h, j])),
        })
    return rows


def _belief_rows(planner: BeliefPlanner, world: World, h: int, mode: str, sample: int,
                 rng: np.random.Generator | None) -> list[dict]:
    """One demonstration (the best), or `sample` seeded draws; probabilities over a kept set do not exist
    here, so `p`, `p_showing` and `p_doing_set` are null."""
    demos = ([planner.plan(h, mode, "sample", rng) for _ in range(sample)] if sample > 0
             else [planner.plan(h, mode, "best")])
    rows = []
    for rank, demo in enumerate(demos, start=1):
        steps = planner.log_pi[h, demo.states[:-1], demo.actions]
        rows.append({
            "rank": rank, "index": None, "actions": demo.action_string,
            "cells": [list(world.cell(int(s))) for s in demo.states], "length": len(demo.actions),
            "complete": demo.complete, "p": None, "p_showing": None, "p_doing_set": None,
            "p_doing_product": float(np.exp(np.sum(steps))),
            "posterior_true": float(np.exp(demo.log_posterior[-1, h])),
        })
    return rows
