"""Fitting (Section 4.2.1): lambda recovered from demonstrations of a known lambda; the cached, parallel
state-action policy equals the core's; epsilon mixing; serial equals parallel."""

from __future__ import annotations

import numpy as np
import pytest

from pedirl_ros.core import fitting
from pedirl_ros.core.demonstrations import demonstration_from_states
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.planning import doing_log_policy, value_iteration


def _doing_demos(world, temperature, n, rng, hypotheses=(0, 3, 7), condition="do"):
    policy = np.exp(doing_log_policy(value_iteration(world), temperature))
    demos = []
    for h in hypotheses:
        for i in range(n):
            path = fitting.simulate_policy(world, policy, h, rng)
            demos.append(demonstration_from_states(world, path, demo=f"{condition}{h}-{i}",
                                                   hypothesis=world.hypotheses[h], condition=condition,
                                                   participant=f"p{i}"))
    return demos


@pytest.mark.parametrize("true", [0.5, 1.0, 2.0])
def test_fit_recovers_doing_lambda(exp2, true):
    """80 demonstrations per hypothesis from Eq. 2 at a known lambda: the doing model's lambda, optimised per group,
    is near the true one (the median of one group is noisy: the median over groups within 30%, most within 2x),
    and no best doing fit sits on an edge of its search."""
    demos = _doing_demos(exp2, true, 80, np.random.default_rng(int(true * 10)), hypotheses=range(8))
    grid = fitting.FitGrid(temperatures=(0.25, 0.5, 1.0, 2.0, 4.0, 8.0), l_maxes=(7,), p_mins=(1e-4,), alphas=(1.0,))
    result = fitting.fit_models(exp2, demos, grid=grid, jobs=1)
    chosen = np.array([g.doing_temperature for g in result.groups])
    assert abs(np.log(np.median(chosen) / true)) < np.log(1.3), chosen
    assert np.sum(np.abs(np.log(chosen / true)) < np.log(2.0)) >= 6, chosen
    assert not any(e.startswith("doing") for g in result.groups for e in g.edges)
    # the optimiser is at least as good as every grid value
    assert all(g.doing_median_log_likelihood >= result.doing_table[i].max() - 1e-9
               for i, g in enumerate(result.groups))


def test_fit_reports_edges(exp2):
    """A best showing lambda at the lowest grid value while the likelihood still changes there is reported."""
    demos = _doing_demos(exp2, 0.05, 20, np.random.default_rng(3), hypotheses=(0,))
    grid = fitting.FitGrid(temperatures=(2.0, 4.0), l_maxes=(7,), p_mins=(1e-4,), alphas=(1.0,))
    result = fitting.fit_models(exp2, demos, grid=grid, jobs=1)
    assert result.groups[0].edges == ("showing lambda at 2 (lower edge of the grid)",)
    assert any("lower edge" in n for n in result.notes)


def test_showing_policy_matches_core_state_action_policy(exp2):
    """The fit's cached sparse P(a|s,R) gives the same likelihoods as model.state_action_policy."""
    params = ModelParams(temperature=2.0, alpha=2.0, l_max=9, p_min=1e-6)
    model = build_model(exp2, params)
    rng = np.random.default_rng(3)
    demos = []
    for h in range(exp2.n_hypotheses):
        for i, j in enumerate(model.sample(h, "showing", rng, n=3)):
            demos.append(demonstration_from_states(exp2, model.trajectories.states(int(j)), demo=f"{h}-{i}",
                                                   hypothesis=exp2.hypotheses[h], condition="show",
                                                   participant=str(i)))
    demos += _doing_demos(exp2, 1.0, 2, rng, condition="show")  # some leave the kept set
    policy = model.state_action_policy("showing")
    expected = []
    for d in demos:
        h = exp2.hypothesis_index(d.hypothesis)
        with np.errstate(divide="ignore"):
            expected.append(float(np.sum(np.log(policy[h, d.states[:-1], d.actions]))))
    grid = fitting.FitGrid(temperatures=(2.0,), l_maxes=(9,), p_mins=(1e-6,), alphas=(2.0,))
    result = fitting.fit_models(exp2, demos, grid=grid, epsilon=0.0, jobs=1)
    by_group = {g.hypothesis: g.showing_median_log_likelihood for g in result.groups}
    for name in exp2.hypotheses:
        mine = [e for e, d in zip(expected, demos, strict=True) if d.hypothesis == name]
        want = fitting._median_inf(np.array(mine))
        assert by_group[name] == pytest.approx(want, rel=1e-9) or (np.isneginf(want) and np.isneginf(by_group[name]))


def test_epsilon_gives_every_demonstration_a_likelihood(exp2):
    # a path far longer than l_max, with a back-and-forth no kept trajectory of length <= 7 takes
    states = [exp2.state(c) for c in [(0, 2), (0, 3), (0, 2), (0, 3), (0, 2), (0, 1), (0, 2), (1, 2), (2, 2),
                                      (3, 2), (4, 2), (5, 2)]]
    demo = demonstration_from_states(exp2, states, demo="long", hypothesis="ooo", condition="show",
                                     participant="p")
    grid = fitting.FitGrid(temperatures=(2.0,), l_maxes=(7,), p_mins=(1e-4,), alphas=(1.0,))
    exact = fitting.fit_models(exp2, [demo], grid=grid, epsilon=0.0, jobs=1).groups[0]
    mixed = fitting.fit_models(exp2, [demo], grid=grid, epsilon=1e-3, jobs=1).groups[0]
    assert np.isfinite(mixed.showing_median_log_likelihood)
    assert mixed.showing_median_log_likelihood >= exact.showing_median_log_likelihood
    assert np.isfinite(mixed.doing_median_log_likelihood)


def test_parallel_equals_serial_and_normalised_fits(exp2):
    rng = np.random.default_rng(5)
    demos = _doing_demos(exp2, 1.0, 6, rng, hypotheses=(0, 5))
    grid = fitting.FitGrid(temperatures=(1.0, 2.0), l_maxes=(7, 9), p_mins=(1e-4,), alphas=(0.5, 2.0))
    seen = []
    serial = fitting.fit_models(exp2, demos, grid=grid, jobs=1, progress=lambda d, t, label: seen.append((d, t)))
    parallel = fitting.fit_models(exp2, demos, grid=grid, jobs=2)
    np.testing.assert_array_equal(serial.showing_table, parallel.showing_table)
    np.testing.assert_array_equal(serial.doing_table, parallel.doing_table)
    assert seen[-1] == (4, 4)
    for g in serial.groups:
        d, s = g.normalized
        assert d + s == pytest.approx(1.0)
        ratio = np.exp(g.doing_median_log_likelihood - g.showing_median_log_likelihood)
        assert d == pytest.approx(ratio / (1 + ratio))
    (cond, (d, s, n)), = serial.by_condition().items()
    assert cond == "do" and n == 2 and d + s == pytest.approx(1.0)


@pytest.mark.parametrize("l_max, p_min", [(6, 1e-4), (13, 1e-3)])  # visits by comparisons; by one bincount
def test_step_matrix_is_the_fraction_of_each_trajectorys_visits_that_take_each_action(l_max, p_min):
    from support.worlds import tiny

    from pedirl_ros.core.state_action import step_matrix
    from pedirl_ros.core.trajectories import enumerate_trajectories
    from pedirl_ros.core.world import ACTIONS

    world = tiny()
    ts = enumerate_trajectories(world, doing_log_policy(value_iteration(world), 1.0), l_max=l_max, p_min=p_min,
                                include_cutoff=True)
    assert (int(ts.lengths.max()) ** 2 > 16 * world.n_states) == (l_max == 13)
    got = step_matrix(world, ts).toarray()
    expected = np.zeros((world.n_states * world.n_actions, ts.n_trajectories))
    revisited = 0
    for j in range(ts.n_trajectories):
        states, actions = ts.states(j)[:-1], [ACTIONS.index(a) for a in ts.actions(j)]
        revisited += len(set(states.tolist())) < len(states)
        for s, a in zip(states, actions, strict=True):
            expected[s * world.n_actions + a, j] += 1.0 / np.sum(states == s)
    assert revisited > 0  # trajectories that come back to a state: counts above 1
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0)
