"""`pedirl reproduce`: the exp1 effect as drawn in Figure 1, the Figure 2b ordering at the documented settings,
PNG output; and the sample / metrics / mlirl / fit commands end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pedirl_ros.cli import reproduce
from pedirl_ros.cli.main import main
from pedirl_ros.core import measures
from pedirl_ros.core.world import load_world

DATA = Path(__file__).parent / "data" / "demos"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def exp1_result():
    return reproduce.run_exp1("exp1", seed=0)


@pytest.fixture(scope="module")
def exp2_result():
    return reproduce.run_exp2("exp2", seed=0)


def test_exp1_effect_is_in_the_figure(exp1_result):
    """Issue 2's effect for &: P_showing(up-then-right)/P_showing(right-then-up) >= 2x the doing ratio, and the
    up-then-right route is among the showing trajectories Figure 1 draws for &."""
    effect = exp1_result.effect
    assert effect is not None and effect.hypothesis == "&"
    assert (effect.up_then_right, effect.right_then_up) == ("^^>>", ">>^^")
    assert effect.ratio_of_ratios >= 2.0
    amp = next(g for g in exp1_result.goals if g.hypothesis == "&")
    assert "^^>>" in [r.actions for r in amp.showing]
    assert amp.doing[0].actions != "^^>>"  # doing prefers another route
    world = exp1_result.world
    for g in exp1_result.goals:  # the most probable trajectories end in their own goal
        for r in (g.showing[0], g.doing[0]):
            assert world.reward[world.hypothesis_index(g.hypothesis), r.states[-1]] > 0
        assert sum(g.penultimate_showing.values()) == exp1_result.n_samples


def test_exp1_loop_panel_revisits(exp1_result):
    assert exp1_result.loop is not None
    assert measures.revisits(exp1_result.loop.states) > 0
    assert len(exp1_result.loop.actions) <= reproduce.EXP1_LOOP_L_MAX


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


def test_figures_are_pngs(tmp_path, exp1_result, exp2_result):
    from pedirl_ros.plotting import figures

    for path in (figures.figure1(exp1_result, tmp_path / "f1.png"), figures.figure2(exp2_result, tmp_path / "f2.png")):
        data = path.read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 20_000


def test_reproduce_exp1_command(tmp_path, capsys):
    assert main(["reproduce", "exp1", "--output", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "exp1_effect" in out and "^^>>" in out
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
