"""A small box-constrained optimiser: projected BFGS with Armijo backtracking (MLIRL's maximiser).

For a handful of variables with a cheap analytic gradient; `minimize_box` says why it is not scipy's
L-BFGS-B.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


def projected_gradient_norm(grad: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """|gradient of L| with components that push out of the box at an active bound zeroed."""
    g = grad.copy()
    g[(w <= lo + 1e-9) & (g < 0)] = 0.0
    g[(w >= hi - 1e-9) & (g > 0)] = 0.0
    return float(np.linalg.norm(g))


@dataclass(frozen=True)
class Optimum:
    """The result of `minimize_box`: x float[n], f(x), iterations, function evaluations, converged."""

    x: np.ndarray
    f: float
    iterations: int
    evaluations: int
    converged: bool


def minimize_box(
    fun: Callable[[np.ndarray], tuple[float, np.ndarray]],
    x0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    *,
    gtol: float = 1e-6,
    ftol: float = 1e-8,
    max_iter: int = 200,
) -> Optimum:
    """Minimise a smooth f(x) over the box lo <= x <= hi: projected BFGS with Armijo backtracking.

    fun returns (f, gradient). Converged: the projected gradient norm is <= gtol, or f improved by less
    than ftol * max(1, |f|) on two iterations in a row (a flat ridge). The quasi-Newton direction uses only
    the free variables (those not held at a bound by the gradient) and is reset when that set changes.
    Written here, rather than using scipy's L-BFGS-B, because for a handful of weights the latter's
    per-iteration overhead (BLAS threads) is ten times the cost of a likelihood evaluation.
    """
    x = np.clip(np.asarray(x0, dtype=float), lo, hi)
    f, g = fun(x)
    n_eval = 1
    inv_h = np.eye(len(x))
    prev_free: np.ndarray | None = None
    flat = 0
    for it in range(1, max_iter + 1):
        at_lo = (x <= lo) & (g > 0)
        at_hi = (x >= hi) & (g < 0)
        free = ~(at_lo | at_hi) & (lo < hi)
        pg = np.where(free, g, 0.0)
        if np.linalg.norm(pg) <= gtol:
            return Optimum(x, f, it - 1, n_eval, True)
        if prev_free is None or not np.array_equal(free, prev_free):
            inv_h = np.eye(len(x))
        prev_free = free
        d = np.zeros_like(x)
        sub = inv_h[np.ix_(free, free)]
        d[free] = -sub @ g[free]
        if d @ g >= 0:
            inv_h = np.eye(len(x))
            d = -pg
        t = 1.0
        for _ in range(40):
            x_new = np.clip(x + t * d, lo, hi)
            f_new, g_new = fun(x_new)
            n_eval += 1
            if f_new <= f + 1e-4 * float(g @ (x_new - x)):
                break
            t *= 0.5
        else:  # no decrease at any step: at the limit of floating point on a flat ridge (or a failure)
            return Optimum(x, f, it, n_eval, bool(abs(f) <= 1e-6 or np.linalg.norm(pg) <= 1e-4))
        s, y = x_new - x, g_new - g
        sy = float(s @ y)
        if sy > 1e-12:
            rho = 1.0 / sy
            eye = np.eye(len(x))
            inv_h = (eye - rho * np.outer(s, y)) @ inv_h @ (eye - rho * np.outer(y, s)) + rho * np.outer(s, s)
        flat = flat + 1 if abs(f - f_new) <= ftol * max(1.0, abs(f)) else 0
        x, f, g = x_new, f_new, g_new
        if flat >= 2:
            return Optimum(x, f, it, n_eval, True)
    return Optimum(x, f, max_iter, n_eval, False)
