"""Observer and showing distributions over a trajectory set (Eqs. 3 and 5, Algorithm 1 lines 7-9)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.planning import logsumexp

if TYPE_CHECKING:
    from pedirl_ros.core.trajectories import TrajectorySet
    from pedirl_ros.core.world import World

OBSERVING = ("raw", "set")
"""What P_doing(j | R) means in Eq. 3 (ModelParams.observing). "raw" (the default, the paper's Section 2.1.2
literally): prod_t P_doing(a_t | s_t, R). "set": that product renormalised over the trajectories of the kept
set that R's doer can produce (the doing demonstrator's distribution), so that a hypothesis whose doer would
mostly have taken paths the set leaves out (too long for l_max) is not favoured by short paths."""


def demonstrable(world: World, trajectories: TrajectorySet) -> np.ndarray | None:
    """bool[n_hypotheses, n_trajectories]: j can be a demonstration of R (it ends in one of R's own goals,
    World.absorbing_by_hypothesis, or is cut off at l_max); None when every trajectory can (goal reading
    "all"), which the functions below read as "no restriction"."""
    final = trajectories.node_state[trajectories.leaf]
    mask = world.absorbing_by_hypothesis[:, final] | ~trajectories.complete[None, :]
    return None if mask.all() else mask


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


def log_showing(log_p_observing: np.ndarray, alpha: float, allowed: np.ndarray | None = None) -> np.ndarray:
    """Eq. 5 / line 9: log P_showing(j | R) = alpha log P_observing(R | j) - log sum_j' (...).

    Returns float[n_hypotheses, n_trajectories], normalised over trajectories. alpha = 0 is uniform.
    allowed: bool[n_hypotheses, n_trajectories] (`demonstrable`), the trajectories R's teacher chooses
    among (the sum over j' runs over them; the others get probability 0); None = all.
    """
    if not (alpha >= 0 and np.isfinite(alpha)):
        raise ModelError(f"alpha: expected a finite number >= 0, got {alpha}")
    if alpha == 0:
        scores = np.zeros_like(log_p_observing)
    else:
        scores = alpha * log_p_observing
    # A hypothesis the prior rules out has -inf everywhere: its showing row is left uniform, not nan.
    scores = np.where(np.isneginf(scores).all(axis=1, keepdims=True), 0.0, scores)
    if allowed is not None:
        scores = np.where(allowed, scores, -np.inf)
    return scores - logsumexp(scores, axis=1, keepdims=True)


def log_doing_over_set(log_p_doing: np.ndarray, allowed: np.ndarray | None = None) -> np.ndarray:
    """P_doing(j | R) renormalised over the kept set: the doing demonstrator restricted to the set.

    float[n_hypotheses, n_trajectories], each row sums to 1. allowed: as in `log_showing` (R's doer only
    produces the trajectories that end in R's own goals); None = all.
    """
    if allowed is not None:
        log_p_doing = np.where(allowed, log_p_doing, -np.inf)
    return log_p_doing - logsumexp(log_p_doing, axis=1, keepdims=True)


def observing_likelihood(log_p_doing: np.ndarray, allowed: np.ndarray | None, observing: str) -> np.ndarray:
    """The P_doing(j | R) that Eq. 3 uses, float[n_hypotheses, n_trajectories], by OBSERVING: the raw
    product ("raw") or the doing demonstrator over the set ("set")."""
    if observing == "raw":
        return log_p_doing
    if observing == "set":
        return log_doing_over_set(log_p_doing, allowed)
    raise ModelError(f"observing: expected one of {', '.join(OBSERVING)}, got {observing!r}")
