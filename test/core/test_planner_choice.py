"""`planner: auto`: exact enumeration when the estimate made before enumerating fits the budget, the belief
planner otherwise; `pedirl plan --planner exact|belief|auto` and `pedirl evaluate` use it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pedirl_ros.cli.main import main
from pedirl_ros.core.belief_planner import BeliefPlanner
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.model import ModelParams, TrajectoryModel
from pedirl_ros.core.planner_choice import build_planner, choose_planner
from pedirl_ros.core.world import ACTIONS, load_world

OWN_WORLD = """\
name: own
grid: |
  . . . . . . . g
  . . . . . . . .
  . . . . . . . .
  . . . . . . . .
  . . . . . . . .
  s . . . . . . .
legend:
  ".": white
  s: white
  g: {feature: goal, absorbing: true}
start: [0, 0]
rewards: {goal: 10}
hypotheses: {only: {}, other: {white: -1}}
"""


def test_auto_picks_exact_when_it_fits_and_belief_when_it_cannot() -> None:
    exp2 = load_world("exp2")
    choice = choose_planner(exp2, ModelParams())
    assert choice.planner == "exact" and "fits the budget" in choice.reason and choice.estimate is not None
    tight = choose_planner(exp2, ModelParams(l_max=11, max_model_mb=0.01))
    assert tight.planner == "belief" and "over the budget" in tight.reason
    office = choose_planner(load_world("office"), ModelParams())
    assert office.planner == "belief" and "longer than l_max=9" in office.reason
    assert choose_planner(exp2, ModelParams(), "belief").planner == "belief"
    with pytest.raises(ModelError, match="planner"):
        choose_planner(exp2, ModelParams(), "fastest")


def test_built_planners_and_the_fallback() -> None:
    exp2 = load_world("exp2")
    choice, built = build_planner(exp2, ModelParams())
    assert isinstance(built, TrajectoryModel) and choice.event_fields()["planner"] == "exact"
    # p_min so high that the estimate's bound is positive but nothing is kept: auto falls back
    choice, built = build_planner(exp2, ModelParams(p_min=0.4))
    assert isinstance(built, BeliefPlanner) and choice.planner == "belief"
    with pytest.raises(ModelError):
        build_planner(exp2, ModelParams(p_min=0.4), "exact")


def test_a_new_users_world_is_served_by_default(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """An 8 x 6 world, start and goal in opposite corners (12 actions) at the default l_max 9."""
    path = tmp_path / "own.yaml"
    path.write_text(OWN_WORLD)
    assert main(["plan", "--world", str(path), "--reward", "only", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["planner"] == "belief" and "12 actions" in report["planner_reason"]
    row = report["trajectories"][0]
    assert row["complete"] and row["cells"][0] == [0, 0] and row["cells"][-1] == [7, 5]
    assert len(row["actions"]) == row["length"] >= 12 and set(row["actions"]) <= set(ACTIONS)
    assert 0 < row["posterior_true"] <= 1 and row["p"] is None
    # asking for the exact planner there is one line, exit 2
    assert main(["plan", "--world", str(path), "--reward", "only", "--planner", "exact"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "l_max=9" in err


def test_plan_planner_flag(capsys: pytest.CaptureFixture) -> None:
    assert main(["plan", "--world", "exp2", "--reward", "oxo", "--planner", "belief", "--json"]) == 0
    belief = json.loads(capsys.readouterr().out)
    assert belief["planner"] == "belief" and belief["n_trajectories"] is None
    assert main(["plan", "--world", "exp2", "--reward", "oxo", "--json"]) == 0
    auto = json.loads(capsys.readouterr().out)
    assert auto["planner"] == "exact" and auto["n_trajectories"] > 0
    assert main(["plan", "--world", "exp2", "--reward", "oxo", "--planner", "belief", "--sample", "3",
                 "--seed", "2", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["trajectories"]) == 3
    assert main(["plan", "--world", "exp2", "--reward", "oxo", "--planner", "belief", "--lmax", "0"]) == 2
    assert capsys.readouterr().err.strip() == "pedirl plan: error: l_max (--lmax): expected an integer >= 1, got 0"


def test_lmax_is_the_belief_planners_l_max_too(capsys: pytest.CaptureFixture) -> None:
    """One knob: --lmax given bounds the belief planner's demonstrations (beyond the exact planner's limit of
    40 too); not given, the belief planner chooses each length from the gain. --horizon, its older name,
    still works and says so in one line."""
    base = ["plan", "--world", "exp2", "--reward", "oxo", "--planner", "belief", "--json"]
    assert main(base) == 0
    free = json.loads(capsys.readouterr().out)
    assert free["params"]["l_max"] is None and free["trajectories"][0]["length"] > 7
    for flags, warned in ((["--lmax", "7"], False), (["--horizon", "7"], True)):
        assert main([*base, *flags]) == 0
        out, err = capsys.readouterr()
        plan = json.loads(out)
        assert plan["params"]["l_max"] == 7 and 5 <= plan["trajectories"][0]["length"] <= 7
        assert err == ("pedirl plan: warning: --horizon is deprecated: use --lmax\n" if warned else "")
    assert main([*base, "--lmax", "60", "--mode", "doing"]) == 0  # no enumeration: no limit of 40
    assert json.loads(capsys.readouterr().out)["params"]["l_max"] == 60
    assert main(["plan", "--world", "exp2", "--reward", "oxo", "--lmax", "7", "--json"]) == 0  # auto: exact
    exact = json.loads(capsys.readouterr().out)
    assert exact["planner"] == "exact" and exact["params"]["l_max"] == 7
    assert max(r["length"] for r in exact["trajectories"]) <= 7


def test_evaluate_on_the_office(capsys: pytest.CaptureFixture) -> None:
    assert main(["evaluate", "--world", "office", "--samples", "2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["planner"] == "belief" and report["planner_requested"] == "auto"
    cells = {c["demonstrator"]: c for c in report["cells"]}
    assert cells["showing (belief)"]["final_mean"] > cells["doing"]["final_mean"]


def _count_calls(monkeypatch: pytest.MonkeyPatch, name: str, function, modules) -> list[str]:
    """Replace `name` in each of `modules` by `function` that also appends the calling module's name to the
    list returned."""
    calls: list[str] = []

    def counted(module_name: str):
        def run(*args, **kwargs):
            calls.append(module_name)
            return function(*args, **kwargs)
        return run

    for module in modules:
        monkeypatch.setattr(module, name, counted(module.__name__))
    return calls


@pytest.mark.parametrize(("world_name", "l_max", "expected"), [("exp2", 8, "exact"), ("office", 9, "belief")])
def test_auto_runs_value_iteration_once(monkeypatch: pytest.MonkeyPatch, world_name: str, l_max: int,
                                        expected: str) -> None:
    """`auto` computes Q* for its choice and hands it to the planner it builds: one value iteration, and
    the planner's Q* is the one a planner built on its own computes."""
    import pedirl_ros.core.belief_planner as belief_module
    import pedirl_ros.core.model as model_module
    import pedirl_ros.core.planner_choice as choice_module
    from pedirl_ros.core.planning import value_iteration

    calls = _count_calls(monkeypatch, "value_iteration", value_iteration, (belief_module, model_module, choice_module))
    world = load_world(world_name)
    params = ModelParams(l_max=l_max)
    choice, planner = build_planner(world, params, "auto")
    assert choice.planner == expected
    assert len(calls) == 1, calls
    np.testing.assert_array_equal(planner.q, value_iteration(world, discount=params.discount))


@pytest.mark.parametrize(("world_name", "l_max", "p_min"), [("exp2", 8, 1e-5), ("exp2", 11, 1e-6), ("exp2", 10, 1e-8)])
def test_auto_hands_its_bound_to_the_enumeration_once(monkeypatch: pytest.MonkeyPatch, world_name: str, l_max: int,
                                                      p_min: float) -> None:
    """`auto` computes the best completions and the set's bound once, for its choice, and the enumeration
    uses them: the kept set and P_showing are those of a model built on its own, and the choice's
    completions are left as they were."""
    import pedirl_ros.core.planner_choice as choice_module
    import pedirl_ros.core.trajectories as trajectories_module
    from pedirl_ros.core.model import build_model
    from pedirl_ros.core.trajectories import best_completion

    world = load_world(world_name)
    params = ModelParams(l_max=l_max, p_min=p_min)
    reference = build_model(world, params)
    calls = _count_calls(monkeypatch, "best_completion", best_completion, (choice_module, trajectories_module))
    choice, model = build_planner(world, params, "auto")
    assert choice.planner == "exact" and calls == ["pedirl_ros.core.planner_choice"]
    kept = choice.completion.copy()
    np.testing.assert_array_equal(model.trajectories.lengths, reference.trajectories.lengths)
    np.testing.assert_array_equal(model.trajectories.log_p_doing, reference.trajectories.log_p_doing)
    np.testing.assert_array_equal(model.log_p_showing, reference.log_p_showing)
    assert all(model.trajectories.actions(j) == reference.trajectories.actions(j)
               for j in range(model.trajectories.n_trajectories))
    np.testing.assert_array_equal(choice.completion, kept)
