"""The state-action policy of Section 4.2.1: P(a | s, R) = sum_j P(a | s, j) P(j | R).

P(a | s, j) is the fraction of j's visits to s that take a. It does not depend on P(j | R), so it is built
once per trajectory set (`step_matrix`) and reused for every distribution over the set (showing at any
alpha, doing). The sum is renormalised over the trajectories that visit s; where none does (and at
absorbing states) the policy is uniform over the available actions, so that any path gets a likelihood.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pedirl_ros.core.trajectories import TrajectorySet
from pedirl_ros.core.world import World

if TYPE_CHECKING:
    from scipy import sparse


def uniform_policy(world: World) -> np.ndarray:
    """Uniform over the available actions: float[n_states, n_actions] (rows of absorbing states too)."""
    available = (world.next_state >= 0).astype(float)
    return available / np.maximum(available.sum(axis=1, keepdims=True), 1)


def step_matrix(world: World, trajectories: TrajectorySet) -> sparse.csr_matrix:
    """P(a | s, j) as a sparse matrix [n_states * n_actions, n_trajectories] (row s * n_actions + a)."""
    from scipy import sparse  # imported here: nodes and the CLI load the core without paying for scipy

    acts = trajectories.action_matrix().astype(np.int64)  # [j, t]
    sts = trajectories.state_matrix()[:, :-1].astype(np.int64)  # [j, t]
    j_idx, t_idx = np.nonzero(acts >= 0)
    s_flat = sts[j_idx, t_idx]
    a_flat = acts[j_idx, t_idx]
    n_s, n_a = world.n_states, world.n_actions
    _, inverse, visits = np.unique(j_idx * n_s + s_flat, return_inverse=True, return_counts=True)
    per_step = sparse.csr_matrix((1.0 / visits[inverse], (j_idx, s_flat * n_a + a_flat)),
                                 shape=(trajectories.n_trajectories, n_s * n_a))
    return per_step.T.tocsr()


def state_action_policy(world: World, steps: sparse.csr_matrix, p_trajectories: np.ndarray) -> np.ndarray:
    """P(a | s, R) for each hypothesis: float[n_hypotheses, n_states, n_actions].

    steps: from `step_matrix`; p_trajectories: float[n_hypotheses, n_trajectories], P(j | R).
    """
    numer = np.asarray(steps @ p_trajectories.T).T.reshape(-1, world.n_states, world.n_actions)
    mass = numer.sum(axis=2, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mass > 0, numer / np.where(mass > 0, mass, 1), uniform_policy(world)[None])
