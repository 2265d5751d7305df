"""Observer and showing distributions over a trajectory set (Eqs. 3 and 5, Algorithm 1 lines 7-9)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.params import OBSERVING as OBSERVING  # defined there, numpy-free
from pedirl_ros.core.planning import logsumexp

if TYPE_CHECKING:
    from pedirl_ros.core.trajectories import TrajectorySet
    from pedirl_ros.core.world import World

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


_BLOCK = 8192
"""Trajectories (columns) per fused block: a block of every [n_hypotheses, n_trajectories] input and its
temporaries stay in cache, so each pass below streams each full array from memory once."""


def log_observing(log_p_doing: np.ndarray, log_prior: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Eq. 3 / line 8: log P_observing(R | j), float[n_hypotheses, n_trajectories], normalised over R.

    log_p_doing: float[n_hypotheses, n_trajectories]; log_prior: float[n_hypotheses]. One fused pass;
    `out` may be log_p_doing itself (updated in place).
    """
    out = np.empty(log_p_doing.shape) if out is None else out
    for lo in range(0, log_p_doing.shape[1], _BLOCK):
        block = out[:, lo : lo + _BLOCK]
        _observing_block(log_p_doing[:, lo : lo + _BLOCK], log_prior, block)
    return out


def log_showing(log_p_observing: np.ndarray, alpha: float, allowed: np.ndarray | None = None,
                out: np.ndarray | None = None) -> np.ndarray:
    """Eq. 5 / line 9: log P_showing(j | R) = alpha log P_observing(R | j) - log sum_j' (...).

    Returns float[n_hypotheses, n_trajectories], normalised over trajectories. alpha = 0 is uniform; a
    hypothesis the prior rules out (-inf everywhere) gets a uniform row, not nan. allowed:
    bool[n_hypotheses, n_trajectories] (`demonstrable`), the trajectories R's teacher chooses among (the
    sum over j' runs over them; the others get probability 0); None = all. Without `allowed`: two fused
    passes (the normaliser, then the scores). `out` may be log_p_observing itself (in place).
    """
    _check_alpha(alpha)
    if allowed is not None:  # in `out`, with one temporary (logsumexp's)
        scores = np.empty(log_p_observing.shape) if out is None else out
        if alpha == 0:
            scores.fill(0.0)
        else:
            np.multiply(log_p_observing, alpha, out=scores)
        dead = np.maximum.reduce(scores, axis=1, initial=-np.inf) == -np.inf  # rows the prior rules out
        if dead.any():
            scores[dead] = 0.0
        np.copyto(scores, -np.inf, where=~allowed)
        scores -= logsumexp(scores, axis=1, keepdims=True)
        return scores
    n_hyp, n = log_p_observing.shape
    acc = _RowLogSumExp(n_hyp)
    for lo in range(0, n, _BLOCK):
        acc.add(log_p_observing[:, lo : lo + _BLOCK], alpha)
    return _write_showing(log_p_observing, alpha, *acc.result(), out)


def log_showing_from_doing(log_p_doing: np.ndarray, log_prior: np.ndarray, alpha: float) -> np.ndarray:
    """Eqs. 3 and 5 fused: log P_showing(j | R), float[n_hypotheses, n_trajectories], from log P_doing.

    Two blockwise passes: the first forms the observer's posterior in cache, writes it into the result
    and accumulates Eq. 5's normaliser; the second turns the result into P_showing in place. One read of
    log_p_doing, no full-size temporaries. Equal to log_showing(log_observing(log_p_doing, log_prior), alpha).

    With alpha = 1 (the default) Eq. 5's normaliser is sum_j P_observing(R | j), and the first pass has
    every P_observing(R | j) at hand already, as exp(shifted) / total: it is summed from those, with no
    second exponential. A sum is exact to rounding unless it is so small that its terms may have
    underflowed (below _LINEAR_FLOOR, e.g. a hypothesis every trajectory rules out): those rows alone are
    summed again in log space.
    """
    _check_alpha(alpha)
    n_hyp, n = log_p_doing.shape
    out = np.empty((n_hyp, n))
    scratch = np.empty((n_hyp, min(n, _BLOCK)))
    linear = np.zeros(n_hyp) if alpha == 1 else None
    acc = None if alpha == 1 else _RowLogSumExp(n_hyp)
    for lo in range(0, n, _BLOCK):
        block = _observing_block(log_p_doing[:, lo : lo + _BLOCK], log_prior, out[:, lo : lo + _BLOCK], scratch,
                                 linear)
        if acc is not None:
            acc.add(block, alpha, scratch)
    if linear is None:
        log_norm, dead = acc.result()
    else:
        with np.errstate(divide="ignore"):
            log_norm, dead = np.log(linear), np.zeros(n_hyp, dtype=bool)
        small = ~(linear >= _LINEAR_FLOOR)
        if small.any():
            rows = np.flatnonzero(small)
            again = _RowLogSumExp(len(rows))
            for lo in range(0, n, _BLOCK):
                again.add(out[rows, lo : lo + _BLOCK], 1.0)
            log_norm[rows], dead[rows] = again.result()
    return _write_showing(out, alpha, log_norm, dead, out)


_LINEAR_FLOOR = 1e-200
"""Least sum of P_observing(R | j) over j that the alpha = 1 path takes as it is. Each term below the
smallest normal double (~2.2e-308) may be lost, at most 2^31 of them (< 5e-299 in all): against a sum of at
least 1e-200 that is far below rounding."""


def _check_alpha(alpha: float) -> None:
    if not (alpha >= 0 and np.isfinite(alpha)):
        raise ModelError(f"alpha: expected a finite number >= 0, got {alpha}")


def _observing_block(log_p_doing: np.ndarray, log_prior: np.ndarray, out: np.ndarray,
                     scratch: np.ndarray | None = None, linear: np.ndarray | None = None) -> np.ndarray:
    """Eq. 3 on a block of columns: out[h, j] = log P(R_h) P_doing(j | R_h) - log sum_h' (...).

    The log-sum-exp over hypotheses is planning.logsumexp's arithmetic, step for step, in `scratch` (at
    least as wide as the block) instead of fresh temporaries. linear: float[n_hypotheses], to which
    sum_j P_observing(R_h | j) over the block is added, from the exponentials already computed (a column
    whose hypotheses are all ruled out, nan in `out`, adds nothing)."""
    np.add(log_p_doing, log_prior[:, None], out=out)
    top = np.maximum.reduce(out, axis=0)  # [block]
    finite = np.isfinite(top)
    if not finite.all():
        top[~finite] = 0.0
    shifted = np.subtract(out, top, out=None if scratch is None else scratch[:, : out.shape[1]])
    np.exp(shifted, out=shifted)
    total = np.add.reduce(shifted, axis=0)
    if linear is not None:  # total >= 1 where top is finite (its own term is exp(0)), else 0
        with np.errstate(divide="ignore"):
            inverse = np.divide(1.0, total)
        if not finite.all():
            inverse[~finite] = 0.0
        linear += shifted @ inverse
    with np.errstate(divide="ignore"):
        np.log(total, out=total)
    total += top
    out -= total
    return out


class _RowLogSumExp:
    """log sum_j exp(alpha * x[h, j]) per row, accumulated block by block (a running max per row keeps it
    stable: sums are rescaled when the max grows)."""

    def __init__(self, n_hyp: int) -> None:
        self.top = np.full(n_hyp, -np.inf)
        self.total = np.zeros(n_hyp)

    def add(self, block: np.ndarray, alpha: float, scratch: np.ndarray | None = None) -> None:
        """Adds the columns of block float[n_hyp, m]; scratch (at least as wide) is overwritten."""
        scores = np.empty_like(block) if scratch is None else scratch[:, : block.shape[1]]
        if alpha == 1:  # x * 1.0 is x: the block itself, shifted below straight into `scores`
            top = np.maximum(self.top, np.maximum.reduce(block, axis=1))
        else:
            if alpha != 0:
                np.multiply(block, alpha, out=scores)
            else:
                scores.fill(0.0)
            top = np.maximum(self.top, np.maximum.reduce(scores, axis=1))
        safe = np.where(np.isfinite(top), top, 0.0)
        with np.errstate(invalid="ignore"):
            self.total *= np.exp(self.top - safe)
        self.total[~np.isfinite(self.top)] = 0.0
        np.subtract(block if alpha == 1 else scores, safe[:, None], out=scores)
        np.exp(scores, out=scores)
        self.total += np.add.reduce(scores, axis=1)
        self.top = top

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        """(log normaliser float[n_hyp], rows that are -inf everywhere bool[n_hyp])."""
        with np.errstate(divide="ignore"):
            return np.log(self.total) + np.where(np.isfinite(self.top), self.top, 0.0), np.isneginf(self.top)


def _write_showing(source: np.ndarray, alpha: float, log_norm: np.ndarray, dead: np.ndarray,
                   out: np.ndarray | None) -> np.ndarray:
    """out[h, j] = alpha * source[h, j] - log_norm[h] (uniform on the `dead` rows, those -inf everywhere), with
    source float[n_hypotheses, n_trajectories] (P_observing, in log) and log_norm, dead float/bool[n_hypotheses]
    (`_RowLogSumExp.result`). `out` may be source itself."""
    n_hyp, n = source.shape
    out = np.empty((n_hyp, n)) if out is None else out
    uniform = -np.log(n)
    for lo in range(0, n, _BLOCK):
        block = out[:, lo : lo + _BLOCK]
        obs = source[:, lo : lo + _BLOCK]
        if alpha == 0:
            block.fill(uniform)
            continue
        if alpha != 1:  # (x * 1.0 is x)
            np.multiply(obs, alpha, out=block)
            obs = block
        with np.errstate(invalid="ignore"):  # -inf - -inf on a dead row, overwritten just below
            np.subtract(obs, log_norm[:, None], out=block)
        if dead.any():
            block[dead] = uniform
    return out


def log_doing_over_set(log_p_doing: np.ndarray, allowed: np.ndarray | None = None) -> np.ndarray:
    """P_doing(j | R) renormalised over the kept set: the doing demonstrator restricted to the set.

    float[n_hypotheses, n_trajectories], each row sums to 1 (two passes, no full-size temporaries).
    allowed: as in `log_showing` (R's doer only produces the trajectories that end in R's own goals);
    None = all.
    """
    if allowed is not None:
        log_p_doing = np.where(allowed, log_p_doing, -np.inf)
    n_hyp, n = log_p_doing.shape
    acc = _RowLogSumExp(n_hyp)
    for lo in range(0, n, _BLOCK):
        acc.add(log_p_doing[:, lo : lo + _BLOCK], 1.0)
    log_norm, _dead = acc.result()
    out = np.empty((n_hyp, n))
    for lo in range(0, n, _BLOCK):
        np.subtract(log_p_doing[:, lo : lo + _BLOCK], log_norm[:, None], out=out[:, lo : lo + _BLOCK])
    return out


def observing_likelihood(log_p_doing: np.ndarray, allowed: np.ndarray | None, observing: str) -> np.ndarray:
    """The P_doing(j | R) that Eq. 3 uses, float[n_hypotheses, n_trajectories], by OBSERVING: the raw
    product ("raw") or the doing demonstrator over the set ("set")."""
    if observing == "raw":
        return log_p_doing
    if observing == "set":
        return log_doing_over_set(log_p_doing, allowed)
    raise ModelError(f"observing: expected one of {', '.join(OBSERVING)}, got {observing!r}")
