"""Observer and showing distributions over a trajectory set (Eqs. 3 and 5, Algorithm 1 lines 7-9)."""

from __future__ import annotations

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.planning import logsumexp


def log_prior_from(prior: np.ndarray | None, n_hypotheses: int) -> np.ndarray:
    """Normalised log prior float[n_hypotheses] from probabilities (None = uniform, as in the paper)."""
    if prior is None:
        return np.full(n_hypotheses, -np.log(n_hypotheses))
    p = np.asarray(prior, dtype=float)
    if p.shape != (n_hypotheses,):
        raise ModelError(f"prior: expected {n_hypotheses} probabilities, got shape {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p < 0) or p.sum() <= 0:
        raise ModelError(f"prior: expected non-negative finite weights with a positive sum, got {p.tolist()}")
    with np.errstate(divide="ignore"):
        return np.log(p / p.sum())


def log_observing(log_p_doing: np.ndarray, log_prior: np.ndarray) -> np.ndarray:
    """Eq. 3 / line 8: log P_observing(R | j), float[n_hypotheses, n_trajectories], normalised over R.

    log_p_doing: float[n_hypotheses, n_trajectories]; log_prior: float[n_hypotheses].
    """
    joint = log_p_doing + log_prior[:, None]
    return joint - logsumexp(joint, axis=0, keepdims=True)


def log_showing(log_p_observing: np.ndarray, alpha: float) -> np.ndarray:
    """Eq. 5 / line 9: log P_showing(j | R) = alpha log P_observing(R | j) - log sum_j' (...).

    Returns float[n_hypotheses, n_trajectories], normalised over trajectories. alpha = 0 is uniform.
    """
    if not (alpha >= 0 and np.isfinite(alpha)):
        raise ModelError(f"alpha: expected a finite number >= 0, got {alpha}")
    if alpha == 0:
        scores = np.zeros_like(log_p_observing)
    else:
        scores = alpha * log_p_observing
    # A hypothesis the prior rules out has -inf everywhere: its showing row is left uniform, not nan.
    scores = np.where(np.isneginf(scores).all(axis=1, keepdims=True), 0.0, scores)
    return scores - logsumexp(scores, axis=1, keepdims=True)


def log_doing_over_set(log_p_doing: np.ndarray) -> np.ndarray:
    """P_doing(j | R) renormalised over the kept set: the doing demonstrator restricted to the set.

    float[n_hypotheses, n_trajectories], each row sums to 1.
    """
    return log_p_doing - logsumexp(log_p_doing, axis=1, keepdims=True)
