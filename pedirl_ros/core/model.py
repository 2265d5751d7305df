"""The pedagogical model of Algorithm 1 for one world and one parameter set, ready to query.

`build_model(world, params)` runs lines 1-9 once; a `TrajectoryModel` then answers "the top
trajectories", "sample a demonstration", "the state-action policy" for either mode:
- showing: P_showing(j | R) of Eq. 5;
- doing: P_doing(j | R) restricted to, and renormalised over, the same kept set.
In both modes R's demonstrator only produces trajectories that end in R's own goals (the world's
`goal_reading`; under "all", every kept trajectory).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.limits import LIMITS, TrajectoryEstimate, check_trajectory_budget, estimate_trajectory_set
from pedirl_ros.core.params import MODES as MODES  # defined there, numpy-free
from pedirl_ros.core.params import ModelParams as ModelParams
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import (
    demonstrable,
    log_doing_over_set,
    log_observing,
    log_prior_from,
    log_showing,
    log_showing_from_doing,
    observing_likelihood,
)
from pedirl_ros.core.trajectories import TrajectorySet, best_completion, enumerate_trajectories
from pedirl_ros.core.world import World


@dataclass(frozen=True, eq=False)
class TrajectoryModel:
    """Algorithm 1's output for one world and parameter set.

    Fields:
        q: float[n_hypotheses, n_states, n_actions], Q* (-inf where unavailable).
        log_pi: float[n_hypotheses, n_states, n_actions], log P_doing(a | s, R) (Eq. 2).
        trajectories: the kept set (line 6) with log_p_doing float[n_hypotheses, n_trajectories].
        log_prior: float[n_hypotheses].
        log_p_showing: float[n_hypotheses, n_trajectories], log P_showing(j | R) (Eq. 5, line 9).
        log_p_observing (property): float[n_hypotheses, n_trajectories], log P_observing(R | j) (Eq. 3).
    """

    world: World
    params: ModelParams
    q: np.ndarray
    log_pi: np.ndarray
    trajectories: TrajectorySet
    log_prior: np.ndarray
    log_p_showing: np.ndarray
    _log_p_observing: np.ndarray | None = None
    _log_p_doing_set: np.ndarray | None = None

    @property
    def log_p_doing(self) -> np.ndarray:
        """float[n_hypotheses, n_trajectories], log prod_t P_doing(a_t | s_t, R) (not renormalised)."""
        return self.trajectories.log_p_doing

    @property
    def log_p_observing(self) -> np.ndarray:
        """float[n_hypotheses, n_trajectories], log P_observing(R | j) (Eq. 3, line 8); computed on first
        use when build_model did not need it (the default observing and goal reading)."""
        if self._log_p_observing is None:
            object.__setattr__(self, "_log_p_observing", log_observing(self.log_p_doing, self.log_prior))
        return self._log_p_observing

    def log_distribution(self, mode: str) -> np.ndarray:
        """float[n_hypotheses, n_trajectories]: log P(j | R) of the demonstrator in `mode`, rows sum to 1."""
        if mode == "showing":
            return self.log_p_showing
        if mode == "doing":
            if self._log_p_doing_set is None:  # computed on first use (see build_model)
                object.__setattr__(self, "_log_p_doing_set", log_doing_over_set(self.log_p_doing))
            return self._log_p_doing_set
        raise ModelError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")

    def top(self, hypothesis: str | int, mode: str, k: int = 5) -> np.ndarray:
        """Indices of the k most probable trajectories for a hypothesis, most probable first."""
        h = self._h(hypothesis)
        row = self.log_distribution(mode)[h]
        k = min(int(k), len(row))
        part = np.argpartition(-row, k - 1)[:k]
        return part[np.lexsort((part, -row[part]))]

    def sample(self, hypothesis: str | int, mode: str, rng: np.random.Generator, n: int = 1) -> np.ndarray:
        """n trajectory indices drawn from P(j | R) of the mode (seeded by `rng`)."""
        h = self._h(hypothesis)
        p = np.exp(self.log_distribution(mode)[h])
        return rng.choice(len(p), size=n, p=p / p.sum())

    def select(self, hypothesis: str | int, mode: str, selection: str, rng: np.random.Generator) -> int:
        """One demonstration: `selection` is "best" (the most probable) or "sample"."""
        if selection == "best":
            return int(self.top(hypothesis, mode, 1)[0])
        if selection == "sample":
            return int(self.sample(hypothesis, mode, rng)[0])
        raise ModelError(f"selection: expected 'best' or 'sample', got {selection!r}")

    def state_action_policy(self, mode: str) -> np.ndarray:
        """Section 4.2.1: P(a | s, R) = sum_j P(a | s, j) P(j | R), float[n_hypotheses, n_states, n_actions].

        P(a | s, j) is the fraction of j's visits to s that take a. The sum is renormalised over the
        trajectories that visit s; where none does (or at absorbing states), the policy is uniform over
        the available actions, so that any path in the world gets a likelihood (core/state_action.py).
        """
        from pedirl_ros.core import state_action  # here: planning and observing do not need it (start-up)

        steps = state_action.step_matrix(self.world, self.trajectories)
        return state_action.state_action_policy(self.world, steps, np.exp(self.log_distribution(mode)))

    def _h(self, hypothesis: str | int) -> int:
        if isinstance(hypothesis, (int, np.integer)):
            if not 0 <= hypothesis < self.world.n_hypotheses:
                raise ModelError(f"hypothesis index {hypothesis} out of range 0..{self.world.n_hypotheses - 1}")
            return int(hypothesis)
        return self.world.hypothesis_index(hypothesis)


def check_request(world: World, params: ModelParams, log_pi: np.ndarray | None = None) -> None:
    """ModelError with the reason when `world` cannot be served under `params` by exact enumeration, found
    without enumerating: no absorbing cell within l_max actions of the start, no trajectory of at most
    l_max actions with probability > p_min under any hypothesis (exact: the best completion), or a
    trajectory set whose bound exceeds the budget a thousandfold (see trajectories.enumerate_trajectories;
    nearer the budget, the enumeration itself decides). log_pi: the doing policy if already computed.
    """
    if not params.include_cutoff:
        shortest = int(world.distance_to_absorbing()[world.start])
        if shortest < 0:
            raise ModelError(f"world {world.name}: no absorbing cell can be reached from the start")
        if shortest > params.l_max:
            raise ModelError(f"l_max={params.l_max}: the shortest path from the start to an absorbing cell of "
                             f"world {world.name} is {shortest} actions; use l_max >= {shortest}")
    if log_pi is None:
        log_pi = doing_log_policy(value_iteration(world, discount=params.discount), params.temperature)
    completion = best_completion(world, log_pi, params.l_max, params.include_cutoff)  # [h, r, s]
    completion[:, :, world.absorbing] = 0.0
    best = float(np.max(completion[:, params.l_max, world.start]))
    if params.p_min > 0 and best <= np.log(params.p_min):
        raise ModelError(f"l_max={params.l_max}, p_min={params.p_min:g}: the most probable trajectory of world "
                         f"{world.name} has probability {np.exp(best):.3g} under its best hypothesis, not above "
                         "p_min; lower p_min")
    estimate = estimate_trajectory_set(world.next_state, world.absorbing, world.start, log_pi, completion,
                                       l_max=params.l_max, p_min=params.p_min, include_cutoff=params.include_cutoff)
    budget = LIMITS.trajectory_bytes if params.max_model_bytes is None else params.max_model_bytes
    if estimate.bytes > 1000 * budget:
        check_trajectory_budget(estimate, budget, l_max=params.l_max, p_min=params.p_min)


def build_model(world: World, params: ModelParams | None = None, *, q: np.ndarray | None = None,
                completion: np.ndarray | None = None, estimate: TrajectoryEstimate | None = None) -> TrajectoryModel:
    """Run Algorithm 1 (lines 1-9) on a world: Q*, doing policies, the kept set, observing, showing.

    q: float[n_hypotheses, n_states, n_actions], `value_iteration(world, discount=params.discount)` if the
    caller has it already (it is not computed again); completion, estimate: the enumeration's bound under
    these params, if the caller has it (core.planner_choice), passed on to enumerate_trajectories."""
    params = ModelParams() if params is None else params
    q = value_iteration(world, discount=params.discount) if q is None else q
    log_pi = doing_log_policy(q, params.temperature)
    trajectories = enumerate_trajectories(
        world, log_pi, l_max=params.l_max, p_min=params.p_min, include_cutoff=params.include_cutoff,
        max_bytes=params.max_model_bytes, completion=completion, estimate=estimate,
    )
    log_prior = log_prior_from(None if params.prior is None else np.array(params.prior), world.n_hypotheses)
    allowed = demonstrable(world, trajectories)
    if allowed is not None and not allowed.any(axis=1).all():
        name = world.hypotheses[int(np.flatnonzero(~allowed.any(axis=1))[0])]
        raise ModelError(f"no kept trajectory of at most l_max={params.l_max} actions ends in hypothesis {name!r}'s "
                         "own goal (goal_reading 'own'); raise l_max or lower p_min")
    if allowed is None and params.observing == "raw":
        # The common case: P_showing straight from log P_doing in two fused passes; observing and the doing
        # set are each another full-size array, computed only if asked for (TrajectoryModel).
        log_p_show = log_showing_from_doing(trajectories.log_p_doing, log_prior, params.alpha)
        return TrajectoryModel(world=world, params=params, q=q, log_pi=log_pi, trajectories=trajectories,
                               log_prior=log_prior, log_p_showing=log_p_show)
    log_p_doing_set = log_doing_over_set(trajectories.log_p_doing, allowed)
    likelihood = log_p_doing_set if params.observing == "set" else observing_likelihood(
        trajectories.log_p_doing, allowed, params.observing)
    log_p_obs = log_observing(likelihood, log_prior)
    log_p_show = log_showing(log_p_obs, params.alpha, allowed)
    return TrajectoryModel(world=world, params=params, q=q, log_pi=log_pi, trajectories=trajectories,
                           log_prior=log_prior, log_p_showing=log_p_show, _log_p_observing=log_p_obs,
                           _log_p_doing_set=log_p_doing_set)
