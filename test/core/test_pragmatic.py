"""The pragmatic observer: batch form, online form from a prefix, its fallback off the tree.

References are brute force over the kept set: the online posterior of a prefix is recomputed from its
definition, P(R) * sum of P_showing(j | R) over every kept j whose first actions are the prefix.
"""

from __future__ import annotations

import numpy as np
import pytest

from pedirl_ros.core.errors import DemonstrationError
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.observer import IncrementalObserver, batch_log_posterior, log_posterior_path
from pedirl_ros.core.pragmatic import PragmaticObserver, pragmatic_log_posterior, prefix_log_mass
from pedirl_ros.core.world import ACTIONS, load_world, world_from_dict


@pytest.fixture(scope="module")
def exp2_model():
    return build_model(load_world("exp2"), ModelParams(l_max=9))


def _walk(observer, model, j: int) -> list[np.ndarray]:
    ts = model.trajectories
    observer.reset()
    states = ts.states(j)
    return [observer.update(int(s), ACTIONS.index(a)) for s, a in zip(states[:-1], ts.actions(j), strict=True)]


def test_batch_is_bayes_over_the_showing_teacher(exp2_model) -> None:
    m = exp2_model
    batch = pragmatic_log_posterior(m.log_p_showing, m.log_prior)
    for j in (0, 7, m.trajectories.n_trajectories - 1):
        # Bayes' rule written out per hypothesis, in probabilities.
        joint = [np.exp(m.log_p_showing[h, j]) * np.exp(m.log_prior[h]) for h in range(m.world.n_hypotheses)]
        np.testing.assert_allclose(np.exp(batch[:, j]), np.array(joint) / sum(joint), rtol=1e-10)


def test_online_equals_batch_on_every_complete_trajectory(exp2_model) -> None:
    m = exp2_model
    obs = PragmaticObserver(m)
    batch = pragmatic_log_posterior(m.log_p_showing, m.log_prior)
    leaves = obs.node_log_posterior(m.trajectories.leaf)
    np.testing.assert_allclose(leaves, batch.T, atol=1e-12)
    for j in np.random.default_rng(3).choice(m.trajectories.n_trajectories, 40, replace=False):
        steps = _walk(obs, m, int(j))
        assert obs.on_tree
        np.testing.assert_allclose(steps[-1], batch[:, j], atol=1e-12)


def test_online_prefix_posterior_matches_brute_force(exp2_model) -> None:
    m = exp2_model
    obs = PragmaticObserver(m)
    acts = m.trajectories.action_matrix()
    rng = np.random.default_rng(11)
    for j in rng.choice(m.trajectories.n_trajectories, 15, replace=False):
        steps = _walk(obs, m, int(j))
        for t, log_post in enumerate(steps, start=1):
            extends = np.all(acts[:, :t] == acts[j, :t], axis=1)
            mass = np.exp(m.log_p_showing[:, extends]).sum(axis=1) * np.exp(m.log_prior)
            np.testing.assert_allclose(np.exp(log_post), mass / mass.sum(), rtol=1e-9)
            assert np.isclose(np.exp(log_post).sum(), 1.0, atol=1e-12)


def test_prefix_mass_is_one_at_the_root_and_adds_up(exp2_model) -> None:
    m = exp2_model
    ts = m.trajectories
    mass = prefix_log_mass(ts, m.log_p_showing)
    np.testing.assert_allclose(np.exp(mass[:, 0]), 1.0, atol=1e-12)  # each showing row sums to 1
    # A parent's mass is the sum of its children's (no node here is both a leaf and an inner node).
    parent = ts.node_parent.astype(np.int64)
    inner = np.unique(parent[parent >= 0])
    for node in inner[:: max(1, len(inner) // 50)]:
        kids = np.flatnonzero(parent == node)
        np.testing.assert_allclose(np.exp(mass[:, node]), np.exp(mass[:, kids]).sum(axis=1), rtol=1e-10)


def test_cutoff_trajectories_are_leaves_too() -> None:
    m = build_model(load_world("exp2"), ModelParams(l_max=5, include_cutoff=True))
    obs = PragmaticObserver(m)
    batch = pragmatic_log_posterior(m.log_p_showing, m.log_prior)
    cut = np.flatnonzero(~m.trajectories.complete)
    assert len(cut) > 0
    for j in cut[:10]:
        np.testing.assert_allclose(_walk(obs, m, int(j))[-1], batch[:, j], atol=1e-12)


def test_one_hypothesis_world_is_certain() -> None:
    world = world_from_dict({
        "grid": ". . g\n. . .",
        "legend": {".": "white", "g": {"feature": "goal", "absorbing": True}},
        "start": [0, 0],
        "rewards": {"goal": 1},
        "hypotheses": {"only": {}},
    })
    m = build_model(world, ModelParams(l_max=5))
    obs = PragmaticObserver(m)
    for j in range(m.trajectories.n_trajectories):
        for log_post in _walk(obs, m, j):
            assert log_post.shape == (1,) and np.exp(log_post[0]) == pytest.approx(1.0)


def test_off_tree_falls_back_to_the_literal_observer_and_says_so(exp2_model) -> None:
    m = exp2_model
    world = m.world
    obs = PragmaticObserver(m)
    # Up and down six times from the start: 12 actions > l_max = 9, so no kept trajectory has this prefix.
    actions = [ACTIONS.index(c) for c in "^v" * 6]
    state, states = world.start, []
    for a in actions:
        states.append(state)
        obs.update(state, a)
        state = int(world.next_state[state, a])
    assert not obs.on_tree and obs.node == -1
    assert obs.off_tree_step is not None and 1 <= obs.off_tree_step <= 10
    literal = batch_log_posterior(m.log_pi, np.array(states), np.array(actions), m.log_prior)
    np.testing.assert_allclose(obs.log_posterior, literal, atol=1e-12)
    assert np.isclose(obs.posterior.sum(), 1.0)
    obs.reset()
    assert obs.on_tree and obs.n_steps == 0
    np.testing.assert_allclose(obs.posterior, np.exp(m.log_prior))


def test_a_step_from_the_wrong_state_leaves_the_tree(exp2_model) -> None:
    m = exp2_model
    obs = PragmaticObserver(m)
    other = int(m.world.next_state[m.world.start, ACTIONS.index(">")])
    obs.update(other, ACTIONS.index(">"))  # not where the demonstration starts
    assert not obs.on_tree and obs.off_tree_step == 1


def test_unavailable_action_is_an_error(exp2_model) -> None:
    obs = PragmaticObserver(exp2_model)
    start = exp2_model.world.start  # (0, 2): on the left edge, so "<" is unavailable
    with pytest.raises(DemonstrationError, match="not available"):
        obs.update(start, ACTIONS.index("<"))


def test_log_posterior_path_matches_the_incremental_and_batch_observers(exp2_model) -> None:
    m = exp2_model
    ts = m.trajectories
    j = 5
    states = ts.states(j)
    actions = np.array([ACTIONS.index(a) for a in ts.actions(j)])
    log_path = log_posterior_path(m.log_pi, states, actions, m.log_prior)
    np.testing.assert_allclose(log_path[-1], batch_log_posterior(m.log_pi, states[:-1], actions, m.log_prior),
                               atol=1e-12)
    path = np.exp(log_path)
    inc = IncrementalObserver(m.log_pi, m.log_prior)
    np.testing.assert_allclose(path[0], np.exp(m.log_prior))
    for t, (s, a) in enumerate(zip(states[:-1], actions, strict=True), start=1):
        np.testing.assert_allclose(path[t], np.exp(inc.update(int(s), int(a))), atol=1e-12)
    np.testing.assert_allclose(path[-1], np.exp(m.log_p_observing[:, j]), atol=1e-12)
