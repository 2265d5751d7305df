"""Value iteration over every hypothesis at once, and the Boltzmann "doing" policy (Eq. 2).

The paper's lambda divides Q* and lambda -> 0 is greedy, so it is a *temperature* (larger = more
random), whatever the paper calls it. The API says `temperature`; configs and the CLI say `lambda`.
"""

from __future__ import annotations

import math

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.world import World


def absorbing_rows(world: World, n_rows: int) -> np.ndarray:
    """bool[n_rows, n_states]: the cells that end the episode for each row of a reward array.

    Rows are the world's hypotheses (its goal reading, `World.absorbing_by_hypothesis`) when there are as many;
    any other reward array (e.g. one learned by MLIRL) ends on every absorbing cell.
    """
    if n_rows == world.n_hypotheses:
        return world.absorbing_by_hypothesis
    return np.broadcast_to(world.absorbing, (n_rows, world.n_states))


def q_backup(world: World, reward: np.ndarray, value: np.ndarray, discount: float) -> np.ndarray:
    """One Bellman backup: Q[h, s, a] = R[h, s'] + discount * V[h, s'] (V = 0 past an s' absorbing under h).

    reward, value: float[n_hypotheses, n_states]. Returns float[n_hypotheses, n_states, n_actions],
    -inf where the action is unavailable.
    """
    available = world.next_state >= 0
    nxt = np.where(available, world.next_state, 0)
    continuation = np.where(absorbing_rows(world, value.shape[0]), 0.0, value)
    q = reward[:, nxt] + discount * continuation[:, nxt]
    return np.where(available[None], q, -np.inf)


def value_iteration(
    world: World,
    reward: np.ndarray | None = None,
    *,
    discount: float | None = None,
    tol: float = 1e-10,
    max_iter: int = 100_000,
) -> np.ndarray:
    """Optimal action values Q*[h, s, a] for every hypothesis (Section 2.1.1), -inf where unavailable.

    reward: float[n_hypotheses, n_states] (default: the world's). Rows of absorbing states are -inf:
    no action is taken there. Which cells are absorbing for each hypothesis follows the world's goal reading
    (`World.absorbing_by_hypothesis`): under "own", another hypothesis's goal is an ordinary cell whose Q* is
    finite. With discount 1 the iteration stops at `max_iter` if it does not settle.
    """
    reward = world.reward if reward is None else np.asarray(reward, dtype=float)
    discount = world.discount if discount is None else float(discount)
    if not 0.0 <= discount <= 1.0:
        raise ModelError(f"discount: expected a number in [0, 1], got {discount}")
    n_hyp, n_states = reward.shape
    available = world.next_state >= 0
    nxt = np.where(available, world.next_state, 0)  # [s, a]
    ends = absorbing_rows(world, n_hyp)  # [h, s]: the goal reading
    runs = ~ends.all(axis=0)  # states some hypothesis acts in
    # Predecessors of each state s' as (s, a) pairs, CSR by s': only they can change when V[s'] changes.
    src, act = np.nonzero(available)
    dst = world.next_state[src, act]
    by_dst = np.argsort(dst, kind="stable")
    pred_src = src[by_dst]
    pred_start = np.searchsorted(dst[by_dst], np.arange(n_states + 1))
    # the same as a padded table [s', most predecessors], n_states (a spare slot) where a state has fewer
    in_degree = np.diff(pred_start)
    preds = np.full((n_states, max(1, int(in_degree.max(initial=0)))), n_states, dtype=np.int64)
    preds[dst[by_dst], np.arange(len(by_dst)) - np.repeat(pred_start[:-1], in_degree)] = pred_src
    runs_pad = np.r_[runs, False]
    # State-major [s, h] layout: a backup gathers whole rows of n_hypotheses values. The value of a state
    # absorbing under h stays 0, so it is its own continuation (no mask per backup).
    r_next = np.where(available[:, :, None], reward.T[nxt], -np.inf)  # [s, a, h]: R[h, s'], -inf if unavailable
    ends_t = np.ascontiguousarray(ends.T)  # [s, h]
    value = np.zeros((n_states, n_hyp))
    propagated = np.zeros((n_states, n_hyp))  # the value each state's predecessors last saw change
    active = np.flatnonzero(runs)
    for _ in range(max_iter):
        # Bellman backup of the active states only (asynchronous value iteration on a changed set: a
        # state's backup changes only when a successor's value did, so the others are skipped).
        q = value[nxt[active]]  # [k, a, h]
        q *= discount
        q += r_next[active]
        best = q.max(axis=1)  # [k, h]
        best[~np.isfinite(best) | ends_t[active]] = 0.0
        value[active] = best
        changed = np.abs(best - propagated[active]).max(axis=1) > tol
        moved = active[changed]
        propagated[moved] = value[moved]
        if not len(moved):
            break
        # the predecessors, each once, in order (a mask, not np.unique: that imports numpy.ma, ~40 ms of
        # start-up for every command that plans)
        marked = np.zeros(n_states + 1, dtype=bool)
        marked[preds[moved]] = True
        active = np.flatnonzero(marked & runs_pad)
        if not len(active):
            break
    q = q_backup(world, reward, np.ascontiguousarray(value.T), discount)
    q[ends] = -np.inf
    return q


def log_softmax(scores: np.ndarray, axis: int = -1) -> np.ndarray:
    """log softmax along `axis`, with -inf entries (unavailable) kept at -inf and all -inf rows all -inf."""
    top = np.max(scores, axis=axis, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    shifted = scores - top
    with np.errstate(divide="ignore", invalid="ignore"):
        log_norm = np.log(np.sum(np.exp(shifted), axis=axis, keepdims=True))
        out = shifted - log_norm
    return np.where(np.isfinite(scores), out, -np.inf)


def doing_log_policy(q: np.ndarray, temperature: float) -> np.ndarray:
    """Boltzmann policy of Eq. 2 in log space: log P_doing(a | s, R) = log softmax(Q*(s, a) / temperature).

    q: float[n_hypotheses, n_states, n_actions]. Returns the same shape; -inf for unavailable actions
    and for every action of an absorbing state.
    """
    if not (temperature > 0 and np.isfinite(temperature)):
        raise ModelError(f"lambda (temperature): expected a finite number > 0, got {temperature}")
    return log_softmax(q / temperature, axis=2)


def logsumexp(values: np.ndarray, axis: int | None = None, keepdims: bool = False) -> np.ndarray:
    """Stable log(sum(exp(values))) that returns -inf (not nan) for all -inf slices.

    Written with ufunc reduces and in-place temporaries: several times faster than the obvious
    max/exp/sum/log chain on the short hypothesis axis, which every posterior goes through.
    """
    values = np.asarray(values, dtype=float)
    if axis is None:
        values, axis = values.reshape(-1), 0
    if values.ndim == 1 and values.size and axis in (0, -1):
        # one short vector (a posterior, once per observed step): three numpy calls instead of eight
        top = float(np.maximum.reduce(values))
        shift = top if math.isfinite(top) else 0.0
        total = float(np.add.reduce(np.exp(values - shift)))
        result = np.float64(math.log(total) + shift if total > 0 else (-np.inf if total == 0 else np.nan))
        return np.array([result]) if keepdims else result
    top = np.maximum.reduce(values, axis=axis, keepdims=True)
    top[~np.isfinite(top)] = 0.0
    shifted = values - top
    np.exp(shifted, out=shifted)
    total = np.add.reduce(shifted, axis=axis, keepdims=True)
    with np.errstate(divide="ignore"):
        np.log(total, out=total)
    total += top
    return total if keepdims else np.squeeze(total, axis=axis)
