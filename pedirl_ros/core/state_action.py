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


def step_matrix(world: World, trajectories: TrajectorySet) -> sparse.csc_matrix:
    """P(a | s, j) as a sparse matrix [n_states * n_actions, n_trajectories] (row s * n_actions + a).

    Built without sorting: one parent-pointer walk gives every trajectory's (state, action) steps, laid out
    [step, trajectory]; visit counts per (trajectory, state) come from comparing the steps of each
    trajectory with each other (O(l_max^2) per trajectory in small temporaries; with long trajectories
    over few states, one bincount over (trajectory, state) instead); the matrix is assembled directly
    as the transpose of a [n_trajectories, n_states * n_actions] CSR matrix (a trajectory that takes the
    same step twice has two entries; products sum them).
    """
    from scipy import sparse  # imported here: nodes and the CLI load the core without paying for scipy

    ts = trajectories
    n_traj, n_s, n_a = ts.n_trajectories, world.n_states, world.n_actions
    lengths = ts.lengths  # int64[j]
    width = int(lengths.max()) if n_traj else 0
    # by_step[t, j]: the node after t + 1 actions of trajectory j (the action taken at step t is its
    # action, the state it was taken in is its parent's state); 0 (the root) past the end.
    by_step = np.zeros((width, n_traj), dtype=np.int64)
    node = ts.leaf.astype(np.int64)
    for t in range(width - 1, -1, -1):
        here = lengths > t
        by_step[t] = np.where(here, node, 0)
        node = np.where(here, np.take(ts.node_parent, node), node)
    valid = by_step > 0
    state = np.where(valid, ts.node_state[ts.node_parent[by_step]], -1)  # [t, j], -1 past the end
    if width * width <= 16 * n_s:
        # visits[t, j]: how many steps of j are taken in the state of its step t (fresh arrays of
        # n_trajectories * n_states counts cost more in page faults than these comparisons)
        state = state.astype(np.int32)
        count = valid.astype(np.int16 if width < 2**15 else np.int32)
        for u in range(width):
            for v in range(u + 1, width):
                same = state[v] == state[u]
                count[u] += same
                count[v] += same
        order = valid.T.reshape(-1)  # trajectory by trajectory, in step order
        visits = count.T.reshape(-1)[order].astype(np.float64)
        s_flat = state.T.reshape(-1)[order].astype(np.int64)
        a_flat = ts.node_action[by_step.T.reshape(-1)[order]].astype(np.int64)
    else:
        flat = by_step.T.reshape(-1)  # trajectory by trajectory, in step order
        flat = flat[flat > 0]
        j_idx = np.repeat(np.arange(n_traj), lengths)
        s_flat = ts.node_state[ts.node_parent[flat]].astype(np.int64)
        a_flat = ts.node_action[flat].astype(np.int64)
        key = j_idx * n_s + s_flat
        visits = np.bincount(key, minlength=n_traj * n_s)[key].astype(np.float64)
    indptr = np.zeros(n_traj + 1, dtype=np.int64)
    np.cumsum(lengths, out=indptr[1:])
    per_step = sparse.csr_matrix((1.0 / visits, s_flat * n_a + a_flat, indptr), shape=(n_traj, n_s * n_a))
    return per_step.T


def state_action_policy(world: World, steps: sparse.spmatrix, p_trajectories: np.ndarray) -> np.ndarray:
    """P(a | s, R) for each hypothesis: float[n_hypotheses, n_states, n_actions].

    steps: from `step_matrix`; p_trajectories: float[n_hypotheses, n_trajectories], P(j | R).
    """
    numer = np.asarray(steps @ p_trajectories.T).T.reshape(-1, world.n_states, world.n_actions)
    mass = numer.sum(axis=2, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mass > 0, numer / np.where(mass > 0, mass, 1), uniform_policy(world)[None])
