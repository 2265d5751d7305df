"""MLIRL: analytic gradients against finite differences, recovery of dangerous tiles, bounds and options."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.fitting import simulate_policy
from pedirl_ros.core.mlirl import MLIRLOptions, log_likelihood, mlirl, soft_values, step_counts
from pedirl_ros.core.optimize import minimize_box
from pedirl_ros.core.world import load_world


def _demo_counts(world, rng, n=3):
    """Counts of a few random walks from the start (arbitrary data: the gradient check holds for any)."""
    uniform = (world.next_state >= 0).astype(float)[None]
    paths = [simulate_policy(world, uniform, 0, rng, max_steps=25) for _ in range(n)]
    return step_counts(world, [(p, [world.action_between(int(a), int(b)) for a, b in itertools.pairwise(p)])
                               for p in paths])


@pytest.mark.parametrize("backup", ["mellowmax", "boltzmann"])
@pytest.mark.parametrize("temperature", [0.7, 2.0])
def test_gradient_matches_finite_differences(exp2, backup, temperature):
    rng = np.random.default_rng(7)
    counts = _demo_counts(exp2, rng)
    weights = np.array([-0.4, -1.3, -0.2, -2.1, 10.0])
    _ll, grad, sv = log_likelihood(exp2, weights, counts, temperature=temperature, backup=backup)
    assert sv.converged
    eps = 1e-5
    fd = np.empty(len(weights))
    for k in range(len(weights)):
        e = np.zeros(len(weights))
        e[k] = eps
        up = log_likelihood(exp2, weights + e, counts, temperature=temperature, backup=backup)[0]
        down = log_likelihood(exp2, weights - e, counts, temperature=temperature, backup=backup)[0]
        fd[k] = (up - down) / (2 * eps)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())


def test_soft_values_are_fixed_points(exp2):
    """V = B(V) for both backups, checked by one explicit backup written out here."""
    w = np.array([-0.5, -2.0, 0.0, -2.0, 10.0])
    phi_reward = w[exp2.state_feature]
    for backup in ("mellowmax", "boltzmann"):
        sv = soft_values(exp2, w, temperature=1.0, backup=backup)
        for s in np.flatnonzero(~exp2.absorbing):
            acts = np.flatnonzero(exp2.next_state[s] >= 0)
            nxt = exp2.next_state[s, acts]
            q = phi_reward[nxt] + exp2.discount * np.where(exp2.absorbing[nxt], 0.0, sv.value[nxt])
            if backup == "mellowmax":
                v = np.log(np.mean(np.exp(q)))
            else:
                p = np.exp(q - q.max()) / np.exp(q - q.max()).sum()
                v = float(p @ q)
            assert sv.value[s] == pytest.approx(v, abs=1e-9)
            np.testing.assert_allclose(sv.q[s, acts], q, atol=1e-9)


def test_recovers_dangerous_tiles_from_synthetic_data(exp2):
    """Demonstrations drawn from the MLIRL demonstrator model with a known reward (orange safe, purple and cyan
    dangerous): the learned weights order the tiles correctly."""
    true = np.array([0.0, 0.0, -2.0, -2.0, 10.0])
    temperature = 1.0
    sv = soft_values(exp2, true, temperature=temperature)
    policy = np.exp(sv.log_pi)[None]
    policy[0, exp2.absorbing] = 1.0
    rng = np.random.default_rng(11)
    paths = [simulate_policy(exp2, policy, 0, rng) for _ in range(150)]
    demos = [(p, [exp2.action_between(int(a), int(b)) for a, b in itertools.pairwise(p)]) for p in paths]
    fit = mlirl(exp2, demos, options=MLIRLOptions(temperature=temperature, weight_bound=10.0))
    assert fit.converged
    w = dict(zip(fit.features, fit.weights, strict=True))
    assert w["goal"] == 10.0
    assert w["purple"] < w["orange"] - 1.0 and w["cyan"] < w["orange"] - 1.0
    assert w["purple"] < w["white"] - 1.0 and w["cyan"] < w["white"] - 1.0
    # close to the truth with this much data
    np.testing.assert_allclose(fit.weights, true, atol=0.8)
    # and the likelihood at the estimate is at least that of the true weights
    ll_true = log_likelihood(exp2, true, step_counts(exp2, demos), temperature=temperature)[0]
    assert fit.log_likelihood >= ll_true - 1e-6


def test_bounds_goal_options_and_restarts(exp2):
    st = [exp2.state(c) for c in [(0, 2), (1, 2), (2, 2), (3, 2), (4, 2), (5, 2)]]
    demo = (st, [3, 3, 3, 3, 3])
    fit = mlirl(exp2, [demo], options=MLIRLOptions(temperature=1.0, weight_bound=3.0, restarts=4))
    assert np.all(fit.weights[:4] <= 0) and np.all(fit.weights[:4] >= -3.0)
    assert fit.weights[4] == 10.0 and len(fit.restart_log_likelihoods) == 4
    assert fit.log_likelihood == pytest.approx(max(fit.restart_log_likelihoods))
    learned = mlirl(exp2, [demo], options=MLIRLOptions(temperature=1.0, weight_bound=3.0, learn_goal=True))
    assert 0.0 <= learned.weights[4] <= 3.0
    fixed = mlirl(exp2, [demo], options=MLIRLOptions(temperature=1.0, goal_weight=5.0), fixed={"white": 0.0})
    assert fixed.weight("goal") == 5.0 and fixed.weight("white") == 0.0
    with pytest.raises(ModelError, match="unknown feature"):
        mlirl(exp2, [demo], fixed={"magenta": 0.0})


def test_step_counts_rejects_impossible_steps(exp2):
    with pytest.raises(ModelError, match="not available"):
        step_counts(exp2, [([exp2.state((0, 2))], [2])])  # "<" off the grid


def test_minimize_box_on_a_quadratic():
    target = np.array([0.5, -2.0, -0.3])

    def f(x):
        return float(np.sum((x - target) ** 2)), 2 * (x - target)

    opt = minimize_box(f, np.zeros(3), np.full(3, -1.0), np.zeros(3))
    assert opt.converged
    np.testing.assert_allclose(opt.x, [0.0, -1.0, -0.3], atol=1e-6)


def test_goal_world_learns_which_goal_pays():
    """exp1: the goals' rewards differ between hypotheses, so their weights are learned (not all fixed at +10);
    demonstrations that all end in & make & the most rewarding goal."""
    world = load_world("exp1")
    path = [world.state(c) for c in [(1, 0), (1, 1), (1, 2), (2, 2), (3, 2)]]
    demo = (path, [world.action_between(a, b) for a, b in itertools.pairwise(path)])
    fit = mlirl(world, [demo] * 5, options=MLIRLOptions(temperature=1.0))
    assert fit.weight("goal_amp") > fit.weight("goal_pct") and fit.weight("goal_amp") > fit.weight("goal_hash")
    assert all(0.0 <= fit.weight(f) <= 10.0 for f in ("goal_amp", "goal_pct", "goal_hash"))
