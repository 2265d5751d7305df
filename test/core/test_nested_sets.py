"""The trajectory sets of one lambda are nested: the set at (l_max, p_min) is the set at a larger l_max and a
smaller p_min filtered (`kept_within`), to the bit and in the same order, and the fit that scores those
filters gives the same tables as scoring each setting's own enumeration."""

from __future__ import annotations

import numpy as np
import pytest
from support.brute_force import enumerate_all
from support.worlds import tiny, walled

from pedirl_ros.core import fitting
from pedirl_ros.core.demonstrations import demonstration_from_states
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import log_showing
from pedirl_ros.core.state_action import step_matrix, step_rows
from pedirl_ros.core.trajectories import TrajectorySet, enumerate_trajectories, kept_within
from pedirl_ros.core.world import ACTIONS, load_world, with_goal_reading


def _actions(ts: TrajectorySet, rows) -> list[str]:
    return [ts.actions(int(j)) for j in rows]


def _same_matrix(a, b) -> bool:
    a, b = a.tocsc(), b.tocsc()
    return (a.shape == b.shape and np.array_equal(a.indptr, b.indptr) and np.array_equal(a.indices, b.indices)
            and a.data.tobytes() == b.data.tobytes())


def _check_nested(world, temperature: float, big: tuple[int, float], smaller: list[tuple[int, float]]) -> int:
    """Every smaller setting's own enumeration equals the filter of the big set; returns how many were empty."""
    log_pi = doing_log_policy(value_iteration(world), temperature)
    ts = enumerate_trajectories(world, log_pi, l_max=big[0], p_min=big[1])
    rows = step_rows(world, ts)
    empty = 0
    for (l_max, p_min), idx in zip(smaller, kept_within(ts, smaller), strict=True):
        assert np.all(np.diff(idx) > 0)
        try:
            own = enumerate_trajectories(world, log_pi, l_max=l_max, p_min=p_min)
        except ModelError as exc:
            assert "no trajectory" in str(exc) and len(idx) == 0
            empty += 1
            continue
        # the same trajectories in the same (breadth-first) order, with the same log probabilities to the bit
        assert _actions(ts, idx) == _actions(own, range(own.n_trajectories))
        assert ts.log_p_doing[:, idx].tobytes() == own.log_p_doing.tobytes()
        assert np.array_equal(ts.node_state[ts.leaf[idx]], own.node_state[own.leaf])
        assert _same_matrix(rows.select(idx).matrix(), step_matrix(world, own))
    return empty


@pytest.mark.parametrize("temperature", [0.3, 1.0, 5.0])
def test_tiny_world_sets_are_filters_of_the_largest_and_match_brute_force(temperature: float) -> None:
    world = tiny()
    big = (7, 1e-7)
    smaller = [(lm, p) for lm in (2, 3, 5, 6, 7) for p in (1e-7, 1e-6, 1e-4, 1e-3, 0.05)]
    _check_nested(world, temperature, big, smaller)
    # and the filter against the definition, computed without pruning
    log_pi = doing_log_policy(value_iteration(world), temperature)
    ts = enumerate_trajectories(world, log_pi, l_max=big[0], p_min=big[1])
    for (lm, p), idx in zip(smaller, kept_within(ts, smaller), strict=True):
        reference = enumerate_all(world, temperature, lm, p, world.discount, False)
        assert set(_actions(ts, idx)) == set(reference)


@pytest.mark.parametrize(("world", "temperature", "big"), [
    (walled(), 1.0, (8, 1e-6)),
    (with_goal_reading(load_world("exp1"), "own"), 2.0, (7, 1e-6)),
    (load_world("exp2"), 0.05, (11, 1e-8)),  # near-greedy: many settings share a set, some are empty
    (load_world("exp2"), 2.0, (11, 1e-8)),
])
def test_shipped_and_walled_worlds_sets_are_filters_of_the_largest(world, temperature: float, big) -> None:
    smaller = [(lm, p) for lm in range(3, big[0] + 1, 2) for p in (big[1], 1e-6, 1e-5, 1e-4)]
    empty = _check_nested(world, temperature, big, smaller)
    assert empty < len(smaller)


def test_kept_within_refuses_sets_with_cutoffs_and_a_larger_l_max() -> None:
    world = tiny()
    log_pi = doing_log_policy(value_iteration(world), 1.0)
    cut = enumerate_trajectories(world, log_pi, l_max=4, p_min=1e-4, include_cutoff=True)
    assert not cut.complete.all()
    with pytest.raises(ModelError, match="cut off"):
        kept_within(cut, [(3, 1e-4)])
    ts = enumerate_trajectories(world, log_pi, l_max=4, p_min=1e-4)
    with pytest.raises(ModelError, match="above"):
        kept_within(ts, [(5, 1e-4)])


def test_step_rows_of_any_trajectory_order_and_any_selection() -> None:
    """Trajectories not in length order (a set put together by hand) and selections in any order: each row
    is still the fraction of the trajectory's visits to each state that take each action."""
    world = tiny()
    ts = enumerate_trajectories(world, doing_log_policy(value_iteration(world), 1.0), l_max=8, p_min=1e-5)
    perm = np.random.default_rng(0).permutation(ts.n_trajectories)
    shuffled = TrajectorySet(ts.node_parent, ts.node_action, ts.node_state, ts.node_depth, ts.leaf[perm],
                             ts.complete[perm], ts.log_p_doing[:, perm], ts.l_max)
    assert np.any(np.diff(shuffled.lengths) < 0)
    got = step_matrix(world, shuffled).toarray()
    expected = np.zeros_like(got)
    for j in range(shuffled.n_trajectories):
        states, actions = shuffled.states(j)[:-1], [ACTIONS.index(a) for a in shuffled.actions(j)]
        for s, a in zip(states, actions, strict=True):
            expected[s * world.n_actions + a, j] += 1.0 / np.sum(states == s)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=0)
    pick = np.array([5, 0, 3, 3, ts.n_trajectories - 1])
    assert _same_matrix(step_rows(world, ts).select(pick).matrix(), step_matrix(world, ts)[:, pick])
    assert step_rows(world, ts).select(np.array([], dtype=np.int64)).matrix().shape == (
        world.n_states * world.n_actions, 0)


def test_log_showing_with_allowed_in_place_is_the_plain_formula() -> None:
    rng = np.random.default_rng(1)
    obs = np.log(rng.dirichlet(np.ones(4), size=50).T)  # [h, j]
    obs[2] = -np.inf  # a hypothesis the prior rules out
    allowed = rng.random(obs.shape) < 0.7
    allowed[:, 0] = True
    for alpha in (0.0, 0.5, 3.0):
        scores = np.zeros_like(obs) if alpha == 0 else alpha * obs
        scores = np.where(np.isneginf(scores).all(axis=1, keepdims=True), 0.0, scores)
        scores = np.where(allowed, scores, -np.inf)
        top = scores.max(axis=1, keepdims=True)
        plain = scores - (np.log(np.exp(scores - top).sum(axis=1, keepdims=True)) + top)
        np.testing.assert_allclose(log_showing(obs, alpha, allowed), plain, rtol=1e-13, atol=1e-13)
        copy = obs.copy()
        assert log_showing(copy, alpha, allowed, out=copy) is copy  # in place
        assert copy.tobytes() == log_showing(obs, alpha, allowed).tobytes()


def _per_setting(monkeypatch) -> None:
    """The fit as it was: every (lambda, l_max, p_min) enumerated and scored on its own."""
    monkeypatch.setattr(fitting, "_showing_task", lambda keys: [fitting._showing_key(k) for k in keys])


def _demos(world, rng, n: int = 6):
    policy = np.exp(doing_log_policy(value_iteration(world), 1.0))
    out = []
    for h in range(world.n_hypotheses):
        for i in range(n):
            path = fitting.simulate_policy(world, policy, h, rng, max_steps=40)
            if not world.absorbing[path[-1]]:
                continue
            out.append(demonstration_from_states(world, path, demo=f"{h}-{i}", hypothesis=world.hypotheses[h],
                                                 condition=("do", "show")[i % 2], participant=f"p{i}"))
    return out


@pytest.mark.parametrize(("name", "reading", "observing", "epsilon"), [
    ("exp2", None, "raw", 1e-4), ("exp2", None, "set", 0.0), ("exp1", "own", "raw", 1e-4), ("exp1", "own", "set", 1e-3),
])
def test_fit_on_the_filtered_sets_equals_the_fit_on_each_own_set(monkeypatch, name, reading, observing, epsilon):
    world = load_world(name)
    if reading:
        world = with_goal_reading(world, reading)
    demos = _demos(world, np.random.default_rng(7))
    # lambda 0.003 near-greedy (settings with the same set); no set at l_max 3 on exp2 (its goal is 5 away)
    grid = fitting.FitGrid(temperatures=(0.003, 0.01, 0.5, 2.0), l_maxes=(3, 5, 7, 9), p_mins=(1e-6, 1e-4, 1e-2),
                           alphas=(0.0, 1.0, 4.0))
    fast = fitting.fit_models(world, demos, grid=grid, epsilon=epsilon, observing=observing, jobs=1)
    with monkeypatch.context() as m:
        _per_setting(m)
        slow = fitting.fit_models(world, demos, grid=grid, epsilon=epsilon, observing=observing, jobs=1)
    assert fast.showing_table.tobytes() == slow.showing_table.tobytes()
    assert fast.doing_table.tobytes() == slow.doing_table.tobytes()
    assert fast.groups == slow.groups
    assert fast.notes == slow.notes
    assert np.isfinite(fast.showing_table).any()
    assert any("no trajectory" in n for n in fast.notes) == (name == "exp2")


def test_fit_where_the_largest_set_is_over_the_budget_scores_each_setting_on_its_own(monkeypatch):
    """The largest set of a lambda over the memory budget: the others are enumerated on their own, and that
    setting gets its note, as without the nesting."""
    world = load_world("exp2")
    demos = _demos(world, np.random.default_rng(3))
    grid = fitting.FitGrid(temperatures=(0.05, 2.0), l_maxes=(7, 11), p_mins=(1e-8, 1e-4), alphas=(1.0,))
    fast = fitting.fit_models(world, demos, grid=grid, max_model_mb=1.0, jobs=1)
    with monkeypatch.context() as m:
        _per_setting(m)
        slow = fitting.fit_models(world, demos, grid=grid, max_model_mb=1.0, jobs=1)
    assert fast.showing_table.tobytes() == slow.showing_table.tobytes()
    assert fast.notes == slow.notes
    over = [n for n in fast.notes if "l_max=11 p_min=1e-08" in n]
    assert over and np.isfinite(fast.showing_table[:, 1, 0]).all()  # lambda 2, l_max 7 still scored


def test_the_enumeration_takes_a_second_thread_only_when_asked_and_a_core_is_there(monkeypatch) -> None:
    """By default one thread (no pool is started); threads=2 starts one where the process may use two
    cores, and not where it may use one. The set is the same either way, to the bit."""
    import concurrent.futures

    from pedirl_ros.core import trajectories

    world = load_world("exp2")
    log_pi = doing_log_policy(value_iteration(world), 1.0)
    monkeypatch.setattr(trajectories, "_MIN_ROWS_PER_THREAD", 64)
    started = []
    real = concurrent.futures.ThreadPoolExecutor
    monkeypatch.setattr(concurrent.futures, "ThreadPoolExecutor", lambda *a, **k: started.append(k) or real(*a, **k))
    monkeypatch.setattr(trajectories, "_usable_cores", lambda: 2)
    one = enumerate_trajectories(world, log_pi, l_max=9, p_min=1e-6)
    assert started == []
    two = enumerate_trajectories(world, log_pi, l_max=9, p_min=1e-6, threads=2)
    assert started == [{"max_workers": 2}]
    monkeypatch.setattr(trajectories, "_usable_cores", lambda: 1)
    enumerate_trajectories(world, log_pi, l_max=9, p_min=1e-6, threads=2)
    assert len(started) == 1
    assert _actions(one, range(one.n_trajectories)) == _actions(two, range(two.n_trajectories))
    assert one.log_p_doing.tobytes() == two.log_p_doing.tobytes()
