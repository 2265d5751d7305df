"""The trajectory set and the showing distribution against the issue's numbers and a brute force."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from support.brute_force import demonstrable, enumerate_all, observing, showing
from support.worlds import tiny, walled

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.trajectories import enumerate_trajectories
from pedirl_ros.core.world import load_world, with_goal_reading


@pytest.fixture(scope="module")
def exp2_log_pi() -> tuple:
    world = load_world("exp2")
    return world, doing_log_policy(value_iteration(world), 2.0)


@pytest.mark.parametrize(
    ("p_min", "l_max", "expected"),
    [(1e-6, 7, 45), (1e-6, 9, 1028), (1e-6, 11, 17232), (0.0, 11, 17398)],
)
def test_exp2_trajectory_counts(exp2_log_pi: tuple, p_min: float, l_max: int, expected: int) -> None:
    world, log_pi = exp2_log_pi
    ts = enumerate_trajectories(world, log_pi, l_max=l_max, p_min=p_min)
    assert ts.n_trajectories == expected
    assert np.all(ts.lengths % 2 == 1), "start and goal have opposite colours on the grid's chessboard"
    assert ts.complete.all()
    # every trajectory ends on an absorbing cell, and nothing absorbing is visited before the end
    states = ts.state_matrix()
    for j in range(0, ts.n_trajectories, max(1, ts.n_trajectories // 200)):
        path = states[j, : ts.lengths[j] + 1]
        assert world.absorbing[path[-1]] and not world.absorbing[path[:-1]].any()


def _compare_with_brute_force(world, temperature, l_max, p_min, alpha, include_cutoff=False) -> None:
    model = build_model(world, ModelParams(temperature=temperature, alpha=alpha, l_max=l_max, p_min=p_min,
                                           include_cutoff=include_cutoff))
    reference = enumerate_all(world, temperature, l_max, p_min, world.discount, include_cutoff)
    ts = model.trajectories
    fast = {ts.actions(j): j for j in range(ts.n_trajectories)}
    assert set(fast) == set(reference)
    for h in range(world.n_hypotheses):
        show_ref = showing(reference, h, alpha, world)
        doing_total = sum(p[h] for a, p in reference.items() if demonstrable(world, a, h))
        for actions, j in fast.items():
            probs = reference[actions]
            doing_ref = probs[h] / doing_total if demonstrable(world, actions, h) else 0.0
            np.testing.assert_allclose(np.exp(model.log_p_doing[h, j]), probs[h], rtol=1e-9)
            np.testing.assert_allclose(np.exp(model.log_p_observing[h, j]), observing(probs)[h], rtol=1e-9)
            np.testing.assert_allclose(np.exp(model.log_p_showing[h, j]), show_ref[actions], rtol=1e-9)
            np.testing.assert_allclose(np.exp(model.log_distribution("doing")[h, j]), doing_ref, rtol=1e-9)


@pytest.mark.parametrize(("temperature", "l_max", "p_min", "alpha"),
                         [(2.0, 6, 1e-4, 1.0), (0.5, 7, 1e-6, 2.5), (5.0, 5, 0.0, 0.3)])
def test_tiny_world_matches_brute_force(temperature: float, l_max: int, p_min: float, alpha: float) -> None:
    _compare_with_brute_force(tiny(), temperature, l_max, p_min, alpha)


def test_walled_world_with_cutoff_matches_brute_force() -> None:
    _compare_with_brute_force(walled(), 1.0, 6, 1e-5, 1.0, include_cutoff=True)


@pytest.mark.parametrize("reading", ["all", "own"])
def test_exp1_matches_brute_force(reading: str) -> None:
    _compare_with_brute_force(with_goal_reading(load_world("exp1"), reading), 2.0, 4, 1e-6, 1.0)


def test_exp2_short_matches_brute_force() -> None:
    _compare_with_brute_force(load_world("exp2"), 2.0, 7, 1e-6, 1.0)


def test_raising_p_min_gives_a_subset(exp2_log_pi: tuple) -> None:
    world, log_pi = exp2_log_pi
    sets = []
    for p_min in (0.0, 1e-7, 1e-6, 1e-5, 1e-4):
        ts = enumerate_trajectories(world, log_pi, l_max=9, p_min=p_min)
        sets.append({ts.actions(j) for j in range(ts.n_trajectories)})
    for bigger, smaller in pairwise(sets):
        assert smaller <= bigger
    assert len(sets[-1]) < len(sets[0])


def test_empty_set_is_a_clear_error(exp2_log_pi: tuple) -> None:
    world, log_pi = exp2_log_pi
    with pytest.raises(ModelError, match="no trajectory"):
        enumerate_trajectories(world, log_pi, l_max=4, p_min=1e-6)  # the goal is 5 steps away


@pytest.mark.parametrize("bad", [{"l_max": 0}, {"p_min": 1.0}, {"p_min": -0.1}, {"temperature": 0.0},
                                 {"temperature": float("nan")}, {"alpha": -1.0}])
def test_parameters_out_of_range(bad: dict) -> None:
    with pytest.raises(ModelError):
        ModelParams(**bad)


def test_long_trajectories_and_tiny_lambda_stay_finite() -> None:
    world = load_world("exp2")
    model = build_model(world, ModelParams(temperature=1e-3, alpha=3.0, l_max=13, p_min=0.0))
    for arr in (model.log_p_observing, model.log_p_showing, model.log_distribution("doing")):
        assert np.all(np.isfinite(arr))
    np.testing.assert_allclose(np.exp(model.log_p_showing).sum(axis=1), 1.0, rtol=1e-12)
