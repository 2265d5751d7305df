"""core.optimize.minimize_scalar_bounded (the fit's doing-lambda refinement): Brent's method against a
brute-force grid, on functions with a minimum inside, at an end and with non-finite values."""

from __future__ import annotations

import numpy as np
import pytest

from pedirl_ros.core.optimize import minimize_scalar_bounded


@pytest.mark.parametrize("seed", range(5))
def test_finds_the_minimum_a_fine_grid_finds(seed: int) -> None:
    """Smooth unimodal functions: the result is where a fine grid puts the minimum, and no worse in value."""
    rng = np.random.default_rng(seed)
    for _ in range(40):
        c, k, s = rng.uniform(-3, 3), rng.uniform(0.5, 4), rng.uniform(-1, 1)

        def f(x: float, c: float = c, k: float = k, s: float = s) -> float:
            return k * (x - c) ** 2 + 0.1 * s * np.sin(3 * x) + 0.05 * abs(x - c) ** 3

        lo, hi = c - rng.uniform(0.05, 2), c + rng.uniform(0.05, 2)
        grid = np.linspace(lo, hi, 200_001)
        values = np.array([f(x) for x in grid[::50]])
        best = grid[::50][int(np.argmin(values))]
        x, fx = minimize_scalar_bounded(f, lo, hi, xatol=1e-6)
        assert lo <= x <= hi
        assert abs(x - best) < 2e-3
        assert fx <= values.min() + 1e-6  # an end minimum is approached to within the tolerance
        assert fx == f(x)


def test_minimum_at_an_end_and_few_evaluations() -> None:
    """A monotone function: the result approaches the lower end, in far fewer evaluations than a grid."""
    calls = []

    def f(x: float) -> float:
        calls.append(x)
        return x

    x, _ = minimize_scalar_bounded(f, 1.0, 2.0, xatol=1e-4)
    assert 1.0 <= x < 1.0 + 1e-3
    assert len(calls) < 40


def test_non_finite_values_are_worse_than_finite_ones() -> None:
    """inf and nan to the right of 0.5: the minimum of the finite part (at 0.3) is found."""
    def f(x: float) -> float:
        return (x - 0.3) ** 2 if x < 0.5 else (np.nan if x < 0.75 else np.inf)

    x, fx = minimize_scalar_bounded(f, 0.0, 1.0, xatol=1e-6)
    assert abs(x - 0.3) < 1e-4 and np.isfinite(fx)


def test_empty_interval_is_refused() -> None:
    with pytest.raises(ValueError, match="lo < hi"):
        minimize_scalar_bounded(lambda x: x, 1.0, 1.0)
