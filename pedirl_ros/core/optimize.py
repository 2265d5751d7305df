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


GOLDEN = 0.5 * (3.0 - 5.0**0.5)
"""The golden-section fraction, 0.381966...: the share of the larger part taken by a golden step."""


def minimize_scalar_bounded(fun: Callable[[float], float], lo: float, hi: float, *, xatol: float = 1e-5,
                            max_evaluations: int = 500) -> tuple[float, float]:
    """(x, fun(x)) at a local minimum of `fun` on [lo, hi]: Brent's method (R. P. Brent, Algorithms for
    Minimization without Derivatives, 1973, ch. 5), golden-section steps safeguarding parabolic ones, to
    within about `xatol` of the minimiser. For the fit's one-dimensional refinements, so that the command
    line need not import scipy.optimize for them. A non-finite value is treated as worse than every finite
    one (a parabola through it is never taken)."""
    if not lo < hi:
        raise ValueError(f"minimize_scalar_bounded: expected lo < hi, got {lo!r}, {hi!r}")
    sqrt_eps = float(np.sqrt(np.finfo(float).eps))
    a, b = float(lo), float(hi)
    x = w = v = a + GOLDEN * (b - a)
    fx = fw = fv = _finite_or_inf(fun(x))
    step = previous = 0.0  # this step and the one before it
    for _ in range(max_evaluations - 1):
        middle = 0.5 * (a + b)
        tol = sqrt_eps * abs(x) + xatol / 3.0
        if abs(x - middle) <= 2.0 * tol - 0.5 * (b - a):
            break
        golden = True
        if abs(previous) > tol:
            # the parabola through (x, fx), (w, fw), (v, fv): its vertex is x + p / q
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            before, previous = previous, step
            # taken only if it moves less than half the step before last and lands inside (a, b)
            if abs(p) < abs(0.5 * q * before) and q * (a - x) < p < q * (b - x):
                step = p / q
                if (x + step) - a < 2.0 * tol or b - (x + step) < 2.0 * tol:
                    step = tol if x < middle else -tol
                golden = False
        if golden:
            previous = (b - x) if x < middle else (a - x)
            step = GOLDEN * previous
        u = x + (step if abs(step) >= tol else (tol if step > 0 else -tol))
        fu = _finite_or_inf(fun(u))
        if fu <= fx:
            if u < x:
                b = x
            else:
                a = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    return x, fx


def _finite_or_inf(value: float) -> float:
    value = float(value)
    return value if np.isfinite(value) else np.inf
