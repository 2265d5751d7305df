"""value_iteration (changed-set backups over every hypothesis at once) against a plain reference: synchronous
value iteration in pure Python, one state and hypothesis at a time, on random small worlds with walls,
negative features, several goals and both goal readings."""

from __future__ import annotations

import numpy as np
import pytest

from pedirl_ros.core.errors import WorldError
from pedirl_ros.core.planning import value_iteration
from pedirl_ros.core.world import World, world_from_dict

LEGEND = {".": {"feature": "white"}, "o": {"feature": "orange"}, "p": {"feature": "purple"},
          "#": {"wall": True},
          "a": {"feature": "goal_a", "absorbing": True}, "b": {"feature": "goal_b", "absorbing": True}}


def reference_q(world: World, discount: float, tol: float = 1e-12) -> list[list[list[float]]]:
    """Q[h][s][a] by the textbook loop: V(s) = max_a R(s') + discount * V(s') (V = 0 past an s' that is
    absorbing under h), iterated over all states until nothing moves; -inf for unavailable actions and
    for every action of a state absorbing under h."""
    n_h, n_s, n_a = world.n_hypotheses, world.n_states, world.n_actions
    ends = world.absorbing_by_hypothesis.tolist()
    nxt = world.next_state.tolist()
    reward = world.reward.tolist()
    q = [[[-np.inf] * n_a for _ in range(n_s)] for _ in range(n_h)]
    for h in range(n_h):
        value = [0.0] * n_s
        for _ in range(100_000):
            new = [0.0] * n_s
            for s in range(n_s):
                if ends[h][s]:
                    continue
                best = -np.inf
                for a in range(n_a):
                    s2 = nxt[s][a]
                    if s2 >= 0:
                        best = max(best, reward[h][s2] + discount * (0.0 if ends[h][s2] else value[s2]))
                new[s] = best if best > -np.inf else 0.0
            moved = max(abs(x - y) for x, y in zip(new, value, strict=True))
            value = new
            if moved <= tol:
                break
        for s in range(n_s):
            if ends[h][s]:
                continue
            for a in range(n_a):
                s2 = nxt[s][a]
                if s2 >= 0:
                    q[h][s][a] = reward[h][s2] + discount * (0.0 if ends[h][s2] else value[s2])
    return q


def random_world(rng: np.random.Generator, reading: str) -> World:
    """A random world the loader accepts (walls may cut every goal off the start: then draw again)."""
    while True:
        try:
            return _draw_world(rng, reading)
        except WorldError:
            continue


def _draw_world(rng: np.random.Generator, reading: str) -> World:
    width, height = int(rng.integers(2, 7)), int(rng.integers(2, 6))
    cells = rng.choice([".", "o", "p", "#"], size=(height, width), p=[0.45, 0.2, 0.15, 0.2])
    free = [(x, y) for y in range(height) for x in range(width)]
    order = rng.permutation(len(free))
    start, goal_a, goal_b = (free[int(i)] for i in order[:3])
    for (x, y), symbol in ((start, "."), (goal_a, "a"), (goal_b, "b")):
        cells[height - 1 - y, x] = symbol  # the grid's first text row is the top row
    grid = "\n".join(" ".join(row) for row in cells)
    hypotheses = {}
    for k in range(int(rng.integers(1, 5))):
        hypotheses[f"H{k}"] = {"orange": float(rng.choice([0.0, -1.0, -3.5, 0.5])),
                               "purple": float(rng.choice([0.0, -2.0, 1.0])),
                               "goal_a": float(rng.choice([0.0, 10.0])), "goal_b": float(rng.choice([0.0, 5.0]))}
    data = {"name": "random", "grid": grid, "legend": LEGEND, "start": list(start),
            "rewards": {"white": -0.1, "orange": 0, "purple": 0, "goal_a": 0, "goal_b": 0},
            "hypotheses": hypotheses, "goal_reading": reading, "discount": float(rng.choice([0.5, 0.9, 0.99]))}
    return world_from_dict(data)


@pytest.mark.parametrize("reading", ["all", "own"])
def test_value_iteration_equals_the_plain_reference(reading: str) -> None:
    rng = np.random.default_rng(11 if reading == "all" else 12)
    checked = 0
    for _ in range(60):
        world = random_world(rng, reading)
        q = value_iteration(world)
        expected = np.array(reference_q(world, world.discount))
        assert q.shape == expected.shape
        np.testing.assert_array_equal(np.isneginf(q), np.isneginf(expected))
        finite = np.isfinite(expected)
        np.testing.assert_allclose(q[finite], expected[finite], rtol=0, atol=1e-8)
        checked += int(finite.sum())
    assert checked > 500  # the worlds were not all walls


def test_value_iteration_with_a_given_reward_and_discount() -> None:
    """A reward array of another height (e.g. one learned) ends on every absorbing cell."""
    rng = np.random.default_rng(3)
    world = random_world(rng, "own")
    reward = rng.normal(size=(2, world.n_states)) - 1.0
    q = value_iteration(world, reward, discount=0.8)
    value = np.zeros((2, world.n_states))
    nxt = world.next_state
    for _ in range(2000):
        new = np.zeros_like(value)
        for h in range(2):
            for s in range(world.n_states):
                if world.absorbing[s]:
                    continue
                options = [reward[h, s2] + 0.8 * (0.0 if world.absorbing[s2] else value[h, s2])
                           for s2 in nxt[s] if s2 >= 0]
                new[h, s] = max(options) if options else 0.0
        value = new
    for h in range(2):
        for s in range(world.n_states):
            for a in range(world.n_actions):
                s2 = nxt[s, a]
                if world.absorbing[s] or s2 < 0:
                    assert np.isneginf(q[h, s, a])
                else:
                    expected = reward[h, s2] + 0.8 * (0.0 if world.absorbing[s2] else value[h, s2])
                    assert q[h, s, a] == pytest.approx(expected, abs=1e-8)
