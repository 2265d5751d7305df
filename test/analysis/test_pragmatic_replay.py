"""`pedirl analyze --observer pragmatic` (analysis.replay): the pragmatic observer offline, and its off-tree
fallback reported in the episode's notes instead of passing silently."""

from __future__ import annotations

import numpy as np

from pedirl_ros.analysis.replay import ObserverConfig, ObserverModel, analyze_episode
from pedirl_ros.bag.episodes import Episode
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.pragmatic import pragmatic_log_posterior
from pedirl_ros.core.world import load_world


def _episode(world, cells: list[tuple[int, int]], hypothesis: str) -> Episode:
    positions = np.array([[x + 0.5, y + 0.5] for x, y in cells])
    return Episode(condition="show", index=0, hypothesis=hypothesis, episode_id="1", world=world.name,
                   mode="showing", start_ns=0, end_ns=1, complete=True, positions=positions,
                   belief=np.zeros((0, world.n_hypotheses)), belief_steps=np.zeros(0, dtype=np.int64),
                   belief_hypotheses=None)


def _cells(world, states) -> list[tuple[int, int]]:
    return [world.cell(int(s)) for s in states]


def test_offline_pragmatic_equals_the_batch_form_on_a_kept_trajectory() -> None:
    world = load_world("exp2")
    model = build_model(world, ModelParams(l_max=9))
    observer = ObserverModel(world, ObserverConfig(model="pragmatic", l_max=9))
    h = world.hypothesis_index("oxo")
    j = int(model.top(h, "showing", 1)[0])
    result = analyze_episode(_episode(world, _cells(world, model.trajectories.states(j)), "oxo"), observer)
    expected = np.exp(pragmatic_log_posterior(model.log_p_showing, model.log_prior)[h, j])
    assert abs(result.final_p_true - expected) < 1e-12
    assert not any("kept set" in n for n in result.notes)


def test_off_tree_fallback_is_noted() -> None:
    world = load_world("exp2")
    observer = ObserverModel(world, ObserverConfig(model="pragmatic", l_max=7))
    # Up and down from the start, then to the goal: 11 actions > l_max = 7, so it leaves the kept set.
    cells = [(0, 2), (0, 3), (0, 2), (0, 3), (0, 2), (0, 3), (0, 2), (1, 2), (2, 2), (3, 2), (4, 2), (5, 2)]
    result = analyze_episode(_episode(world, cells, "ooo"), observer)
    notes = [n for n in result.notes if "kept set" in n]
    assert len(notes) == 1 and "literal observer from there" in notes[0]
    assert np.isclose(result.posterior[-1].sum(), 1.0)
