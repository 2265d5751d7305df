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


def _tempting_world(reading: str = "own"):
    """b is B's goal next to the start and pays A 9.8 on entering it; A's own goal a (10) is 7 actions away
    (worth 10 * 0.99^6 = 9.4 from the start), so A's doer ends at b whenever b ends A's episode."""
    data = {"name": "tempting", "grid": "a . . . . . . . b", "legend": LEGEND, "start": [7, 0],
            "rewards": {"white": 0, "goal_a": 0, "goal_b": 0},
            "hypotheses": {"A": {"goal_a": 10, "goal_b": 9.8}, "B": {"goal_b": 10}}, "goal_reading": reading}
    return world_from_dict(data)


@pytest.mark.parametrize("weight", [0.0, 1.0, 10.0])
def test_belief_planner_honours_own(weight):
    """--planner belief under "own": R's demonstrations (showing, doing, best and sampled) end in R's own
    goal, and with an unlimited beam the showing path is the best J among the trajectories R may demonstrate
    (the exact model's set), the doing path the exact model's most probable doing trajectory."""
    from pedirl_ros.core.belief_planner import BeliefParams, BeliefPlanner, belief_showing_path
    from pedirl_ros.core.legibility import path_return
    from pedirl_ros.core.planning import logsumexp

    l_max = 8
    for world in (_tempting_world(), load_world("exp1")):
        model = build_model(world, ModelParams(l_max=l_max, p_min=0.0))
        ts = model.trajectories
        allowed = demonstrable(world, ts)
        assert allowed is not None
        params = BeliefParams(weight=weight, l_max=l_max, beam_width=10**6, per_cell=10**6)
        planner = BeliefPlanner(world, model.params, params)
        rng = np.random.default_rng(3)
        for h in range(world.n_hypotheses):
            demo = belief_showing_path(world, model.log_pi, model.q, h, model.log_prior, params)
            assert world.absorbing_by_hypothesis[h, demo.states[-1]]
            returns = np.array([path_return(world, h, ts.states(j)) for j in range(ts.n_trajectories)])
            j_all = returns + weight * (model.log_p_observing[h] - (model.log_prior[h] - logsumexp(model.log_prior)))
            assert demo.objective == pytest.approx(j_all[allowed[h] & ts.complete].max(), abs=1e-9)
            doing = planner.plan(h, "doing")
            assert doing.action_string == ts.actions(int(model.top(h, "doing", 1)[0]))
            for mode in ("showing", "doing"):
                for _ in range(5):
                    sampled = planner.plan(h, mode, selection="sample", rng=rng)
                    assert world.absorbing_by_hypothesis[h, sampled.states[-1]]
    # under "all" the tempting goal is A's to end at, for both planners
    every = _tempting_world("all")
    planner = BeliefPlanner(every, ModelParams(l_max=l_max), BeliefParams(weight=0.0, l_max=l_max))
    assert planner.plan("A", "doing").action_string == ">" and planner.plan("A", "showing").action_string == ">"


def test_belief_planner_own_goal_beyond_l_max_is_one_clear_error():
    from pedirl_ros.core.belief_planner import BeliefParams, BeliefPlanner

    planner = BeliefPlanner(_tempting_world(), ModelParams(l_max=6), BeliefParams(l_max=6))
    for mode in ("showing", "doing"):
        with pytest.raises(ModelError, match="no goal of hypothesis 'A' is reachable from the start within it"):
            planner.plan("A", mode)
    assert planner.plan("B", "doing").action_string == ">"


def test_observing_set_is_refused_by_the_belief_planner(capsys):
    """`--observing set` is the exact model's option: the belief planner refuses it in one line rather than
    answering with the raw observer (it used to: P_obs(& | ^^>>) 0.40 instead of 1.0)."""
    from pedirl_ros.cli.main import main

    assert main(["plan", "--world", "exp1", "--reward", "&", "--planner", "belief", "--observing", "set"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "observing 'set': the belief planner" in err, err
    assert main(["plan", "--world", "exp1", "--reward", "&", "--planner", "belief", "--json"]) == 0
