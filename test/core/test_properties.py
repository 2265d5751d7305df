"""Property-based tests of the core over random small worlds and the issue's parameter ranges.

Worlds: 1..4 x 1..4 grids with walls, 1..3 features, absorbing cells, 1..3 hypotheses with random rewards.
Parameters: lambda (a temperature) in [1e-3, 1e3] (log-uniform), alpha in [0, 50], p_min in [0, 0.5].
Everything is checked against brute force written here in plain Python: a breadth-first search for
reachability, and an enumeration of every action sequence (no pruning) for the kept set of Algorithm 1.
PEDIRL_PROPERTY_EXAMPLES=2000 runs a longer search than CI's 60 examples per property.
"""

from __future__ import annotations

import math
import os
from collections import deque
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from pedirl_ros.core.errors import ModelError, WorldError
from pedirl_ros.core.model import ModelParams, TrajectoryModel, build_model
from pedirl_ros.core.observer import IncrementalObserver, batch_log_posterior
from pedirl_ros.core.planning import logsumexp
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.world import ACTION_DELTAS, World, world_from_dict

SETTINGS = settings(
    max_examples=int(os.environ.get("PEDIRL_PROPERTY_EXAMPLES", "60")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
BORDER = 1e-9
"""Trajectories whose best log probability is this close to log p_min may fall either side (rounding)."""

FEATURE_SYMBOLS = "abc"
GOAL, WALL = "g", "#"


# --------------------------------------------------------------------------- strategies


@st.composite
def world_specs(draw: st.DrawFn, *, reachable: bool | None = True) -> dict[str, Any]:
    """A world file as a dict; `reachable` True/False asks for a start that can/cannot reach a goal."""
    width = draw(st.integers(1, 4))
    height = draw(st.integers(1 if width > 1 else 2, 4))
    n_features = draw(st.integers(1, 3))
    cell_symbol = st.sampled_from([*FEATURE_SYMBOLS[:n_features], GOAL, WALL])
    rows = [[draw(cell_symbol) for _ in range(width)] for _ in range(height)]
    free = [(x, y) for y in range(height) for x in range(width) if rows[height - 1 - y][x] not in (WALL, GOAL)]
    assume(free)
    assume(any(GOAL in row for row in rows))
    start = draw(st.sampled_from(free))
    if reachable is not None:
        assume(_reaches_goal(rows, start) == reachable)
    n_hypotheses = draw(st.integers(1, 3))
    discount = draw(st.sampled_from([0.5, 0.9, 0.99, 1.0]))
    # With discount 1 a positive reward on a free cell has no finite optimum; keep those rewards <= 0 there.
    high = 0.0 if discount == 1.0 else 5.0
    reward = st.floats(-5.0, high, allow_nan=False, allow_infinity=False)
    features = [f"f{i}" for i in range(n_features)]
    hypotheses = {
        f"h{k}": {f: draw(reward) for f in features} | {"goal": draw(st.floats(-5.0, 20.0))}
        for k in range(n_hypotheses)
    }
    legend: dict[str, Any] = {s: {"feature": f} for s, f in zip(FEATURE_SYMBOLS, features, strict=False)}
    legend[GOAL] = {"feature": "goal", "absorbing": True}
    legend[WALL] = {"wall": True}
    return {
        "grid": "\n".join(" ".join(row) for row in rows),
        "legend": legend,
        "start": list(start),
        "hypotheses": hypotheses,
        "discount": discount,
    }


def _reaches_goal(rows: list[list[str]], start: tuple[int, int]) -> bool:
    """Plain breadth-first search over the grid: can the start enter a goal cell?"""
    height, width = len(rows), len(rows[0])
    seen, queue = {start}, deque([start])
    while queue:
        x, y = queue.popleft()
        for dx, dy in ((0, 1), (0, -1), (-1, 0), (1, 0)):
            nx, ny = x + dx, y + dy
            if not (0 <= nx < width and 0 <= ny < height) or (nx, ny) in seen:
                continue
            symbol = rows[height - 1 - ny][nx]
            if symbol == GOAL:
                return True
            if symbol != WALL:
                seen.add((nx, ny))
                queue.append((nx, ny))
    return False


temperatures = st.one_of(st.sampled_from([1e-3, 1e3]), st.floats(-3.0, 3.0).map(lambda e: 10.0**e))
alphas = st.one_of(st.sampled_from([0.0, 50.0]), st.floats(0.0, 50.0))
p_mins = st.one_of(st.sampled_from([0.0, 0.5]), st.floats(0.0, 0.5, exclude_max=True), st.just(0.5 - 1e-12))
l_maxes = st.integers(1, 6)


def _params(temperature: float, alpha: float, p_min: float, l_max: int, cutoff: bool) -> ModelParams:
    return ModelParams(temperature=temperature, alpha=alpha, p_min=p_min, l_max=l_max, include_cutoff=cutoff)


# --------------------------------------------------------------------------- brute force


def brute_force_paths(world: World, log_pi: np.ndarray, l_max: int, include_cutoff: bool):
    """Every path from the start of at most l_max actions: (actions, log_p[h]) for the complete ones
    (ending on entering an absorbing cell) and, with include_cutoff, the ones still running at l_max."""
    out: list[tuple[str, np.ndarray]] = []

    def walk(state: int, actions: str, log_p: np.ndarray) -> None:
        if len(actions) == l_max:
            if include_cutoff:
                out.append((actions, log_p))
            return
        for a in range(world.n_actions):
            nxt = int(world.next_state[state, a])
            if nxt < 0:
                continue
            step = log_p + log_pi[:, state, a]
            if world.absorbing[nxt]:
                out.append((actions + "^v<>"[a], step))
            else:
                walk(nxt, actions + "^v<>"[a], step)

    walk(world.start, "", np.zeros(world.n_hypotheses))
    return out


def kept_actions(model: TrajectoryModel) -> set[str]:
    ts = model.trajectories
    return {ts.actions(j) for j in range(ts.n_trajectories)}


# --------------------------------------------------------------------------- properties


@SETTINGS
@given(spec=world_specs(reachable=None))
def test_unreachable_absorbing_is_a_clear_world_error(spec: dict[str, Any]) -> None:
    rows = [line.split() for line in spec["grid"].split("\n")]
    reachable = _reaches_goal(rows, tuple(spec["start"]))
    if reachable:
        world = world_from_dict(spec, source="random.yaml")
        assert world.distance_to_absorbing()[world.start] >= 1
    else:
        with pytest.raises(WorldError, match=r"random\.yaml: unreachable goal"):
            world_from_dict(spec, source="random.yaml")


@SETTINGS
@given(spec=world_specs(), temperature=temperatures, alpha=alphas, p_min=p_mins, l_max=l_maxes,
       cutoff=st.booleans())
def test_model_is_finite_normalised_and_matches_brute_force(
    spec: dict[str, Any], temperature: float, alpha: float, p_min: float, l_max: int, cutoff: bool
) -> None:
    world = world_from_dict(spec, source="random.yaml")
    params = _params(temperature, alpha, p_min, l_max, cutoff)
    try:
        model = build_model(world, params)
    except ModelError as exc:
        # Only allowed when brute force finds nothing above p_min either (a clear error, not an empty set).
        assert "raise l_max or lower p_min" in str(exc)
        q_only = build_model_policy(world, temperature)
        log_p_min = math.log(params.p_min) if params.p_min > 0 else -math.inf
        best = [float(np.max(lp)) for _, lp in brute_force_paths(world, q_only, l_max, cutoff)]
        assert all(b <= log_p_min + BORDER for b in best)
        return

    # No NaN anywhere; +inf nowhere; -inf only where an action is unavailable (or the state absorbing).
    unavailable = (world.next_state < 0)[None] | world.absorbing[None, :, None]
    for name in ("q", "log_pi"):
        values = getattr(model, name)
        assert not np.isnan(values).any(), name
        assert np.array_equal(np.isneginf(values), np.broadcast_to(unavailable, values.shape)), name
    for values in (model.log_p_doing, model.log_p_observing, model.log_p_showing, model.log_distribution("doing")):
        assert not np.isnan(values).any()
        assert not np.isposinf(values).any()

    # Each distribution sums to one along its own axis.
    movable = ~world.absorbing & (world.next_state >= 0).any(axis=1)
    np.testing.assert_allclose(np.exp(logsumexp(model.log_pi[:, movable], axis=2)), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.exp(model.log_p_observing).sum(axis=0), 1.0, atol=1e-9)
    for mode in ("showing", "doing"):
        np.testing.assert_allclose(np.exp(model.log_distribution(mode)).sum(axis=1), 1.0, atol=1e-9)
        policy = model.state_action_policy(mode)
        assert np.all(np.isfinite(policy)) and np.all(policy >= 0)
        np.testing.assert_allclose(policy[:, movable].sum(axis=2), 1.0, atol=1e-9)
        assert np.all(policy[:, world.next_state < 0] == 0)

    # The kept set is the one line 6 defines (brute force over every path, no pruning).
    log_p_min = math.log(params.p_min) if params.p_min > 0 else -math.inf
    surely, maybe = set(), set()
    brute = dict()
    for actions, log_p in brute_force_paths(world, model.log_pi, l_max, cutoff):
        best = float(np.max(log_p))
        brute[actions] = log_p
        if best > log_p_min + BORDER:
            surely.add(actions)
        if best > log_p_min - BORDER:
            maybe.add(actions)
    kept = kept_actions(model)
    assert surely <= kept <= maybe
    ts = model.trajectories
    for j in range(ts.n_trajectories):
        np.testing.assert_allclose(ts.log_p_doing[:, j], brute[ts.actions(j)], rtol=1e-9, atol=1e-9)


def build_model_policy(world: World, temperature: float) -> np.ndarray:
    """log_pi alone, for the brute-force check when the kept set is empty."""
    from pedirl_ros.core.planning import doing_log_policy, value_iteration

    return doing_log_policy(value_iteration(world), temperature)


@SETTINGS
@given(spec=world_specs(), temperature=temperatures, alpha=alphas, l_max=l_maxes, data=st.data())
def test_incremental_observer_equals_batch(
    spec: dict[str, Any], temperature: float, alpha: float, l_max: int, data: st.DataObject
) -> None:
    world = world_from_dict(spec, source="random.yaml")
    try:
        model = build_model(world, ModelParams(temperature=temperature, alpha=alpha, p_min=0.0, l_max=l_max))
    except ModelError:
        assume(False)
    weights = data.draw(st.lists(st.sampled_from([0.0, 0.1, 1.0, 3.0]), min_size=world.n_hypotheses,
                                 max_size=world.n_hypotheses).filter(lambda w: sum(w) > 0))
    log_prior = log_prior_from(np.array(weights), world.n_hypotheses)
    observer = IncrementalObserver(model.log_pi, log_prior)
    ts = model.trajectories
    picks = data.draw(st.lists(st.integers(0, ts.n_trajectories - 1), min_size=1, max_size=4))
    for j in picks:
        observer.reset()
        np.testing.assert_allclose(observer.log_posterior, log_prior)
        states = ts.states(j)[:-1]
        actions = np.array(["^v<>".index(c) for c in ts.actions(j)], dtype=np.int64)
        for t in range(len(actions)):
            incremental = observer.update(int(states[t]), int(actions[t]))
            batch = batch_log_posterior(model.log_pi, states[: t + 1], actions[: t + 1], log_prior)
            np.testing.assert_allclose(np.exp(incremental), np.exp(batch), rtol=1e-9, atol=1e-12)
            assert abs(np.exp(incremental).sum() - 1.0) < 1e-9
            # By hand: prior times the product of the step probabilities, normalised.
            joint = np.array([weights[h] * np.prod(np.exp(model.log_pi[h, states[: t + 1], actions[: t + 1]]))
                              for h in range(world.n_hypotheses)])
            if joint.max() > 1e-200:
                np.testing.assert_allclose(np.exp(incremental), joint / joint.sum(), rtol=1e-6, atol=1e-12)
        if np.allclose(weights, weights[0]):
            # Uniform prior: the observer's final belief is Eq. 3's P_observing(R | j) of the model.
            np.testing.assert_allclose(np.exp(observer.log_posterior), np.exp(model.log_p_observing[:, j]),
                                       rtol=1e-9, atol=1e-12)


@SETTINGS
@given(spec=world_specs(), temperature=temperatures, p_low=p_mins, p_high=p_mins, l_max=l_maxes,
       cutoff=st.booleans())
def test_larger_p_min_gives_a_subset(
    spec: dict[str, Any], temperature: float, p_low: float, p_high: float, l_max: int, cutoff: bool
) -> None:
    p_low, p_high = sorted((p_low, p_high))
    world = world_from_dict(spec, source="random.yaml")
    sets = []
    for p_min in (p_low, p_high):
        try:
            sets.append(kept_actions(build_model(world, _params(temperature, 1.0, p_min, l_max, cutoff))))
        except ModelError:
            sets.append(set())
    assert sets[1] <= sets[0]


@SETTINGS
@given(spec=world_specs(), temperature=temperatures, data=st.data())
def test_random_walks_keep_the_observer_finite(spec: dict[str, Any], temperature: float,
                                               data: st.DataObject) -> None:
    """Any legal path, however unlikely (lambda = 1e-3 makes most moves nearly impossible), gives a
    finite, normalised posterior: log space does not underflow to 0/0."""
    world = world_from_dict(spec, source="random.yaml")
    log_pi = build_model_policy(world, temperature)
    observer = IncrementalObserver(log_pi, log_prior_from(None, world.n_hypotheses))
    state = world.start
    for _ in range(data.draw(st.integers(1, 30))):
        if world.absorbing[state]:
            break
        moves = np.flatnonzero(world.next_state[state] >= 0)
        action = int(data.draw(st.sampled_from(moves.tolist())))
        posterior = observer.update(state, action)
        assert np.all(np.isfinite(posterior))
        assert abs(np.exp(posterior).sum() - 1.0) < 1e-9
        state = int(world.next_state[state, action])


def test_deltas_match_the_documented_action_order() -> None:
    """The brute force above spells actions '^v<>' with (dx, dy) up, down, left, right."""
    assert ACTION_DELTAS.tolist() == [[0, 1], [0, -1], [-1, 0], [1, 0]]
