"""The trajectory set of Algorithm 1, line 6, enumerated breadth-first over arrays.

Prefixes live in a parent-pointer tree (one int per node for parent, action, state), and the frontier is
expanded level by level in cache-sized chunks. A prefix is pruned as soon as no hypothesis can complete it
into a kept trajectory: its log probability plus the best log probability of a completion within the
remaining steps is <= log p_min for every hypothesis (this also drops prefixes that cannot reach an
absorbing cell in time). A one-number prefilter (the prefix's best hypothesis plus the best hypothesis's
completion, an upper bound) discards most (prefix, action) pairs before the per-hypothesis test, and each
trajectory that ends is tested exactly on its stored log probability. The pruning is exact: the kept set
is the one line 6 defines, in breadth-first (length, then lexicographic) order.

Levels are taken two at a time: the children of a chunk that go on are expanded again at once, in cache,
so every other level's frontier is never written to memory. Memory: the frontier lives in large blocks
that are reused level after level; the node columns and the final log P_doing are written in place from
the start (reserved at the estimate's bounds, trimmed at the end), so the peak is close to the size of
the outputs.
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
    TrajectoryEstimate,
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
"""Bytes of one storage block of frontier rows, and the least a large store reserves. Above the C
allocator's largest mmap threshold, so such memory goes back to the system as soon as it is released
(a block of the last level as soon as it has been read), and a full-size list of chunks and its
concatenation never coexist."""

_MAPPED = 4 << 20
"""Stores of this many bytes or more reserve at least _BLOCK_BYTES (see _Growing). Smaller ones are
allocated at their size: numpy asks for transparent huge pages from 4 MiB on, and a small store spread
over a large reservation would touch (and zero) a 2 MiB page for a few bytes."""

_SLACK = 1e-9
"""Prefixes are pruned against log p_min minus this margin, so that rounding in the best-completion bound
never drops a prefix of a kept trajectory; each trajectory that ends is then tested exactly on its own
log probability (the one stored in log_p_doing)."""

_MIN_ROWS_PER_THREAD = 1 << 17
"""A level is split across threads only when it has at least this many frontier prefixes per thread:
below that the hand-over costs more than the second core gives."""


def _usable_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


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


def _reserve(bound: float, cap: int) -> int:
    """Elements to reserve for a store whose final size is at most `bound` (an estimate; inf or nan when
    unknown), never more than `cap`."""
    return int(min(bound, cap)) + 1 if bound >= 0 else cap + 1


class _Growing:
    """A 1-D array appended to in place. It is allocated at `capacity`, a bound on its final size (only
    the pages written become memory), grows geometrically past it (only its used part is copied;
    ndarray.resize would zero-fill and so commit the whole new capacity), and is trimmed at the end.
    A store of _MAPPED bytes or more reserves at least _BLOCK_BYTES of address space, so that the
    allocator maps it on its own and returns it to the system when it is released (a reused heap area
    would stay in the process's memory)."""

    def __init__(self, dtype: type, capacity: int = 1 << 14) -> None:
        self.data = np.empty(self._size(max(1, capacity), np.dtype(dtype).itemsize), dtype=dtype)
        self.n = 0

    @staticmethod
    def _size(capacity: int, itemsize: int) -> int:
        return max(capacity, _BLOCK_BYTES // itemsize) if capacity * itemsize >= _MAPPED else capacity

    def _room(self, count: int) -> None:
        if self.n + count > len(self.data):
            size = self._size(max(2 * len(self.data), self.n + count), self.data.itemsize)
            grown = np.empty(size, dtype=self.data.dtype)
            grown[: self.n] = self.data[: self.n]
            self.data = grown

    def append(self, values: np.ndarray | int, count: int) -> None:
        self._room(count)
        self.data[self.n : self.n + count] = values
        self.n += count

    def append_plus(self, values: np.ndarray, offset: int) -> None:
        """Appends values + offset (computed in place)."""
        count = len(values)
        self._room(count)
        np.add(values, offset, out=self.data[self.n : self.n + count], casting="unsafe")
        self.n += count

    def finish(self) -> np.ndarray:
        """The used part, trimmed in place (shrinking realloc: nothing is copied or zero-filled)."""
        self.data.resize(self.n, refcheck=False)
        return self.data


class _Columns:
    """A float[n_rows, n] array filled column by column (e.g. the log P_doing of the kept trajectories).

    Its rows are reserved `capacity` columns apart, a bound on n (address space: only the pages written
    become memory; _MAPPED bytes or more is at least _BLOCK_BYTES, mapped on its own), it grows by copying past
    that, and at the end each row is moved down to its place and the allocation trimmed in place
    (shrinking realloc: nothing is zero-filled)."""

    def __init__(self, n_rows: int, capacity: int) -> None:
        self.data = np.empty((n_rows, self._size(n_rows, max(1, capacity))))
        self.n = 0

    @staticmethod
    def _size(n_rows: int, capacity: int) -> int:
        return max(capacity, _BLOCK_BYTES // (8 * n_rows)) if capacity * n_rows * 8 >= _MAPPED else capacity

    def _room(self, m: int) -> None:
        if self.n + m > self.data.shape[1]:
            grown = np.empty((len(self.data), self._size(len(self.data), max(2 * self.data.shape[1], self.n + m))))
            grown[:, : self.n] = self.data[:, : self.n]
            self.data = grown

    def append(self, rows: np.ndarray) -> None:
        """rows: float[m, n_rows], m new columns (written transposed)."""
        m = len(rows)
        self._room(m)
        self.data[:, self.n : self.n + m] = rows.T
        self.n += m

    def insert(self, at: int, other: _Columns) -> None:
        """Puts other's columns before column `at` (at = n: after the last)."""
        k = other.n
        self._room(k)
        if at < self.n:  # (numpy copies an overlapping range safely)
            self.data[:, at + k : self.n + k] = self.data[:, at : self.n]
        self.data[:, at : at + k] = other.data[:, :k]
        self.n += k

    def finish(self) -> np.ndarray:
        n_rows, width = self.data.shape
        n = self.n
        if n < width:
            flat = self.data.reshape(-1)
            for h in range(1, n_rows):  # each destination lies before its source (overlaps are copied safely)
                flat[h * n : (h + 1) * n] = flat[h * width : h * width + n]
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

    log_pi: float[n_hypotheses, n_states, n_actions]. Returns float[n_hypotheses, l_max + 1, n_states]:
    entry [h, r, s] is the max over action sequences of at most r actions from s that end on entering an
    absorbing cell (or, with include_cutoff, that also may stop after exactly r actions) of their log
    probability under hypothesis h; -inf if none. (The enumeration and the belief planner gather rows of
    it per state with the hypotheses last, so they transpose it once to [r, s, h]: a copy of a few
    kilobytes, against gathers that would otherwise be strided on every level.)
    """
    available = world.next_state >= 0  # [s, a]
    nxt = np.where(available, world.next_state, 0)
    ends = world.absorbing[nxt] & available
    table = np.empty((log_pi.shape[0], l_max + 1, world.n_states))
    table[:, 0] = 0.0 if include_cutoff else -np.inf
    for r in range(1, l_max + 1):
        cont = np.where(ends, 0.0, table[:, r - 1][:, nxt])  # [h, s, a]
        with np.errstate(invalid="ignore"):
            table[:, r] = np.max(np.where(available, log_pi + cont, -np.inf), axis=2)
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
    threads: int | None = None,
    completion: np.ndarray | None = None,
    estimate: TrajectoryEstimate | None = None,
) -> TrajectorySet:
    """Algorithm 1, line 6: every trajectory from the start of at most l_max actions that some
    hypothesis's doing policy gives probability > p_min.

    threads: threads for large levels, at most the cores this process may use (default 1: on the 2-core
    machine measured, a second thread was no faster than one in any series, idle or loaded, and took
    half again as much CPU; docs/benchmarks.md). The set does not depend on it.

    completion: float[n_hypotheses, l_max + 1, n_states], `best_completion(world, log_pi, l_max,
    include_cutoff)` with the absorbing states set to 0, and estimate: `estimate_trajectory_set` of it for
    these arguments, if the caller computed them already (core.planner_choice): not computed again.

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
    # [r, s, h]: the loops below gather one row of hypotheses per (r, state)
    given = completion is not None
    if completion is None:
        completion = best_completion(world, log_pi, l_max, include_cutoff)
    completion = np.ascontiguousarray(completion.transpose(1, 2, 0))
    completion[:, absorbing, :] = 0.0  # a prefix that has just ended needs no completion (given: 0 already)
    budget = LIMITS.trajectory_bytes if max_bytes is None else float(max_bytes)
    if estimate is None or not given:
        estimate = estimate_trajectory_set(world.next_state, absorbing, start, log_pi, completion.transpose(2, 0, 1),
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

    def expand(p_state: np.ndarray, p_logp: np.ndarray, r: int) -> tuple:
        """Kept children of K prefixes (state int64[K], log p float[K, h]) with r actions left after them,
        in (prefix, action) order: their prefix (index into the K) int64[m], action int64[m], state
        int64[m]; then where the ones that end and the ones that go on are (_split); then their log p,
        the rows `rows` (int64[m], None = all) of float[m', h]. ndarray.take throughout, several times faster
        than fancy indexing on these shapes, with mode="clip": every index is in range by construction, and
        the default "raise" checks each one (a quarter slower on these rows)."""
        best = p_logp[:, 0].copy()  # max over hypotheses, column by column (a short-axis reduce is slow)
        for h in range(1, n_hyp):
            np.maximum(best, p_logp[:, h], out=best)
        pairs = np.flatnonzero(np.less(prefilter[r].take(p_state, axis=0, mode="clip"), best[:, None]))
        if pow2:
            k_idx, a_idx = pairs >> shift, pairs & low_bits
        else:
            k_idx, a_idx = np.divmod(pairs, n_actions)
        sa = p_state.take(k_idx, mode="clip")
        sa *= n_actions
        sa += a_idx
        child_state = step_state.take(sa, mode="clip")
        child_logp = p_logp.take(k_idx, axis=0, mode="clip")
        child_logp += step_logp.take(sa, axis=0, mode="clip")
        keep = any_hyp(np.greater(child_logp, bound[r].take(child_state, axis=0, mode="clip")))
        rows = None
        if not keep.all():
            rows = np.flatnonzero(keep)
            k_idx, a_idx = k_idx.take(rows, mode="clip"), a_idx.take(rows, mode="clip")
            child_state = child_state.take(rows, mode="clip")
        ends = absorbing.take(child_state, mode="clip")
        n_ends = int(np.count_nonzero(ends))
        return k_idx, a_idx, child_state, *_split(ends, n_ends, rows), child_logp

    def job(p_state: np.ndarray, p_logp: np.ndarray, r: int, pair: bool) -> tuple:
        """The children of a chunk (expand) and, for a pair of levels, the children of those that go on."""
        first = expand(p_state, p_logp, r)
        go_on = first[4]
        if not pair or go_on is None:
            return first, None
        (pos, rows), child_state, child_logp = go_on, first[2], first[5]
        return first, expand(child_state if pos is None else child_state.take(pos, mode="clip"),
                             child_logp if rows is None else child_logp.take(rows, axis=0, mode="clip"), r - 1)

    cap = int(min(budget, 1 << 50) // (8 * n_hyp))  # no store is reserved beyond what the budget allows
    hint = _reserve(estimate.nodes, cap)
    parents, actions, states, depths = (_Growing(np.int32, hint), _Growing(np.int8, hint), _Growing(np.int32, hint),
                                        _Growing(np.int16, hint))
    for column, root in ((parents, -1), (actions, -1), (states, start), (depths, 0)):
        column.append(root, 1)
    n_nodes = 1
    leaf_node = _Growing(np.int64, _reserve(estimate.trajectories, cap))
    cut_node = _Growing(np.int64, _reserve(estimate.cutoff, cap) if include_cutoff else 1)
    # log P_doing of the kept trajectories, in their order: those that end, by length (a level whose
    # trajectories are found while the next level's are is written on the side and moved in after), then
    # those cut off at l_max (written on the side throughout)
    leaf_logp = _Columns(n_hyp, _reserve(estimate.trajectories, cap))
    cut_logp = _Columns(n_hyp, _reserve(estimate.cutoff, cap) if include_cutoff else 1)
    spare: list[list[np.ndarray]] = []
    columns = ((np.int64, 0), (np.int64, 0), (np.float64, n_hyp))  # node, state, log p
    capacity = max(1, _BLOCK_BYTES // (8 * (n_hyp + 2)))
    frontier = _Rows(columns, spare, capacity)
    frontier.append(1, (np.zeros(1, np.int64), None), (np.array([start], np.int64), None), (np.zeros((1, n_hyp)), None))
    frontier_base = 0  # added to the frontier's node column (the second level of a pair numbers its nodes from 0)
    # Levels are taken two at a time (the last two, then the two before, ...): the children of a chunk are
    # expanded again at once, in cache, so every other level's frontier is never stored.
    steps = [(d - 1, True) for d in range(l_max, 1, -2)][::-1]
    if l_max % 2:
        steps.insert(0, (1, False))
    n_threads = 1 if threads is None else max(1, min(int(threads), _usable_cores()))
    pool = None
    if n_threads > 1 and estimate.nodes >= n_threads * _MIN_ROWS_PER_THREAD:
        from concurrent.futures import ThreadPoolExecutor  # here: it imports logging, ~5 ms of start-up

        pool = ThreadPoolExecutor(max_workers=n_threads)

    def store(out: tuple, depth: int, ids: np.ndarray | int, leaves: _Growing, logp_to: _Columns,
              nxt: _Rows | None, cut: _Growing) -> None:
        """One level's children `out` (from expand), numbered ids (int64[m], or from an int on): those
        that end to `leaves` and their log p to `logp_to`, those that go on to `nxt` (None: they
        have been expanded already), or, after l_max actions (include_cutoff), to `cut` and the cut-off
        segment."""
        _k, _a, child_state, at_end, go_on, child_logp = out
        m = len(child_state)
        if isinstance(ids, int):
            ids = np.arange(ids, ids + m, dtype=np.int64)
        if at_end is not None:
            pos, rows = at_end
            leaves.append(ids if pos is None else ids.take(pos, mode="clip"), m if pos is None else len(pos))
            logp_to.append(child_logp if rows is None else child_logp.take(rows, axis=0, mode="clip"))
        if go_on is not None and (nxt is not None or depth == l_max):
            pos, rows = go_on
            g = m if pos is None else len(pos)
            g_ids = ids if pos is None else ids.take(pos, mode="clip")
            if depth == l_max:  # still running after l_max actions: kept as cut off (include_cutoff)
                cut.append(g_ids, g)
                cut_logp.append(child_logp if rows is None else child_logp.take(rows, axis=0, mode="clip"))
            else:
                nxt.append(g, (g_ids, None), (child_state, pos), (child_logp, rows))

    try:
        for depth, pair in steps:
            r = l_max - depth
            threaded = pool is not None and frontier.n >= n_threads * _MIN_ROWS_PER_THREAD
            nxt = _Rows(columns, spare, capacity)
            if pair:  # the second level's nodes, numbered from 0, are appended once the first level is complete
                size = _reserve(estimate.by_depth[depth + 1][0], cap)
                second = (_Growing(np.int32, size), _Growing(np.int8, size), _Growing(np.int32, size))
                second_leaves, second_cut = _Growing(np.int64, size), _Growing(np.int64, size if include_cutoff else 1)
                # where the estimate says the first level ends nothing (e.g. by the grid's parity), the second
                # level's log p go straight into place and any of the first level's are moved in before them
                direct = estimate.by_depth[depth][1] == 0
                side = _Columns(n_hyp, _CHUNK if direct else _reserve(estimate.by_depth[depth + 1][1], cap))
                first_logp, second_logp = (side, leaf_logp) if direct else (leaf_logp, side)
                at = leaf_logp.n
            last = depth + pair == l_max  # makes no frontier: the blocks read are released
            for block_node, block_state, block_logp in frontier.drain(keep=not last):
                if frontier_base:
                    block_node = block_node + frontier_base
                jobs = ((block_node[lo : lo + _CHUNK], block_state[lo : lo + _CHUNK], block_logp[lo : lo + _CHUNK])
                        for lo in range(0, len(block_node), _CHUNK))
                for p_node, (first, kids) in _ordered(pool if threaded else None, n_threads, job, jobs, r, pair):
                    k_idx, a_idx, child_state = first[:3]
                    m = len(k_idx)
                    n0 = n_nodes
                    n_nodes += m
                    parents.append(p_node.take(k_idx, mode="clip"), m)
                    actions.append(a_idx, m)
                    states.append(child_state, m)
                    depths.append(depth, m)
                    if pair:
                        store(first, depth, n0, leaf_node, first_logp, None, cut_node)
                    else:
                        store(first, depth, n0, leaf_node, leaf_logp, nxt, cut_node)
                    if kids is not None:  # the second level: its parents are the first level's that go on
                        pos = first[4][0]
                        k2, a2, s2 = kids[:3]
                        m2 = len(k2)
                        t0 = second[0].n
                        p2 = k2 + n0 if pos is None else pos.take(k2, mode="clip") + n0
                        for column, values in zip(second, (p2, a2, s2), strict=True):
                            column.append(values, m2)
                        store(kids, depth + 1, t0, second_leaves, second_logp, nxt, second_cut)
                    if watch and trajectory_bytes(n_nodes + (second[0].n if pair else 0),
                                                  leaf_node.n + cut_node.n + (second_leaves.n if pair else 0),
                                                  frontier.n + nxt.n, n_hyp) > budget:
                        check_trajectory_budget(estimate, budget, l_max=l_max, p_min=p_min, reached=n_nodes)
            frontier_base = 0
            if pair:
                base, n2 = n_nodes, second[0].n
                for column, values in zip((parents, actions, states), second, strict=True):
                    column.append(values.data[:n2], n2)
                depths.append(depth + 1, n2)
                n_nodes += n2
                leaf_node.append_plus(second_leaves.data[: second_leaves.n], base)
                cut_node.append_plus(second_cut.data[: second_cut.n], base)
                frontier_base = base
                leaf_logp.insert(at if direct else leaf_logp.n, side)
                del second, second_leaves, second_cut, side, first_logp, second_logp
            frontier = nxt
            if frontier.n == 0:
                break
    finally:
        if pool is not None:
            pool.shutdown()
    spare.clear()
    n_complete = leaf_node.n
    leaf_node.append(cut_node.data[: cut_node.n], cut_node.n)
    if leaf_node.n == 0:
        raise ModelError(
            f"no trajectory of at most l_max={l_max} actions reaches an absorbing cell with probability "
            f"> p_min={p_min:g} under any hypothesis; raise l_max or lower p_min"
        )
    leaf_logp.insert(leaf_logp.n, cut_logp)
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


def _split(ends: np.ndarray, n_ends: int, rows: np.ndarray | None) -> tuple:
    """Where, among m children (ends bool[m], n_ends of them true; their log p rows `rows` of the
    children's array, None = all), the ones that end and the ones that go on are: for each, None when
    there are none, else (positions int64[k] or None = all, their log p rows or None = all)."""
    if n_ends == 0:
        return None, (None, rows)
    if n_ends == len(ends):
        return (None, rows), None
    at_end, go_on = np.flatnonzero(ends), np.flatnonzero(~ends)
    return ((at_end, at_end if rows is None else rows.take(at_end, mode="clip")),
            (go_on, go_on if rows is None else rows.take(go_on, mode="clip")))


def _ordered(pool: ThreadPoolExecutor | None, n_threads: int, fn: Callable, jobs: Iterator[tuple],
             *args: object) -> Iterator[tuple]:
    """(tag, fn(*job, *args)) for each (tag, *job) of jobs, in order; with a pool, a few jobs run ahead on
    the threads."""
    if pool is None:
        for tag, *job in jobs:
            yield tag, fn(*job, *args)
        return
    window: deque = deque()
    for tag, *job in jobs:
        window.append((tag, pool.submit(fn, *job, *args)))
        if len(window) > 2 * n_threads:
            done_tag, fut = window.popleft()
            yield done_tag, fut.result()
    while window:
        done_tag, fut = window.popleft()
        yield done_tag, fut.result()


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
