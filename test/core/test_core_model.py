"""Properties of the observer, showing and doing distributions, and the paper's qualitative effects."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from support.worlds import tiny

from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.observer import IncrementalObserver, batch_log_posterior
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.world import load_world


@pytest.fixture(scope="module")
def exp2_model():
    return build_model(load_world("exp2"), ModelParams(temperature=2.0, alpha=1.0, l_max=9, p_min=1e-6))


def test_distributions_normalise(exp2_model) -> None:
    np.testing.assert_allclose(np.exp(exp2_model.log_p_observing).sum(axis=0), 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.exp(exp2_model.log_p_showing).sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.exp(exp2_model.log_distribution("doing")).sum(axis=1), 1.0, rtol=1e-12)


def test_alpha_zero_is_uniform_and_large_alpha_is_argmax() -> None:
    world = load_world("exp2")
    uniform = build_model(world, ModelParams(alpha=0.0, l_max=7))
    m = uniform.trajectories.n_trajectories
    np.testing.assert_allclose(np.exp(uniform.log_p_showing), 1.0 / m, rtol=1e-12)
    sharp = build_model(world, ModelParams(alpha=1e6, l_max=7))
    for h in range(world.n_hypotheses):
        row = sharp.log_p_observing[h]
        best = np.flatnonzero(row >= row.max() - 1e-9)
        assert np.exp(sharp.log_p_showing[h, best]).sum() > 0.999


def test_small_lambda_gives_the_greedy_policy() -> None:
    world = load_world("exp2")
    q = value_iteration(world)
    pi = np.exp(doing_log_policy(q, 1e-4))
    for h in range(world.n_hypotheses):
        for s in np.flatnonzero(~world.absorbing):
            row = q[h, s]
            greedy = np.flatnonzero(row >= row.max() - 1e-9)
            assert pi[h, s, greedy].sum() == pytest.approx(1.0, abs=1e-9)


def test_value_iteration_solves_bellman() -> None:
    world = tiny()
    q = value_iteration(world)
    v = np.where(np.isfinite(q.max(axis=2)), q.max(axis=2), 0.0)
    for h in range(world.n_hypotheses):
        for s in np.flatnonzero(~world.absorbing):
            for a, ns in enumerate(world.next_state[s]):
                if ns < 0:
                    assert q[h, s, a] == -np.inf
                    continue
                cont = 0.0 if world.absorbing[ns] else v[h, ns]
                assert q[h, s, a] == pytest.approx(world.reward[h, ns] + world.discount * cont, abs=1e-8)


def test_incremental_observer_equals_batch(exp2_model) -> None:
    ts = exp2_model.trajectories
    rng = np.random.default_rng(3)
    for j in rng.choice(ts.n_trajectories, 25, replace=False):
        states, actions = ts.states(j)[:-1], ts.action_matrix()[j, : ts.lengths[j]]
        obs = IncrementalObserver(exp2_model.log_pi, exp2_model.log_prior)
        for t, (s, a) in enumerate(zip(states, actions, strict=True)):
            online = obs.update(int(s), int(a))
            batch = batch_log_posterior(exp2_model.log_pi, states[: t + 1], actions[: t + 1], exp2_model.log_prior)
            np.testing.assert_allclose(online, batch, atol=1e-12)
        np.testing.assert_allclose(obs.posterior, np.exp(exp2_model.log_p_observing[:, j]), atol=1e-12)


def test_configurable_prior_shifts_the_posterior() -> None:
    world = load_world("exp2")
    prior = (0.65, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05)
    biased = build_model(world, ModelParams(l_max=7, prior=prior))
    flat = build_model(world, ModelParams(l_max=7))
    assert np.all(biased.log_p_observing[0] > flat.log_p_observing[0])
    np.testing.assert_allclose(np.exp(biased.log_p_observing).sum(axis=0), 1.0, rtol=1e-12)


def test_state_action_policy_matches_its_definition() -> None:
    world = tiny()
    model = build_model(world, ModelParams(temperature=1.0, l_max=6, p_min=1e-4))
    ts = model.trajectories
    for mode in ("showing", "doing"):
        policy = model.state_action_policy(mode)
        weights = np.exp(model.log_distribution(mode))
        np.testing.assert_allclose(policy.sum(axis=2)[:, ~world.absorbing], 1.0, rtol=1e-12)
        for h in range(world.n_hypotheses):
            for s in range(world.n_states):
                num = np.zeros(world.n_actions)
                mass = 0.0
                for j in range(ts.n_trajectories):
                    visits = [a for st, a in zip(ts.states(j)[:-1], ts.action_matrix()[j], strict=False) if st == s]
                    if visits:
                        mass += weights[h, j]
                        for a in visits:
                            num[a] += weights[h, j] / len(visits)
                if mass > 0:
                    np.testing.assert_allclose(policy[h, s], num / mass, rtol=1e-10, atol=1e-15)


def test_sampling_is_seeded_and_follows_the_distribution(exp2_model) -> None:
    a = exp2_model.sample("oxo", "showing", np.random.default_rng(7), n=4000)
    b = exp2_model.sample("oxo", "showing", np.random.default_rng(7), n=4000)
    assert np.array_equal(a, b)
    h = exp2_model.world.hypothesis_index("oxo")
    top = int(exp2_model.top("oxo", "showing", 1)[0])
    expected = np.exp(exp2_model.log_p_showing[h, top])
    assert abs(np.mean(a == top) - expected) < 4 * np.sqrt(expected * (1 - expected) / len(a)) + 1e-3
    assert exp2_model.select("oxo", "doing", "best", np.random.default_rng(0)) == exp2_model.top("oxo", "doing", 1)[0]


def test_exp1_showing_favours_up_then_right() -> None:
    """Section 3's claim on the shipped exp1 (goal reading "own"): showing itself prefers up-then-right."""
    world = load_world("exp1")
    assert world.goal_reading == "own"
    model = build_model(world, ModelParams(temperature=2.0, alpha=1.0, p_min=1e-6, l_max=4))
    ts = model.trajectories
    h = world.hypothesis_index("&")
    up_right, right_up = ts.find("^^>>"), ts.find(">>^^")
    assert up_right is not None and right_up is not None
    show = model.log_p_showing[h]
    do = model.log_distribution("doing")[h]
    assert show[up_right] > show[right_up] + 0.02
    assert do[up_right] < do[right_up]


def _visit_stats(world, states: np.ndarray, h: int) -> tuple[int, int]:
    """(distinct safe coloured tile types visited, revisits) of one path."""
    colored = [f for f in world.features if f not in ("white", "goal")]
    kinds = {world.features[world.state_feature[s]] for s in states}
    safe = {k for k in kinds & set(colored) if world.feature_reward[h, world.features.index(k)] == 0}
    return len(safe), len(states) - len(set(states.tolist()))


@pytest.mark.parametrize("l_max", [7, 9])
def test_exp2_showing_visits_more_safe_colours_and_revisits_more(l_max: int) -> None:
    world = load_world("exp2")
    model = build_model(world, ModelParams(temperature=2.0, alpha=1.0, p_min=1e-6, l_max=l_max))
    ts = model.trajectories
    stats = np.array([[_visit_stats(world, ts.states(j)[:-1], h) for j in range(ts.n_trajectories)]
                      for h in range(world.n_hypotheses)], dtype=float)  # [h, j, 2]
    expect = {mode: np.einsum("hj,hjk->k", np.exp(model.log_distribution(mode)), stats) / world.n_hypotheses
              for mode in ("showing", "doing")}
    assert expect["showing"][0] > expect["doing"][0]
    assert expect["showing"][1] > expect["doing"][1]


def test_core_does_not_import_rclpy_or_matplotlib() -> None:
    code = ("import sys, pedirl_ros.core, pedirl_ros.cli.main; "
            "bad = [m for m in ('rclpy', 'matplotlib', 'mcap') if m in sys.modules]; print(bad); assert not bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_exp1_showing_enters_pct_from_above_more_often() -> None:
    """Section 3.2 codes entering % from above as showing; the shipped layout lets the model do it."""
    world = load_world("exp1")
    model = build_model(world, ModelParams(temperature=2.0, alpha=1.0, p_min=1e-6, l_max=4))
    ts = model.trajectories
    h = world.hypothesis_index("%")
    pct = next(c for c, label in world.labels.items() if label == "%")
    ends_at_pct = np.array([world.cell(ts.states(j)[-1]) == pct for j in range(ts.n_trajectories)])
    from_above = np.array([ts.actions(j)[-1] == "v" for j in range(ts.n_trajectories)]) & ends_at_pct
    share = {}
    for mode in ("showing", "doing"):
        p = np.exp(model.log_distribution(mode)[h])
        share[mode] = p[from_above].sum() / p[ends_at_pct].sum()
    assert share["showing"] > 2 * share["doing"]
