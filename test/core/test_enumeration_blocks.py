"""The enumeration's storage blocks, chunks and threads, and the fused showing, change nothing but speed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support.worlds import walled

from pedirl_ros.core import showing, trajectories
from pedirl_ros.core.planning import doing_log_policy, logsumexp, value_iteration
from pedirl_ros.core.world import load_world

FIELDS = ("node_parent", "node_action", "node_state", "node_depth", "leaf", "complete", "log_p_doing")


def _sets(world, temperature: float, l_max: int, p_min: float, include_cutoff: bool, monkeypatch) -> tuple:
    log_pi = doing_log_policy(value_iteration(world), temperature)
    reference = trajectories.enumerate_trajectories(world, log_pi, l_max=l_max, p_min=p_min,
                                                    include_cutoff=include_cutoff)
    # tiny blocks and chunks (many block and chunk boundaries, spare blocks reused), two threads on every level
    monkeypatch.setattr(trajectories, "_BLOCK_BYTES", 8 * (world.n_hypotheses + 2) * 37)
    monkeypatch.setattr(trajectories, "_CHUNK", 13)
    monkeypatch.setattr(trajectories, "_MIN_ROWS_PER_THREAD", 1)
    monkeypatch.setattr(trajectories, "_usable_cores", lambda: 2)
    small = trajectories.enumerate_trajectories(world, log_pi, l_max=l_max, p_min=p_min,
                                                include_cutoff=include_cutoff, threads=2)
    return reference, small


@pytest.mark.parametrize(("name", "temperature", "l_max", "p_min", "include_cutoff"),
                         [("exp2", 2.0, 11, 1e-6, False), ("exp1", 2.0, 8, 1e-6, True),
                          ("walled", 1.0, 7, 1e-5, True)])
def test_blocks_chunks_and_threads_give_the_same_set(name, temperature, l_max, p_min, include_cutoff,
                                                     monkeypatch) -> None:
    world = walled() if name == "walled" else load_world(name)
    reference, small = _sets(world, temperature, l_max, p_min, include_cutoff, monkeypatch)
    assert reference.n_trajectories > 20
    for field in FIELDS:
        a, b = getattr(reference, field), getattr(small, field)
        assert a.dtype == b.dtype and np.array_equal(a, b), field
    assert small.log_p_doing.flags.c_contiguous
    # every kept trajectory passes line 6 exactly on its stored log probability; the tree has no dead ends
    assert np.all(small.log_p_doing.max(axis=0) > np.log(p_min))
    has_child = np.zeros(len(small.node_parent), dtype=bool)
    has_child[small.node_parent[1:]] = True
    is_leaf = np.zeros(len(small.node_parent), dtype=bool)
    is_leaf[small.leaf] = True
    assert np.all(has_child | is_leaf)


@pytest.mark.parametrize("says", [0.0, 1.0])
@pytest.mark.parametrize(("name", "l_max", "p_min", "include_cutoff"),
                         [("exp2", 11, 1e-6, False), ("exp1", 8, 1e-6, True), ("walled", 7, 1e-5, True)])
def test_stores_reserved_too_small_grow_and_give_the_same_set(name, l_max, p_min, include_cutoff, says,
                                                               monkeypatch) -> None:
    # The stores are reserved at the estimate's bounds; were a bound ever too small (it is an estimate),
    # each store grows past it: here every bound says 1 (or 0: no length has trajectories that end, so
    # those found are moved in before the next length's), and every store grows, most many times.
    world = walled() if name == "walled" else load_world(name)
    log_pi = doing_log_policy(value_iteration(world), 2.0)
    reference = trajectories.enumerate_trajectories(world, log_pi, l_max=l_max, p_min=p_min,
                                                    include_cutoff=include_cutoff)
    estimate = trajectories.estimate_trajectory_set

    def too_small(*args, **kwargs):
        real = estimate(*args, **kwargs)
        return dataclasses.replace(real, nodes=says, trajectories=says, cutoff=says,
                                   by_depth=tuple((says, says) for _ in real.by_depth))

    monkeypatch.setattr(trajectories, "estimate_trajectory_set", too_small)
    monkeypatch.setattr(trajectories, "_CHUNK", 5)  # a growing segment is appended to between others
    grown = trajectories.enumerate_trajectories(world, log_pi, l_max=l_max, p_min=p_min,
                                                include_cutoff=include_cutoff)
    for field in FIELDS:
        a, b = getattr(reference, field), getattr(grown, field)
        assert a.dtype == b.dtype and np.array_equal(a, b), field
    assert grown.log_p_doing.flags.c_contiguous
    assert reference.n_trajectories > 20 and (not include_cutoff or not reference.complete.all())


def _unfused_showing(log_p_doing: np.ndarray, log_prior: np.ndarray, alpha: float) -> np.ndarray:
    joint = log_p_doing + log_prior[:, None]
    obs = joint - logsumexp(joint, axis=0, keepdims=True)
    scores = alpha * obs if alpha else np.zeros_like(obs)
    scores = np.where(np.isneginf(scores).all(axis=1, keepdims=True), 0.0, scores)
    return scores - logsumexp(scores, axis=1, keepdims=True)


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0, 3.0])
def test_fused_showing_equals_eqs_3_and_5(alpha: float, monkeypatch) -> None:
    monkeypatch.setattr(showing, "_BLOCK", 7)  # many blocks, a ragged last one
    rng = np.random.default_rng(3)
    log_p_doing = np.log(rng.random((4, 100))) * 20
    log_p_doing[1, ::3] = -np.inf
    with np.errstate(divide="ignore"):
        log_prior = np.log(np.array([0.5, 0.25, 0.25, 0.0]))  # the last hypothesis ruled out: a uniform row
    expected = _unfused_showing(log_p_doing, log_prior, alpha)
    np.testing.assert_allclose(showing.log_showing_from_doing(log_p_doing, log_prior, alpha), expected,
                               rtol=1e-12, atol=1e-12)
    obs = showing.log_observing(log_p_doing, log_prior)
    np.testing.assert_allclose(showing.log_showing(obs, alpha), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(showing.log_showing(obs.copy(), alpha, out=obs), expected, rtol=1e-12, atol=1e-12)
    doing_set = showing.log_doing_over_set(log_p_doing)
    np.testing.assert_allclose(np.exp(doing_set).sum(axis=1), 1.0, rtol=1e-12)


def test_showing_at_alpha_one_sums_a_vanishing_hypothesis_in_log_space(monkeypatch) -> None:
    # At alpha = 1 the normaliser is summed in linear space from Eq. 3's exponentials. A hypothesis that
    # every trajectory makes about e^-800 times less likely than another has P_observing below the
    # smallest double in every column: its row must come out of the log-space sum, finite and exact.
    monkeypatch.setattr(showing, "_BLOCK", 16)
    rng = np.random.default_rng(5)
    log_p_doing = np.log(rng.random((3, 50))) * 5
    log_p_doing[2] = log_p_doing[0] - 800.0 + rng.random(50)
    log_prior = np.full(3, -np.log(3))
    expected = _unfused_showing(log_p_doing, log_prior, 1.0)
    assert np.all(np.isfinite(expected))
    np.testing.assert_allclose(showing.log_showing_from_doing(log_p_doing, log_prior, 1.0), expected,
                               rtol=1e-12, atol=1e-12)
