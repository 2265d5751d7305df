"""The trajectory set of Algorithm 1, line 6, enumerated breadth-first over arrays.

Prefixes live in a parent-pointer tree (one int per node for parent, action, state), and the frontier is
expanded for all prefixes at once. A prefix is pruned as soon as no hypothesis can complete it into a
kept trajectory: its log probability plus the best log probability of a completion within the remaining
steps is <= log p_min for every hypothesis (this also drops prefixes that cannot reach an absorbing
cell in time). The pruning is exact: the kept set is the one line 6 defines.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.limits import (
    LIMITS,
    check_l_max,
    check_trajectory_budget,
    estimate_trajectory_set,
    trajectory_bytes,
)
from pedirl_ros.core.world import ACTIONS, World

_CHUNK = 32_768
"""Frontier nodes expanded per vectorised step: bounds the peak memory of an expansion and keeps the
temporaries in cache."""

_THREADS = min(2, os.cpu_count() or 1)
"""Threads that expand chunks of one level in parallel."""


@dataclass(frozen=True, eq=False)
class TrajectorySet:
    """Kept trajectories from the start, stored as leaves of a prefix tree.

    Fields:
        node_parent: int32[n_nodes], parent node (-1 for the root, the start at depth 0).
        node_action: int8[n_nodes], action that led into the node (-1 for the root).
        node_state: int32[n_nodes], state the node is in.
        node_depth: int16[n_nodes], number of actions from the root.
        leaf: int64[n_trajectories], the node where each trajectory ends.
        complete: bool[n_trajectories], ends by entering an absorbing cell (else cut off at l_max).
        log_p_doing: float[n_hypotheses, n_trajectories], log prod_t P_doing(a_t | s_t, R).
    """

    node_parent: np.ndarray
    node_action: np.ndarray
    node_state: np.ndarray
    node_depth: np.ndarray
    leaf: np.ndarray
    complete: np.ndarray
    log_p_doing: np.ndarray
    l_max: int

    @property
    def n_trajectories(self) -> int:
        return len(self.leaf)

    @property
    def lengths(self) -> np.ndarray:
        """int[n_trajectories], number of actions of each trajectory."""
        return self.node_depth[self.leaf].astype(np.int64)

    def path_nodes(self, j: int) -> np.ndarray:
        """Node ids from the root to the end of trajectory j: int[length + 1]."""
        nodes = []
        node = int(self.leaf[j])
        while node >= 0:
            nodes.append(node)
            node = int(self.node_parent[node])
        return np.array(nodes[::-1], dtype=np.int64)

    def actions(self, j: int) -> str:
        """Trajectory j's actions as one string, e.g. ``">>^>>>v"``."""
        return "".join(ACTIONS[a] for a in self.node_action[self.path_nodes(j)[1:]])

    def states(self, j: int) -> np.ndarray:
        """States visited by trajectory j, start and final cell included: int[length + 1]."""
        return self.node_state[self.path_nodes(j)].astype(np.int64)

    def action_matrix(self) -> np.ndarray:
        """int8[n_trajectories, l_max]: actions of every trajectory, -1 past its end."""
        return self._walk(self.node_action, self.l_max, offset=1)

    def state_matrix(self) -> np.ndarray:
        """int32[n_trajectories, l_max + 1]: visited states of every trajectory, -1 past its end."""
        return self._walk(self.node_state, self.l_max + 1, offset=0)

    def _walk(self, values: np.ndarray, width: int, offset: int) -> np.ndarray:
        out = np.full((self.n_trajectories, width), -1, dtype=values.dtype)
        node = self.leaf.copy()
        pos = self.lengths - offset
        alive = pos >= 0
        rows = np.arange(self.n_trajectories)
        while alive.any():
            out[rows[alive], pos[alive]] = values[node[alive]]
            node = np.where(alive, self.node_parent[node], -1)
            pos = pos - 1
            alive = (pos >= 0) & (node >= 0)
        return out

    def find(self, actions: str) -> int | None:
        """Index of the trajectory with exactly these actions, or None when it is not in the set."""
        node = 0
        children = self._children()
        for symbol in actions:
            a = ACTIONS.find(symbol)
            node = children.get((node, a), -1)
            if a < 0 or node < 0:
                return None
        hits = np.flatnonzero(self.leaf == node)
        return int(hits[0]) if len(hits) else None

    def _children(self) -> dict[tuple[int, int], int]:
        cache = self.__dict__.get("_child_map")
        if cache is None:
            cache = {
                (int(p), int(a)): i
                for i, (p, a) in enumerate(zip(self.node_parent, self.node_action, strict=True))
                if p >= 0
            }
            object.__setattr__(self, "_child_map", cache)
        return cache


def best_completion(world: World, log_pi: np.ndarray, l_max: int, include_cutoff: bool) -> np.ndarray:
    """Best log probability of finishing from each state within r more actions.

    Returns float[l_max + 1, n_states, n_hypotheses]: entry [r, s, h] is the max over action sequences
    of at most r actions from s that end on entering an absorbing cell (or, with include_cutoff, that
    also may stop after exactly r actions) of their log probability under hypothesis h; -inf if none.
    """
    n_states = world.n_states
    log_pi_sah = np.moveaxis(log_pi, 0, 2)  # [s, a, h]
    available = world.next_state >= 0
    nxt = np.where(available, world.next_state, 0)
    ends = world.absorbing[nxt] & available  # [s, a]
    table = np.empty((l_max + 1, n_states, log_pi.shape[0]))
    table[0] = 0.0 if include_cutoff else -np.inf
    for r in range(1, l_max + 1):
        cont = np.where(ends[:, :, None], 0.0, table[r - 1][nxt])  # [s, a, h]
        with np.errstate(invalid="ignore"):
            table[r] = np.max(np.where(available[:, :, None], log_pi_sah + cont, -np.inf), axis=1)
    return table


def enumerate_trajectories(
    world: World,
    log_pi: np.ndarray,
    *,
    l_max: int,
    p_min: float,
    include_cutoff: bool = False,
    start: int | None = None,
    max_bytes: float | None = None,
) -> TrajectorySet:
    """Algorithm 1, line 6: every trajectory from the start of at most l_max actions that some
    hypothesis's doing policy gives probability > p_min.

    log_pi: float[n_hypotheses, n_states, n_actions], log P_doing(a | s, R). A trajectory is complete
    when it enters an absorbing cell; with include_cutoff, prefixes still running after l_max actions
    are kept as well. Raises ModelError when the set is empty, and when it would need more memory than
    max_bytes (default LIMITS.trajectory_bytes; see core/limits.py): refused before enumerating when the
    bound of `estimate_trajectory_set` says so, else as soon as the set being built reaches the budget
    (the bound can be loose by an order of magnitude at large l_max).
    """
    check_l_max(l_max)
    if not (0.0 <= p_min < 1.0):
        raise ModelError(f"p_min: expected a number in [0, 1), got {p_min!r}")
    l_max = int(l_max)
    log_p_min = np.log(p_min) if p_min > 0 else -np.inf
    start = world.start if start is None else int(start)
    n_hyp = log_pi.shape[0]
    completion = np.ascontiguousarray(np.moveaxis(best_completion(world, log_pi, l_max, include_cutoff), 2, 1))
    # completion: [r, h, s]; all per-candidate arrays below are hypothesis-first, [h, c], so that the
    # max over hypotheses is an elementwise maximum across rows (fast) rather than a short-axis reduce.
    completion[:, :, world.absorbing] = 0.0
    budget = LIMITS.trajectory_bytes if max_bytes is None else float(max_bytes)
    bound = estimate_trajectory_set(world.next_state, world.absorbing, start, log_pi, completion, l_max=l_max,
                                    p_min=p_min, include_cutoff=include_cutoff)
    watch = bound.bytes > budget  # else the set provably fits: no checks while enumerating
    if watch and bound.bytes > 1000 * budget:
        check_trajectory_budget(bound, budget, l_max=l_max, p_min=p_min)
    n_actions = world.n_actions
    next_state = world.next_state
    absorbing = world.absorbing

    def expand(f_state: np.ndarray, f_logp: np.ndarray, remaining: int) -> tuple[np.ndarray, ...]:
        """Children of a chunk of prefixes that can still be completed: (prefix row, action, state, logp)."""
        # Every (prefix, action) pair at once; unavailable actions have log_pi = -inf and fail the test.
        succ = next_state[f_state]  # [k, a]
        logp = np.take(log_pi, f_state, axis=1)  # [h, k, a]
        logp += f_logp[:, :, None]
        logp = logp.reshape(n_hyp, -1)  # [h, c] with c = k * n_actions + a
        child_state = np.maximum(succ, 0).reshape(-1)
        # completion is 0 at absorbing states, so one test covers finished and running prefixes.
        score = np.take(completion[remaining], child_state, axis=1)
        score += logp
        cand = np.flatnonzero(np.maximum.reduce(score, axis=0) > log_p_min)
        k_idx, a_idx = np.divmod(cand, n_actions)
        return k_idx, a_idx, child_state[cand], np.take(logp, cand, axis=1)

    parents = [np.array([-1], dtype=np.int32)]
    actions = [np.array([-1], dtype=np.int8)]
    states = [np.array([start], dtype=np.int32)]
    depths = [np.array([0], dtype=np.int16)]
    n_nodes = 1
    leaf_nodes: list[np.ndarray] = []
    leaf_logp: list[np.ndarray] = []
    leaf_complete: list[np.ndarray] = []
    n_leaves = 0

    frontier_node = np.array([0], dtype=np.int64)
    frontier_state = np.array([start], dtype=np.int64)
    frontier_logp = np.zeros((n_hyp, 1))
    pool = ThreadPoolExecutor(max_workers=_THREADS) if _THREADS > 1 else None
    try:
        for depth in range(1, l_max + 1):
            remaining = l_max - depth
            bounds = range(0, len(frontier_node), _CHUNK)
            jobs = [(frontier_state[lo : lo + _CHUNK], frontier_logp[:, lo : lo + _CHUNK], remaining) for lo in bounds]
            # numpy releases the GIL in these kernels, so large levels use both cores.
            mapper = pool.map if pool is not None and len(jobs) > 1 else map
            results = mapper(lambda job: expand(*job), jobs)
            next_nodes, next_states, next_logps = [], [], []
            for lo, (k_idx, a_idx, child_state, logp) in zip(bounds, results, strict=True):
                ids = np.arange(n_nodes, n_nodes + len(k_idx), dtype=np.int64)
                n_nodes += len(ids)
                parents.append(frontier_node[lo + k_idx].astype(np.int32))
                actions.append(a_idx.astype(np.int8))
                states.append(child_state.astype(np.int32))
                depths.append(np.full(len(ids), depth, dtype=np.int16))
                ends = absorbing[child_state]
                if ends.any():
                    n_leaves += int(ends.sum())
                    leaf_nodes.append(ids[ends])
                    leaf_logp.append(np.compress(ends, logp, axis=1))
                    leaf_complete.append(np.ones(int(ends.sum()), dtype=bool))
                go_on = ~ends
                next_nodes.append(ids[go_on])
                next_states.append(child_state[go_on])
                next_logps.append(np.compress(go_on, logp, axis=1))
                if watch and trajectory_bytes(n_nodes, n_leaves, len(frontier_node) + sum(map(len, next_nodes)),
                                             n_hyp) > budget:
                    check_trajectory_budget(bound, budget, l_max=l_max, p_min=p_min, reached=n_nodes)
            frontier_node = np.concatenate(next_nodes) if next_nodes else np.zeros(0, dtype=np.int64)
            frontier_state = np.concatenate(next_states) if next_states else np.zeros(0, dtype=np.int64)
            frontier_logp = np.concatenate(next_logps, axis=1) if next_logps else np.zeros((n_hyp, 0))
            if len(frontier_node) == 0:
                break
    finally:
        if pool is not None:
            pool.shutdown()
    if include_cutoff and len(frontier_node):
        leaf_nodes.append(frontier_node)
        leaf_logp.append(frontier_logp)
        leaf_complete.append(np.zeros(len(frontier_node), dtype=bool))

    if not leaf_nodes:
        raise ModelError(
            f"no trajectory of at most l_max={l_max} actions reaches an absorbing cell with probability "
            f"> p_min={p_min:g} under any hypothesis; raise l_max or lower p_min"
        )
    return TrajectorySet(
        node_parent=np.concatenate(parents),
        node_action=np.concatenate(actions),
        node_state=np.concatenate(states),
        node_depth=np.concatenate(depths),
        leaf=np.concatenate(leaf_nodes),
        complete=np.concatenate(leaf_complete),
        log_p_doing=np.concatenate(leaf_logp, axis=1),
        l_max=l_max,
    )
