"""The state-action policy of Section 4.2.1: P(a | s, R) = sum_j P(a | s, j) P(j | R).

P(a | s, j) is the fraction of j's visits to s that take a. It does not depend on P(j | R), so it is built
once per trajectory set (`step_rows`, `step_matrix`) and reused for every distribution over the set (showing
at any alpha, doing) and, row-selected (`StepRows.select`), for every subset of the set. The sum is
renormalised over the trajectories that visit s; where none does (and at absorbing states) the policy is
uniform over the available actions, so that any path gets a likelihood.
"""

from __future__ import annotations

from dataclasses import dataclass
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


@dataclass(frozen=True, eq=False)
class StepRows:
    """P(a | s, j) trajectory by trajectory, in step order (CSR rows): trajectory j's steps are entries
    indptr[j] to indptr[j + 1] - 1; a trajectory that takes the same step twice has two entries.

    data: float64[n_entries], 1 / (j's visits to the state of the step); indices: int32[n_entries], the
    step's s * n_actions + a; indptr: int64[n_trajectories + 1]; n_columns: n_states * n_actions.
    """

    data: np.ndarray
    indices: np.ndarray
    indptr: np.ndarray
    n_columns: int

    @property
    def n_trajectories(self) -> int:
        return len(self.indptr) - 1

    def select(self, rows: np.ndarray) -> StepRows:
        """The rows of these trajectories (int[m], any order), each row's entries as they are."""
        rows = np.asarray(rows, dtype=np.int64)
        starts = self.indptr[rows]
        sizes = self.indptr[rows + 1] - starts
        indptr = np.zeros(len(rows) + 1, dtype=np.int64)
        np.cumsum(sizes, out=indptr[1:])
        # entry k of new row i comes from starts[i] + (k - indptr[i])
        where = np.arange(indptr[-1], dtype=np.int64)
        where += np.repeat(starts - indptr[:-1], sizes)
        return StepRows(np.take(self.data, where), np.take(self.indices, where), indptr, self.n_columns)

    def matrix(self) -> sparse.csc_matrix:
        """P(a | s, j) as a sparse matrix [n_states * n_actions, n_trajectories] (row s * n_actions + a)."""
        from scipy import sparse  # imported here: nodes and the CLI load the core without paying for scipy

        per_step = sparse.csr_matrix((self.data, self.indices, self.indptr),
                                     shape=(self.n_trajectories, self.n_columns))
        return per_step.T


def step_rows(world: World, trajectories: TrajectorySet) -> StepRows:
    """P(a | s, j) of every trajectory of the set, row by row (`StepRows`).

    Built without sorting, in the [step, trajectory] layout: trajectories are taken by length (the set's
    breadth-first order already is), so that those with a step t are one slice; one parent-pointer walk
    from the leaves gives every step's state and action; visit counts per (trajectory, state) come from
    comparing the steps of each trajectory with each other (O(l_max^2) per trajectory in small
    temporaries; with long trajectories over few states, one bincount over (trajectory, state) instead);
    each step's entry is then written to its place in the rows.
    """
    ts = trajectories
    n_traj, n_s, n_a = ts.n_trajectories, world.n_states, world.n_actions
    lengths = ts.lengths  # int64[j]
    indptr = np.zeros(n_traj + 1, dtype=np.int64)
    np.cumsum(lengths, out=indptr[1:])
    n_entries = int(indptr[-1])
    data = np.empty(n_entries)
    indices = np.empty(n_entries, dtype=np.int32)
    if n_entries == 0:
        return StepRows(data, indices, indptr, n_s * n_a)
    width = int(lengths.max())
    if bool(np.all(lengths[1:] >= lengths[:-1])):
        order, by_length, base = None, lengths, indptr[:-1]
    else:
        order = np.argsort(lengths, kind="stable")
        by_length, base = lengths[order], indptr[:-1][order]
    first = np.searchsorted(by_length, np.arange(width), side="right")  # trajectories first[t]: have a step t
    node = ts.leaf.astype(np.int64) if order is None else ts.leaf[order].astype(np.int64)
    # state[t, i], action[t, i]: step t of the i-th trajectory by length (meaningful from first[t] on)
    state = np.empty((width, n_traj), dtype=ts.node_state.dtype)
    action = np.empty((width, n_traj), dtype=ts.node_action.dtype)
    for t in range(width - 1, -1, -1):
        lo = first[t]
        here = node[lo:]  # the node after step t (t + 1 actions)
        np.take(ts.node_action, here, out=action[t, lo:])
        up = np.take(ts.node_parent, here)
        node[lo:] = up
        np.take(ts.node_state, up, out=state[t, lo:])
    if width * width <= 16 * n_s:
        # visits[t, i]: how many steps of the trajectory are taken in the state of its step t (fresh arrays
        # of n_trajectories * n_states counts cost more in page faults than these comparisons)
        # (in the smallest integer types that hold them: these passes are memory-bound)
        visits = np.ones((width, n_traj), dtype=_smallest_int(width))
        small = state.astype(_smallest_int(n_s - 1))
        same = np.empty(n_traj, dtype=bool)
        for v in range(1, width):
            lo = first[v]
            later, here = small[v, lo:], same[lo:]
            for u in range(v):
                np.equal(small[u, lo:], later, out=here)
                visits[u, lo:] += here
                visits[v, lo:] += here
    else:
        visits = None
    if visits is None:  # one bincount over (trajectory, state)
        s_flat = np.empty(n_entries, dtype=np.int64)
        _to_rows(state, s_flat, first, base, order)
        s_flat += np.repeat(np.arange(n_traj, dtype=np.int64) * n_s, lengths)
        np.divide(1.0, np.bincount(s_flat, minlength=n_traj * n_s)[s_flat], out=data)
    else:
        visits_flat = np.empty(n_entries, dtype=visits.dtype)
        _to_rows(visits, visits_flat, first, base, order)
        np.divide(1.0, visits_flat, out=data)
    columns = state.astype(np.int32, copy=False)  # s * n_actions + a, in place where the states are int32
    columns *= n_a
    columns += action
    _to_rows(columns, indices, first, base, order)
    return StepRows(data, indices, indptr, n_s * n_a)


def _smallest_int(largest: int) -> type:
    """The smallest signed integer type that holds 0..largest."""
    return np.int8 if largest < 2**7 else np.int16 if largest < 2**15 else np.int32 if largest < 2**31 else np.int64


def _to_rows(by_step: np.ndarray, out: np.ndarray, first: np.ndarray, base: np.ndarray,
             order: np.ndarray | None) -> None:
    """Write by_step[t, i] (step t of the i-th trajectory by length, [width, n_trajectories]) to out[base[i] + t].

    In length order (order None) the trajectories of one length are consecutive, and so are their entries:
    each length is one transposed block copy."""
    width = by_step.shape[0]
    if order is None:
        for length in range(1, width + 1):
            lo, hi = first[length - 1], (first[length] if length < width else by_step.shape[1])
            if hi > lo:
                out[base[lo] : base[lo] + (hi - lo) * length] = by_step[:length, lo:hi].T.reshape(-1)
        return
    for t in range(width):
        lo = first[t]
        out[base[lo:] + t] = by_step[t, lo:]


def step_matrix(world: World, trajectories: TrajectorySet) -> sparse.csc_matrix:
    """P(a | s, j) as a sparse matrix [n_states * n_actions, n_trajectories] (row s * n_actions + a):
    `step_rows(world, trajectories).matrix()`."""
    return step_rows(world, trajectories).matrix()


def state_action_policy(world: World, steps: sparse.spmatrix, p_trajectories: np.ndarray) -> np.ndarray:
    """P(a | s, R) for each distribution over the set: float[n_distributions, n_states, n_actions].

    steps: from `step_matrix`; p_trajectories: float[n_distributions, n_trajectories], P(j | R) (one row per
    hypothesis; several distributions at once, e.g. one per alpha, give the same rows as one at a time).
    """
    numer = np.asarray(steps @ p_trajectories.T).T.reshape(-1, world.n_states, world.n_actions)
    mass = numer.sum(axis=2, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mass > 0, numer / np.where(mass > 0, mass, 1), uniform_policy(world)[None])
