"""Goal readings (world field `goal_reading`): which absorbing cells end the episode under each hypothesis."""

from __future__ import annotations

import numpy as np
import pytest

from pedirl_ros.core.errors import ModelError, WorldError
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.planning import value_iteration
from pedirl_ros.core.showing import demonstrable
from pedirl_ros.core.world import load_world, with_goal_reading, world_from_dict

LEGEND = {".": {"feature": "white"},
          "a": {"feature": "goal_a", "absorbing": True}, "b": {"feature": "goal_b", "absorbing": True}}


def _world(reading: str = "own", grid: str = "a . . b\n. . . .", **extra):
    data = {"name": "two", "grid": grid, "legend": LEGEND, "start": [1, 0],
            "rewards": {"white": 0, "goal_a": 0, "goal_b": 0},
            "hypotheses": {"A": {"goal_a": 10}, "B": {"goal_b": 10}}, "goal_reading": reading, **extra}
    return world_from_dict(data)


def test_absorbing_by_hypothesis():
    own, every = _world("own"), _world("all")
    a, b = own.state((0, 1)), own.state((3, 1))
    assert own.absorbing[a] and own.absorbing[b]
    assert own.absorbing_by_hypothesis[:, [a, b]].tolist() == [[True, False], [False, True]]
    assert every.absorbing_by_hypothesis[:, [a, b]].all()
    assert _world("all").goal_reading == "all" and world_from_dict(
        {k: v for k, v in {"name": "x", "grid": "a .", "legend": LEGEND, "start": [1, 0],
                           "hypotheses": {"A": {}}}.items()}).goal_reading == "all"  # the default


def test_under_own_another_goal_is_an_ordinary_cell_to_the_doer():
    """Q* of hypothesis A under "own" equals Q* in the same world where b is a plain white cell."""
    own = _world("own")
    plain = world_from_dict({"name": "plain", "grid": "a . . .\n. . . .", "legend": LEGEND, "start": [1, 0],
                             "rewards": {"white": 0, "goal_a": 0}, "hypotheses": {"A": {"goal_a": 10}}})
    q_own, q_plain = value_iteration(own), value_iteration(plain)
    np.testing.assert_allclose(q_own[0], q_plain[0])
    b = own.state((3, 1))
    assert np.isfinite(q_own[0, b]).any() and np.isneginf(q_own[1, b]).all()
    q_all = value_iteration(_world("all"))
    assert np.isneginf(q_all[0, b]).all()


def test_demonstrators_only_demonstrate_their_own_goal():
    world = load_world("exp1")
    model = build_model(world, ModelParams(temperature=2.0, l_max=6))
    ts = model.trajectories
    final = ts.node_state[ts.leaf]
    allowed = demonstrable(world, ts)
    assert allowed is not None
    for h in range(world.n_hypotheses):
        elsewhere = ~world.absorbing_by_hypothesis[h, final]
        assert elsewhere.any()
        for mode in ("showing", "doing"):
            p = np.exp(model.log_distribution(mode)[h])
            assert p[elsewhere].sum() == 0 and p.sum() == pytest.approx(1.0)
        # the observer still weighs a path that ends at another goal by the product of its steps
        assert np.isfinite(model.log_p_doing[h, elsewhere]).all()
    every = build_model(with_goal_reading(world, "all"), ModelParams(temperature=2.0, l_max=6))
    assert demonstrable(every.world, every.trajectories) is None


def test_observing_set_option():
    """Eq. 3 with P_doing renormalised over the set: rows of P_observing still sum to 1; under "own" a path
    that ends in a goal is then decisive (no other doer produces it)."""
    world = load_world("exp1")
    raw = build_model(world, ModelParams(l_max=4))
    kept = build_model(world, ModelParams(l_max=4, observing="set"))
    np.testing.assert_allclose(np.exp(kept.log_p_observing).sum(axis=0), 1.0)
    h = world.hypothesis_index("&")
    j = kept.trajectories.find("^^>>")
    assert np.exp(kept.log_p_observing[h, j]) == pytest.approx(1.0)
    assert np.exp(raw.log_p_observing[h, j]) < 0.5
    with pytest.raises(ModelError, match="observing"):
        ModelParams(observing="cooked")


@pytest.mark.parametrize("reading, message", [("some", "expected one of all, own"), (True, "expected one of")])
def test_bad_goal_reading(reading, message):
    with pytest.raises(WorldError, match=message):
        _world(reading)


def test_own_needs_a_goal_per_hypothesis():
    data = {"name": "three", "grid": "a . b", "legend": LEGEND, "start": [1, 0],
            "rewards": {"white": 0, "goal_a": 0, "goal_b": 0},
            "hypotheses": {"A": {"goal_a": 10}, "B": {"goal_b": 10}, "C": {"goal_a": 5, "goal_b": 5}},
            "goal_reading": "own"}
    with pytest.raises(WorldError, match="hypothesis 'C' has no goal of its own"):
        world_from_dict(data)
    with pytest.raises(WorldError, match="goal reading"):
        with_goal_reading(_world("all"), "mine")


def test_own_goal_beyond_l_max_is_one_clear_error():
    world = _world("own", grid="a . . . . . b")
    with pytest.raises(ModelError, match="ends in hypothesis 'B'"):
        build_model(world, ModelParams(l_max=2))


def test_observing_flag_on_the_command_line(capsys):
    from pedirl_ros.cli.main import main

    assert main(["plan", "--world", "exp1", "--reward", "&", "--lmax", "4", "--observing", "set", "--json"]) == 0
    import json

    report = json.loads(capsys.readouterr().out)
    assert report["params"]["observing"] == "set"
    assert all(t["posterior_true"] == pytest.approx(1.0) for t in report["trajectories"])
    assert main(["plan", "--world", "exp1", "--reward", "&", "--lmax", "4", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["params"]["observing"] == "raw" and report["trajectories"][0]["actions"] == "^^>>"
    with pytest.raises(SystemExit):
        main(["plan", "--world", "exp1", "--observing", "cooked"])
