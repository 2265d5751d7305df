"""Legibility of a demonstration from the observer's posterior over time (Dragan, Lee & Srinivasa 2013).

Discrete adaptation: `p_true` is P(R* | first t steps) for t = 1..T (the posterior after each action).
"""

from __future__ import annotations

import numpy as np

from pedirl_ros.core.planning import value_iteration
from pedirl_ros.core.world import World


def legibility(p_true: np.ndarray) -> float:
    """sum_t f(t) P(R* | first t steps) / sum_t f(t) with f(t) = T - t, t = 1..T.

    p_true: float[T]. f(T) = 0, so the final step carries no weight; with T = 1 the only step is used.
    Early confidence counts most.
    """
    p_true = np.asarray(p_true, dtype=float)
    n = len(p_true)
    if n == 0:
        return float("nan")
    if n == 1:
        return float(p_true[0])
    weights, total = _weights(n)
    return float(np.dot(weights, p_true) / total)


_WEIGHTS: dict[int, tuple[np.ndarray, np.float64]] = {}


def _weights(n: int) -> tuple[np.ndarray, np.float64]:
    """f(t) = T - t for t = 1..T, float[T], and its sum (kept for the lengths seen, up to 4096 of them)."""
    hit = _WEIGHTS.get(n)
    if hit is None:
        weights = n - np.arange(1, n + 1, dtype=float)
        weights.setflags(write=False)
        hit = (weights, weights.sum())
        if len(_WEIGHTS) < 4096:
            _WEIGHTS[n] = hit
    return hit


def steps_to_threshold(p_true: np.ndarray, threshold: float = 0.8) -> int | None:
    """The first step t (1-based) after which P(R*) stays >= threshold to the end; None if never."""
    values = np.asarray(p_true, dtype=float).tolist()
    if not values or values[-1] < threshold:
        return None
    for t in range(len(values) - 1, -1, -1):
        if values[t] < threshold:
            return t + 2
    return 1


def path_return(world: World, hypothesis: int, states: np.ndarray, discount: float | None = None) -> float:
    """Discounted reward of a path (states[0] the start, each later state entered) under one hypothesis."""
    discount = world.discount if discount is None else discount
    entered = np.asarray(states[1:], dtype=np.int64)
    return float(np.sum(world.reward[hypothesis, entered] * _powers(discount, len(entered))))


_POWERS: dict[tuple[float, int], np.ndarray] = {}


def _powers(discount: float, n: int) -> np.ndarray:
    """discount ** [0, 1, ..., n - 1], float[n] (kept for the lengths seen, up to 4096 of them)."""
    key = (discount, n)
    hit = _POWERS.get(key)
    if hit is None:
        hit = discount ** np.arange(n)
        hit.setflags(write=False)
        if len(_POWERS) < 4096:
            _POWERS[key] = hit
    return hit


def relative_cost(world: World, hypothesis: int, states: np.ndarray, discount: float | None = None,
                  *, q: np.ndarray | None = None) -> float:
    """How much return the path gives up against the optimal path under R*, relative to it:
    (V*(start) - G(path)) / |V*(start)|, 0 for an optimal path (V* = 0 gives the plain difference).

    q: float[n_hypotheses, n_states, n_actions], Q* for the same discount, when the caller has it
    (saves one value iteration per path when many paths are scored).
    """
    q = value_iteration(world, discount=discount) if q is None else q
    optimal = float(np.max(q[hypothesis, int(states[0])]))
    achieved = path_return(world, hypothesis, states, discount)
    return (optimal - achieved) / abs(optimal) if optimal != 0 else optimal - achieved


def length_ratio(world: World, states: np.ndarray) -> float:
    """Path length over the fewest actions from its start to an absorbing cell (1 = shortest)."""
    shortest = world.distance_from(int(states[0]))
    return (len(states) - 1) / shortest if shortest > 0 else float("nan")
