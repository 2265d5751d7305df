"""`planner: auto`: exact enumeration when it fits the budget, the belief-space planner otherwise.

The rule (docs/planners.md), decided before anything is enumerated:
1. `exact` or `belief` requested: that planner.
2. `auto`: the belief planner when no absorbing cell is within l_max actions of the start (the kept set
   would be empty: "no trajectory of at most l_max actions"), or when the bound of
   `core.limits.estimate_trajectory_set` on the kept set's memory (set plus model) exceeds the budget
   (`ModelParams.max_model_mb`, default `LIMITS.trajectory_bytes`); exact enumeration otherwise.
The choice carries its reason, for the log and the episode events.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.limits import LIMITS, TrajectoryEstimate, estimate_trajectory_set
from pedirl_ros.core.model import ModelParams
from pedirl_ros.core.params import DEFAULT_PLANNER as DEFAULT_PLANNER
from pedirl_ros.core.params import PLANNER_CHOICES as PLANNER_CHOICES
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.trajectories import best_completion
from pedirl_ros.core.world import World


@dataclass(frozen=True)
class PlannerChoice:
    """The planner that will serve a world and parameter set, and why.

    planner: "exact" or "belief"; requested: what was asked for ("auto", "exact", "belief");
    reason: one line for the log; estimate: the bound that decided (None when it was not needed);
    completion: float[n_hypotheses, l_max + 1, n_states], the best completions that bound was computed from
    (absorbing states 0), which build_planner hands on to the enumeration.
    """

    planner: str
    requested: str
    reason: str
    estimate: TrajectoryEstimate | None = None
    completion: np.ndarray | None = field(default=None, repr=False, compare=False)

    def event_fields(self) -> dict:
        """The fields an episode event carries: the planner used, what was asked, and why."""
        return {"planner": self.planner, "planner_requested": self.requested, "planner_reason": self.reason}


def choose_planner(world: World, params: ModelParams, requested: str = DEFAULT_PLANNER,
                   log_pi: np.ndarray | None = None) -> PlannerChoice:
    """The planner for `world` under `params` (module docstring). log_pi: float[n_hypotheses, n_states,
    n_actions], the doing policy if already computed (else value iteration runs here)."""
    if requested not in PLANNER_CHOICES:
        raise ModelError(f"planner: expected one of {', '.join(PLANNER_CHOICES)}, got {requested!r}")
    if requested != "auto":
        return PlannerChoice(requested, requested, f"{requested} requested")
    shortest = int(world.distance_to_absorbing()[world.start])
    if not params.include_cutoff and shortest > params.l_max:
        return PlannerChoice("belief", "auto", f"the shortest path to an absorbing cell ({shortest} actions) is "
                             f"longer than l_max={params.l_max}: exact enumeration would keep nothing")
    if log_pi is None:
        log_pi = doing_log_policy(value_iteration(world, discount=params.discount), params.temperature)
    completion = best_completion(world, log_pi, params.l_max, params.include_cutoff)  # [h, r, s]
    completion[:, :, world.absorbing] = 0.0
    estimate = estimate_trajectory_set(world.next_state, world.absorbing, world.start, log_pi, completion,
                                       l_max=params.l_max, p_min=params.p_min,
                                       include_cutoff=params.include_cutoff)
    budget = LIMITS.trajectory_bytes if params.max_model_bytes is None else params.max_model_bytes
    if estimate.trajectories < 1:
        return PlannerChoice("belief", "auto", f"no trajectory of at most l_max={params.l_max} actions passes "
                             f"p_min={params.p_min:g}", estimate)
    if estimate.bytes > budget:
        return PlannerChoice("belief", "auto", f"exact enumeration would hold {estimate.describe()}, over the "
                             f"budget of {budget / (1 << 20):,.0f} MiB", estimate)
    return PlannerChoice("exact", "auto", f"exact enumeration fits the budget ({estimate.describe()})", estimate,
                         completion)


def build_planner(world: World, params: ModelParams, requested: str = DEFAULT_PLANNER,
                  belief: object | None = None) -> tuple[PlannerChoice, object]:
    """The chosen planner, built: (choice, TrajectoryModel) for exact, (choice, BeliefPlanner) for belief.

    With `auto`, an exact enumeration that fails after all (the set turns out empty, or outgrows the
    budget while it is built: the estimate is a bound) falls back to the belief planner, saying why.
    belief: the BeliefParams of the belief planner (default BeliefParams()).
    """
    from pedirl_ros.core.model import build_model
    from pedirl_ros.core.params import BeliefParams

    q = log_pi = None
    if requested == "auto":  # Q* once, for the choice and for the planner chosen
        q = value_iteration(world, discount=params.discount)
        log_pi = doing_log_policy(q, params.temperature)
    choice = choose_planner(world, params, requested, log_pi)
    belief_params = BeliefParams() if belief is None else belief
    if choice.planner == "exact":
        try:
            return choice, build_model(world, params, q=q, completion=choice.completion, estimate=choice.estimate)
        except ModelError as exc:
            if requested != "auto":
                raise
            choice = PlannerChoice("belief", "auto", f"exact enumeration failed: {exc}", choice.estimate)
    from pedirl_ros.core.belief_planner import BeliefPlanner  # only when chosen: it costs start-up

    return choice, BeliefPlanner(world, params, belief_params, q=q)  # type: ignore[arg-type]
