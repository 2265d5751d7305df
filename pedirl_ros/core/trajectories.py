"""The trajectory set of Algorithm 1, line 6, enumerated breadth-first over arrays.

Prefixes live in a parent-pointer tree (one int per node for parent, action, state), and the frontier is
expanded level by level in cache-sized chunks. A prefix is pruned as soon as no hypothesis can complete it
into a kept trajectory: its log probability plus the best log probability of a completion within the
remaining steps is <= log p_min for every hypothesis (this also drops prefixes that cannot reach an
absorbing cell in time). A one-number prefilter (the prefix's best hypothesis plus the best hypothesis's
completion, an upper bound) discards most (prefix, action) pairs before the per-hypothesis test, and each
trajectory that ends is tested exactly on its stored log probability. The pruning is exact: the kept set
is the one line 6 defines, in breadth-first (length, then lexicographic) order.

Memory: the frontier and the kept rows live in large blocks that are reused level after level and
released as the final arrays are filled, so the peak is close to the size of the outputs.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.limits import (
    LIMITS,
    NODE_BYTES,
    check_l_max,
    check_trajectory_budget,
    estimate_trajectory_set,
    trajectory_bytes,
)
from pedirl_ros.core.world import ACTIONS, World, action_string

if TYPE_CHECKING:
    from concurrent.futures import ThreadPoolExecutor

_CHUNK = 4096
"""Frontier prefixes tested per vectorised step: the temporaries (n_actions * n_hypotheses * 9 bytes per
prefix, about 1 MiB) stay in a core's cache, so each prefix's row comes from memory once per level."""

_BLOCK_BYTES = 48 << 20
"""Bytes of one storage block of frontier or leaf rows. Above the C allocator's largest mmap threshold,
so a block goes back to the system as soon as it has been consumed: the frontier of one level is released
while the next one is written, and the leaf blocks while the final array is filled, so a full-size list
of chunks and its concatenation never coexist."""

_SLACK = 1e-9
"""Prefixes are pruned against log p_min minus this margin, so that rounding in the best-completion bound
never drops a prefix of a kept trajectory; each trajectory that ends is then tested exactly on its own
log probability (the one stored in log_p_doing)."""

_MIN_ROWS_PER_THREAD = 1 << 17
"""A level is split across threads only when it has at least this many frontier prefixes per thread:
below that the hand-over costs more than the second core gives."""


def _threads() -> int:
    """Threads for large levels: 2 when this process may use 2 cores and the machine is otherwise idle
    (1-minute load average at most cores - 1.5), else 1. Measured on a busy 2-core machine, a second
    thread only added hand-over costs to the same share of CPU and lost to one thread in every pair
    (docs/benchmarks.md), so it is used only where a core is certainly free."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    if cores < 2:
        return 1
    try:
        load = os.getloadavg()[0]
    except OSError:
        return 1
    return 2 if load <= cores - 1.5 else 1


class _Rows:
    """Append-only rows of a few columns (e.g. node int64, state int64, log p float[n_hypotheses]) kept in
    large blocks and consumed block by block.

    Consumed blocks go to `spare` (shared by every _Rows of one enumeration) and are filled again by the
    next level instead of fresh memory: page faults on fresh blocks would otherwise cost about as much as
    the arithmetic. Dropping `spare` returns them to the system.
    """

    def __init__(self, columns: tuple[tuple[type, int], ...], spare: list[list[np.ndarray]], capacity: int) -> None:
        self.columns = columns  # (dtype, width) per column, width 0 = a 1-D column; a suffix of the spares'
        self.capacity = capacity
        self.spare = spare
        self.blocks: list[list] = []  # per block: its column arrays, then its fill
        self.n = 0

    def append(self, m: int, *sources: tuple[np.ndarray, np.ndarray | None]) -> None:
        """Append m rows: to column j, values[index] for sources[j] = (values, index), or values itself
        when index is None; taken straight into the blocks (no temporary copy)."""
        done = 0
        while done < m:
            if not self.blocks or self.blocks[-1][-1] == len(self.blocks[-1][0]):
                if self.spare:  # the last columns of a spare block (the rest, if any, is released)
                    self.blocks.append([*self.spare.pop()[-len(self.columns) :], 0])
                else:
                    # A small set never touches a full block: the first block of a _Rows holds what is
                    # appended now (at least _CHUNK rows), later ones the full capacity.
                    cap = self.capacity if self.blocks else min(self.capacity, max(_CHUNK, 2 * (m - done)))
                    self.blocks.append([np.empty((cap, w) if w else cap, dtype=d) for d, w in self.columns] + [0])
            block = self.blocks[-1]
            fill = block[-1]
            take = min(m - done, len(block[0]) - fill)
            whole = done == 0 and take == m
            for column, (values, index) in zip(block[:-1], sources, strict=True):
                out = column[fill : fill + take]
                if index is None:
                    out[...] = values if whole else values[done : done + take]
                else:
                    np.take(values, index if whole else index[done : done + take], axis=0, out=out, mode="clip")
            block[-1] = fill + take
            done += take
        self.n += m

    def peek(self) -> Iterator[list[np.ndarray]]:
        """The filled part of each block's columns, in order, without consuming them."""
        for block in self.blocks:
            yield [column[: block[-1]] for column in block[:-1]]

    def drain(self, keep: bool = True) -> Iterator[list[np.ndarray]]:
        """Like peek, but each block is consumed once the caller moves on to the next one: kept in
        `spare` for reuse, or (keep=False) released to the system."""
        while self.blocks:
            block = self.blocks.pop(0)
            fill = block.pop()
            yield [column[:fill] for column in block]
            if keep:
                self.spare.append(block)
            del block


class _Growing:
    """A 1-D array appended to in place. It is allocated at `capacity`, a bound on its final size (only
    the pages written become memory), grows geometrically past it (only its used part is copied;
    ndarray.resize would zero-fill and so commit the whole new capacity), and is trimmed at the end."""

    def __init__(self, dtype: type, capacity: int = 1 << 14) -> None:
        self.data = np.empty(max(1, capacity), dtype=dtype)
        self.n = 0

    def append(self, values: np.ndarray | int, count: int) -> None:
        if self.n + count > len(self.data):
            grown = np.empty(max(2 * len(self.data), self.n + count), dtype=self.data.dtype)
            grown[: self.n] = self.data[: self.n]
            self.data = grown
        self.data[self.n : self.n + count] = values
        self.n += count

    def finish(self) -> np.ndarray:
        """The used part, trimmed in place (shrinking realloc: nothing is copied or zero-filled)."""
        self.data.resize(self.n, refcheck=False)
        return self.data


class _Columns:
    """Columns of a float[n_rows, n] array appended to in place, e.g. the log probabilities of the kept
    trajectories under each hypothesis. Allocated at `capacity` columns, a bound on n (only the pages
    written become memory), grown by copying past it, and made contiguous at the end by moving each row
    down to its place and trimming the allocation (shrinking realloc: nothing is zero-filled)."""

    def __init__(self, n_rows: int, capacity: int) -> None:
        self.data = np.empty((n_rows, max(1, capacity)))
        self.n = 0

    def append(self, rows: np.ndarray) -> None:
        """rows: float[m, n_rows], one new column each (written transposed)."""
        m = len(rows)
        if self.n + m > self.data.shape[1]:
            grown = np.empty((len(self.data), max(2 * self.data.shape[1], self.n + m)))
            grown[:, : self.n] = self.data[:, : self.n]
            self.data = grown
        self.data[:, self.n : self.n + m] = rows.T
        self.n += m

    def finish(self) -> np.ndarray:
        n_rows, capacity = self.data.shape
        n = self.n
        if n < capacity:
            flat = self.data.reshape(-1)
            for h in range(1, n_rows):  # the destination lies before the source (numpy copies overlaps safely)
                flat[h * n : (h + 1) * n] = flat[h * capacity : h * capacity + n]
            del flat
            self.data.resize((n_rows, n), refcheck=False)
        return self.data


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
        return action_string(self.node_action[self.path_nodes(j)[1:]])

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
    n_hyp, n_states, n_actions = log_pi.shape
    absorbing = world.absorbing
    available = world.next_state >= 0
    step_state = np.where(available, world.next_state, 0).reshape(-1)  # [s * n_actions + a]
    step_logp = np.ascontiguousarray(np.moveaxis(log_pi, 0, 2)).reshape(n_states * n_actions, n_hyp)
    completion = best_completion(world, log_pi, l_max, include_cutoff)  # [r, s, h]
    completion[:, absorbing, :] = 0.0  # a prefix that has just ended needs no completion
    budget = LIMITS.trajectory_bytes if max_bytes is None else float(max_bytes)
    estimate = estimate_trajectory_set(world.next_state, absorbing, start, log_pi, np.moveaxis(completion, 2, 1),
                                       l_max=l_max, p_min=p_min, include_cutoff=include_cutoff)
    watch = estimate.bytes > budget  # else the set provably fits: no checks while enumerating
    if watch and estimate.bytes > 1000 * budget:
        check_trajectory_budget(estimate, budget, l_max=l_max, p_min=p_min)
    # A child c = prefix + a is kept when some hypothesis h has log p(c) > bound[r, state(c), h], where
    # bound = log p_min - (best log probability of finishing c within the r remaining actions): +inf
    # (never passes) where c cannot end in time. For a child that ends here (and for every child at
    # r = 0) the completion is exactly 0 and the test is the exact one, log p(c) > log p_min.
    with np.errstate(invalid="ignore"):
        slack = np.where(completion == 0.0, 0.0, _SLACK)
        slack[0] = 0.0
        bound = np.ascontiguousarray(log_p_min - completion - slack)  # [r, s, h]
        # Prefilter on the prefix's best hypothesis: max_h log p(prefix) + max_h (log pi + completion)
        # bounds the test from above, so a pair that fails it fails the test.
        gain = step_logp[None] + completion[:, step_state, :]  # [r, s * a, h]
        gain[:, ~available.reshape(-1), :] = -np.inf
        prefilter = ((log_p_min - 2 * _SLACK) - gain.max(axis=2)).reshape(l_max + 1, n_states, n_actions)
    any_hyp = _any_over_last(n_hyp)
    pow2 = n_actions & (n_actions - 1) == 0
    shift, low_bits = n_actions.bit_length() - 1, n_actions - 1

    def expand(p_node: np.ndarray, p_state: np.ndarray, p_logp: np.ndarray, r: int) -> tuple:
        """Kept children of a chunk of prefixes (node int64[K], state int64[K], log p float[K, h]), in
        (prefix, action) order: parent node int64[m], action int64[m], state int64[m], ends bool[m] (None:
        none ends), the number that end, and their log p as rows `rows` (int64[m], None = all) of `logp`
        float[m', h]. np.take throughout: several times faster than fancy indexing on these shapes."""
        best = p_logp[:, 0].copy()  # max over hypotheses, column by column (a short-axis reduce is slow)
        for h in range(1, n_hyp):
            np.maximum(best, p_logp[:, h], out=best)
        pairs = np.flatnonzero(np.less(np.take(prefilter[r], p_state, axis=0), best[:, None]))
        if pow2:
            k_idx, a_idx = pairs >> shift, pairs & low_bits
        else:
            k_idx, a_idx = np.divmod(pairs, n_actions)
        sa = np.take(p_state, k_idx)
        sa *= n_actions
        sa += a_idx
        child_state = np.take(step_state, sa)
        child_logp = np.take(p_logp, k_idx, axis=0)
        child_logp += np.take(step_logp, sa, axis=0)
        keep = any_hyp(np.greater(child_logp, np.take(bound[r], child_state, axis=0)))
        rows = None
        if not keep.all():
            rows = np.flatnonzero(keep)
            k_idx, a_idx, child_state = np.take(k_idx, rows), np.take(a_idx, rows), np.take(child_state, rows)
        ends = np.take(absorbing, child_state)
        n_ends = int(np.count_nonzero(ends))
        return np.take(p_node, k_idx), a_idx, child_state, ends if n_ends else None, n_ends, rows, child_logp

    hint = int(min(estimate.nodes, budget // NODE_BYTES)) + 1  # address space: only what is written is memory
    parents, actions, states, depths = (_Growing(np.int32, hint), _Growing(np.int8, hint), _Growing(np.int32, hint),
                                        _Growing(np.int16, hint))
    for column, root in ((parents, -1), (actions, -1), (states, start), (depths, 0)):
        column.append(root, 1)
    n_nodes = 1
    leaf_node = _Growing(np.int64, int(min(estimate.trajectories, budget // 8)) + 1)
    spare: list[list[np.ndarray]] = []
    columns = ((np.int64, 0), (np.int64, 0), (np.float64, n_hyp))  # node, state, log p
    capacity = max(1, _BLOCK_BYTES // (8 * (n_hyp + 2)))
    leaf_logp = _Columns(n_hyp, int(min(estimate.trajectories, budget // (8 * n_hyp))) + 1)
    frontier = _Rows(columns, spare, capacity)
    frontier.append(1, (np.zeros(1, np.int64), None), (np.array([start], np.int64), None), (np.zeros((1, n_hyp)), None))
    n_threads = _threads()
    pool = None
    if n_threads > 1 and estimate.nodes >= n_threads * _MIN_ROWS_PER_THREAD:
        from concurrent.futures import ThreadPoolExecutor  # here: it imports logging, ~5 ms of start-up

        pool = ThreadPoolExecutor(max_workers=n_threads)
    try:
        for depth in range(1, l_max + 1):
            r = l_max - depth
            threaded = pool is not None and frontier.n >= n_threads * _MIN_ROWS_PER_THREAD
            nxt = _Rows(columns, spare, capacity)
            # the last level makes no frontier (unless cut-off prefixes are kept): its blocks are released
            for p_node, p_state, p_logp in frontier.drain(keep=r > 0 or include_cutoff):
                jobs = ((p_node[lo : lo + _CHUNK], p_state[lo : lo + _CHUNK], p_logp[lo : lo + _CHUNK])
                        for lo in range(0, len(p_node), _CHUNK))
                for parent, a_idx, child_state, ends, n_ends, rows, child_logp in _ordered(
                        pool if threaded else None, n_threads, expand, jobs, r):
                    m = len(parent)
                    n0 = n_nodes
                    n_nodes += m
                    parents.append(parent, m)
                    actions.append(a_idx, m)
                    states.append(child_state, m)
                    depths.append(depth, m)
                    if watch and trajectory_bytes(n_nodes, leaf_node.n, frontier.n + nxt.n + m, n_hyp) > budget:
                        check_trajectory_budget(estimate, budget, l_max=l_max, p_min=p_min, reached=n_nodes)
                    if n_ends == m:
                        leaf_node.append(np.arange(n0, n0 + m, dtype=np.int64), m)
                        leaf_logp.append(child_logp if rows is None else np.take(child_logp, rows, axis=0))
                        continue
                    if n_ends:
                        at_end, go_on = np.flatnonzero(ends), np.flatnonzero(~ends)
                        at_end_rows, go_on_rows = (at_end, go_on) if rows is None else (rows[at_end], rows[go_on])
                        leaf_node.append(at_end + n0, n_ends)
                        leaf_logp.append(np.take(child_logp, at_end_rows, axis=0))
                        nxt.append(m - n_ends, (go_on + n0, None), (child_state, go_on), (child_logp, go_on_rows))
                    else:
                        nxt.append(m, (np.arange(n0, n0 + m, dtype=np.int64), None), (child_state, None),
                                   (child_logp, rows))
            frontier = nxt
            if frontier.n == 0:
                break
    finally:
        if pool is not None:
            pool.shutdown()
    n_complete = leaf_node.n
    if include_cutoff and frontier.n:
        # after the loop `frontier` holds the prefixes still running after l_max actions, in order
        for p_node, _state, logp in frontier.drain(keep=False):
            leaf_node.append(p_node, len(p_node))
            for lo in range(0, len(logp), _CHUNK):  # transposed in cache-sized pieces
                leaf_logp.append(logp[lo : lo + _CHUNK])
    spare.clear()
    if leaf_node.n == 0:
        raise ModelError(
            f"no trajectory of at most l_max={l_max} actions reaches an absorbing cell with probability "
            f"> p_min={p_min:g} under any hypothesis; raise l_max or lower p_min"
        )
    log_p_doing = leaf_logp.finish()
    complete = np.zeros(leaf_node.n, dtype=bool)
    complete[:n_complete] = True
    return TrajectorySet(
        node_parent=parents.finish(),
        node_action=actions.finish(),
        node_state=states.finish(),
        node_depth=depths.finish(),
        leaf=leaf_node.finish(),
        complete=complete,
        log_p_doing=log_p_doing,
        l_max=l_max,
    )


def _any_over_last(n_hyp: int) -> Callable[[np.ndarray], np.ndarray]:
    """bool[..., n_hyp] -> bool[prod(...)]: whether any entry of each last-axis row is true.

    With 1, 2, 4 or 8 hypotheses a row of bools is read as one unsigned integer (one compare per row).
    """
    as_int = {1: np.uint8, 2: np.uint16, 4: np.uint32, 8: np.uint64}.get(n_hyp)
    if as_int is not None:
        return lambda mask: np.ascontiguousarray(mask).view(as_int).reshape(-1) != 0
    return lambda mask: mask.reshape(-1, n_hyp).any(axis=1)


def _ordered(pool: ThreadPoolExecutor | None, n_threads: int, fn: Callable, jobs: Iterator[tuple],
             r: int) -> Iterator[tuple]:
    """fn(*job, r) for each job in order; with a pool, a few jobs run ahead on the threads."""
    if pool is None:
        for job in jobs:
            yield fn(*job, r)
        return
    window: deque = deque()
    for job in jobs:
        window.append(pool.submit(fn, *job, r))
        if len(window) > 2 * n_threads:
            yield window.popleft().result()
    while window:
        yield window.popleft().result()


def kept_within(trajectories: TrajectorySet, settings: Sequence[tuple[int, float]]) -> list[np.ndarray]:
    """For each (l_max, p_min) of `settings`: the indices int64[m] (ascending) of the trajectories that the set
    at (l_max, p_min) keeps, for a set enumerated without include_cutoff at an l_max and p_min at most these.

    The sets are nested: the kept set is defined trajectory by trajectory (at most l_max actions, into an
    absorbing cell, some hypothesis's log P_doing > log p_min) and the pruning of prefixes is exact, so the
    set at a smaller l_max or a larger p_min is this filter of the larger set, in the same breadth-first
    order, with the same stored log probabilities. An empty result is a set `enumerate_trajectories`
    refuses as empty.
    """
    if not trajectories.complete.all():
        raise ModelError("kept_within: the set keeps trajectories cut off at l_max; enumerate that set itself")
    lengths = trajectories.lengths
    best = np.max(trajectories.log_p_doing, axis=0, initial=-np.inf)  # max over hypotheses, float[n]
    out = []
    for l_max, p_min in settings:
        if l_max > trajectories.l_max:
            raise ModelError(f"kept_within: l_max={l_max} is above the set's l_max={trajectories.l_max}")
        keep = lengths <= l_max
        keep &= best > (np.log(p_min) if p_min > 0 else -np.inf)
        out.append(np.flatnonzero(keep))
    return out
