"""`pedirl reproduce`: the exp1 effect as drawn in Figure 1, the Figure 2b ordering at the documented settings,
PNG output; and the sample / metrics / mlirl / fit commands end to end."""

from __future__ import annotations

import contextlib
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from pedirl_ros.analysis import reproduce
from pedirl_ros.cli.main import main
from pedirl_ros.core import measures
from pedirl_ros.core.model import build_model
from pedirl_ros.core.world import ACTIONS, load_world

DATA = Path(__file__).parents[1] / "data" / "demos"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def exp1_readings():
    return reproduce.run_exp1_readings("exp1", seed=0)


@pytest.fixture(scope="module")
def exp2_result():
    return reproduce.run_exp2("exp2", seed=0)


def test_exp1_under_both_readings(exp1_readings):
    """Section 3's claim for &: showing prefers up-then-right only under the "own" goal reading (on the shipped
    layout); under "all", entering & is near-decisive and showing ties the routes; doing prefers right-then-up
    under both, so the showing/doing ratio exceeds 1 under both."""
    by = {r.reading: r for r in exp1_readings}
    assert set(by) == {"all", "own"}
    for reading, r in by.items():
        assert r.world.goal_reading == reading
        e = r.effect
        assert e is not None and (e.up_then_right, e.right_then_up) == ("^^>>", ">>^^")
        assert e.ratio_doing < 1 < e.ratio_of_ratios
    assert by["own"].effect.ratio_showing > 1.02
    assert by["all"].effect.ratio_showing < 1.0
    amp = next(g for g in by["own"].goals if g.hypothesis == "&")
    assert amp.showing[0].actions == "^^>>" and amp.doing[0].actions == ">>^^"


def test_exp1_draws_only_paths_that_end_in_their_goal(exp1_readings):
    """Figure 1 never draws a showing (or doing) path that ends at another goal, and the penultimate counts are
    of demonstrations that end in the goal, under both readings (under "all" the model's second showing path
    for # ends at %: it is left out)."""
    for r in exp1_readings:
        world = r.world
        for g in r.goals:
            h = world.hypothesis_index(g.hypothesis)
            for ranked in (*g.showing, *g.doing):
                assert world.reward[h, ranked.states[-1]] > 0
            assert sum(g.penultimate_showing.values()) == sum(g.penultimate_doing.values()) == r.n_samples
            goal = world.cell(int(np.flatnonzero(world.absorbing & (world.reward[h] > 0))[0]))
            for cell in (*g.penultimate_showing, *g.penultimate_doing):
                assert abs(cell[0] - goal[0]) + abs(cell[1] - goal[1]) == 1


def test_exp1_loop_is_chosen_by_the_mechanism(exp1_readings):
    """Figure 1d: the loop returns to a state through steps that signal no other goal, then takes a step of
    positive signal at least that of the loop's steps; the signals are recomputed here from the doing policies."""
    for r in exp1_readings:
        lp = r.loop
        assert lp is not None and measures.revisits(lp.ranked.states) > 0
        assert len(lp.ranked.actions) <= reproduce.EXP1_LOOP_L_MAX
        i, k = lp.loop
        states = lp.ranked.states
        assert states[i] == states[k]
        sig = np.array(lp.signals)
        assert sig[k] > 0 and sig[i:k].min() >= 0 and sig[k] >= sig[i:k].max()
        model = build_model(r.world, dataclasses.replace(r.params, l_max=r.loop_l_max))
        h = r.world.hypothesis_index(r.loop_hypothesis)
        a = ACTIONS.index(lp.ranked.actions[k])
        col = model.log_pi[:, states[k], a]
        assert sig[k] == pytest.approx(col[h] - np.log(np.mean(np.exp(col))))


def test_find_loop_on_hand_made_signals():
    states = [0, 1, 2, 1, 2, 3]
    assert reproduce.find_loop(np.array([0.1, 0.2, 0.1, 0.05, 0.3]), states) == (2, 4)
    assert reproduce.find_loop(np.array([0.1, 0.2, -0.1, 0.05, 0.3]), states) is None  # the loop signals another goal
    assert reproduce.find_loop(np.array([0.1, 0.2, 0.1, 0.05, 0.05]), states) is None  # no high-signal return


def test_figure2b_showing_beats_doing(exp2_result):
    """Section 4.3 / Figure 2b at the documented settings: MLIRL learns the colored-tile weights better from the
    model's top-2 showing demonstrations than from its top-2 doing ones."""
    show, _, n_show = exp2_result.summary("showing")
    do, _, n_do = exp2_result.summary("doing")
    assert n_show == n_do == 16
    assert show < do
    # and per code on average: in most codes showing is closer
    wins = sum(np.mean([d.distance for d in c.of("showing")]) < np.mean([d.distance for d in c.of("doing")])
               for c in exp2_result.codes)
    assert wins >= 6


def test_distances_are_recomputable(exp2_result):
    world = exp2_result.world
    cols = [world.features.index(f) for f in ("orange", "purple", "cyan")]
    for code in exp2_result.codes:
        h = world.hypothesis_index(code.hypothesis)
        for d in code.demos:
            assert d.distance == pytest.approx(np.linalg.norm(d.fit.weights[cols] - world.feature_reward[h, cols]))
            assert np.all(d.fit.weights[cols] <= 0)


def test_figures_are_pngs(tmp_path, exp1_readings, exp2_result):
    from pedirl_ros.plotting import figures

    paths = (figures.figure1(exp1_readings, tmp_path / "f1.png"), figures.figure2(exp2_result, tmp_path / "f2.png"))
    for path in paths:
        data = path.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 20_000


def test_reproduce_exp1_command(tmp_path, capsys):
    assert main(["reproduce", "exp1", "--output", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "exp1_effect" in out and "^^>>" in out
    assert "goal reading 'own': showing P(^^>>)/P(>>^^) = 1.0352 (prefers up-then-right" in out
    assert "goal reading 'all': showing P(^^>>)/P(>>^^) = 0.9977 (does NOT prefer" in out
    for name in ("figure1.png", "exp1_top.csv", "exp1_top.md", "exp1_effect.csv", "exp1_penultimate.md"):
        assert (tmp_path / name).is_file()


def test_sample_metrics_mlirl_fit_commands(tmp_path, capsys):
    show, do = tmp_path / "show.jsonl", tmp_path / "do.csv"
    assert main(["sample", "--world", "exp2", "--mode", "showing", "--n", "4", "--out", str(show)]) == 0
    assert main(["sample", "--world", "exp2", "--mode", "doing", "--n", "4", "--out", str(do)]) == 0
    both = tmp_path / "both.jsonl"
    from pedirl_ros.core.demonstrations import WorldCache, read_demonstrations, write_demonstrations

    demos = read_demonstrations(show) + read_demonstrations(do)
    assert len(demos) == 64 and {d.condition for d in demos} == {"show", "do"}
    write_demonstrations(both, demos, WorldCache())
    capsys.readouterr()
    assert main(["metrics", str(both), "--csv", str(tmp_path / "m.csv")]) == 0
    out = capsys.readouterr().out
    assert "variety_entropy" in out and "Welch" in out
    assert len((tmp_path / "m.csv").read_text().splitlines()) == 65
    assert main(["mlirl", str(DATA / "goal_included.csv"), "--json"]) == 0
    fits = json.loads(capsys.readouterr().out)["fits"]
    assert len(fits) == 3 and all(f["weights"]["goal"] == 10.0 for f in fits)
    assert main(["fit", str(both), "--lambdas", "1,2", "--lmaxes", "9", "--pmins", "1e-4", "--alphas", "1",
                 "--jobs", "1", "--no-progress", "--json", "--plot", str(tmp_path / "f3.png")]) == 0
    assert (tmp_path / "f3.png").read_bytes()[:8] == PNG_MAGIC
    report = json.loads(capsys.readouterr().out)
    assert len(report["groups"]) == 16 and set(report["by_condition"]) == {"do", "show"}
    assert main(["fit", str(both), "--jobs", "1", "--no-progress", "--plot", str(tmp_path / "f3.txt")]) == 2
    err = capsys.readouterr().err  # refused before the fit, as one line
    assert err.count("\n") == 1 and "unknown figure format '.txt'" in err and not (tmp_path / "f3.txt").exists()


def test_metrics_on_goal_world_fixture(capsys):
    assert main(["metrics", str(DATA / "exp1_goals.csv")]) == 0
    summary_table = capsys.readouterr().out.split("\n\n")[0]
    rows = {tuple(line.split()[:2]): line.split() for line in summary_table.splitlines()
            if line.startswith(("showing", "swerv"))}
    # & show entered from the left (1), & do from below (0); # show swerves (1), & show does not
    assert rows[("showing_entrance", "show")][2] == "1.000"
    assert rows[("showing_entrance", "do")][2] == "0.000"
    # swerving: show = mean over s1's two demonstrations (& no, # yes) = 0.5; do = 0 (one turn)
    assert rows[("swerving", "show")][2] == "0.500"
    assert rows[("swerving", "do")][2] == "0.000"
    world = load_world("exp1")
    assert measures.swerving(world, [world.state(c) for c in [(1, 0), (1, 1), (2, 1), (3, 1), (3, 0), (4, 0)]])


@pytest.mark.parametrize("command", ["metrics", "mlirl", "fit"])
def test_bad_file_is_one_line_exit_2(tmp_path, capsys, command):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"world": "exp2", "hypothesis": "ooo", "condition": "do", "participant": "p", '
                   '"steps": [[0, 2, ">"], [3, 2]]}\n')
    assert main([command, str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{bad}:1: field 'steps[1]'" in err[0]


def _synthetic_humans(tmp_path):
    """Synthetic "human" demonstrations of exp2 (not the paper's data): straight paths for do, a detour for show."""
    lines = []
    for i in range(3):
        lines.append({"demo": f"d{i}", "world": "exp2", "hypothesis": "oxo", "condition": "do", "participant": f"p{i}",
                      "steps": [[0, 2, ">"], [1, 2, ">"], [2, 2, ">"], [3, 2, ">"], [4, 2, ">"], [5, 2]]})
        lines.append({"demo": f"s{i}", "world": "exp2", "hypothesis": "oxo", "condition": "show",
                      "participant": f"q{i}",
                      "steps": [[0, 2, ">"], [1, 2, "^"], [1, 3, "^"], [1, 4, ">"], [2, 4, ">"], [3, 4, ">"],
                                [4, 4, ">"], [5, 4, "v"], [5, 3, "v"], [5, 2]]})
    path = tmp_path / "humans.jsonl"
    path.write_text("".join(json.dumps(x) + "\n" for x in lines))
    return path


def test_figure2b_human_bars(tmp_path, exp2_result):
    import dataclasses

    from pedirl_ros.core.demonstrations import read_demonstrations
    from pedirl_ros.core.mlirl import mlirl
    from pedirl_ros.plotting import figures

    path = _synthetic_humans(tmp_path)
    world = exp2_result.world
    human = reproduce.human_mlirl(world, str(path), seed=0)
    assert {c: len(v) for c, v in human.distances.items()} == {"do": 3, "show": 3}
    cols = [world.features.index(f) for f in reproduce.COLORED]
    h = world.hypothesis_index("oxo")
    for cond, demo in (("do", "d0"), ("show", "s0")):
        d = next(x for x in read_demonstrations(path) if x.demo == demo)
        fit = mlirl(world, [d], options=reproduce.EXP2_MLIRL, rng=np.random.default_rng([0, 0 if cond == "do" else 1]))
        assert human.distances[cond] == pytest.approx(np.linalg.norm(fit.weights[cols] - world.feature_reward[h, cols]))
    assert human.summary("show")[0] < human.summary("do")[0]  # the detour avoids purple, a straight path crosses it
    with_human = dataclasses.replace(exp2_result, human=human)
    rows = reproduce.exp2_tables(with_human)["exp2_distance"][1]
    assert [r[:2] for r in rows] == [["model", "doing"], ["model", "showing"], ["human", "do"], ["human", "show"]]
    png = figures.figure2(with_human, tmp_path / "f2h.png")
    assert png.read_bytes()[:8] == PNG_MAGIC


def test_reproduce_exp2_bad_demonstrations_file(tmp_path, capsys):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"world": "exp2"}\n')
    assert main(["reproduce", "exp2", "--output", str(tmp_path), "--demonstrations", str(bad)]) == 2
    assert "bad.jsonl:1" in capsys.readouterr().err


def test_reproduce_refuses_bad_demonstrations_before_making_the_folder(tmp_path, capsys):
    out = tmp_path / "figs"
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"x":\n')
    for argv, message in [(["exp2", "--demonstrations", str(tmp_path / "none.jsonl")], "no such file"),
                          (["exp2", "--demonstrations", str(bad)], "bad.jsonl:1: invalid JSON"),
                          (["exp1", "--demonstrations", str(bad)], "human demonstrations are for Figure 2b"),
                          (["exp1", "--exp1-world", "nowhere"], "unknown world 'nowhere'"),
                          (["exp1", "--seed", "-1"], "argument --seed: expected an integer in [0, "),
                          (["exp2", "--seed", "1.5"], "argument --seed: expected an integer in [0, ")]:
        with contextlib.suppress(SystemExit):  # argparse's errors exit 2 themselves
            assert main(["reproduce", *argv, "--output", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
        assert not out.exists()


@pytest.mark.parametrize("argv", [["plan", "--world", "exp2", "--reward", "oxo", "--sample", "2"],
                                  ["sample", "--n", "1"], ["mlirl", str(DATA / "goal_included.csv")]])
def test_a_negative_seed_is_one_line_exit_2(capsys, argv):
    """It reached numpy's generator and ended in a ValueError traceback."""
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--seed", "-1"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1 and "argument --seed: expected an integer" in err
