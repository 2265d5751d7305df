"""`pedirl learners`: synthetic learners drawn from a known observer model are recognised as that model.

The demonstrations are the model's own (sampled showing and doing trajectories of exp2, plus a few paths
longer than l_max); the source posteriors are computed here independently of the command (literal: Eq. 3
on the path; pragmatic: Eq. 5 inverted on the sampled trajectory's column, or the literal fallback off the
set), then learners answer by sampling from them.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from pedirl_ros.analysis import learners as analysis
from pedirl_ros.cli.main import main
from pedirl_ros.core.demonstrations import demonstration_from_states, read_demonstrations, write_demonstrations
from pedirl_ros.core.judgments import Judgment, feature_safe, judgeable_features, write_judgments
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.pragmatic import pragmatic_log_posterior
from pedirl_ros.core.world import load_world

WORLD = load_world("exp2")
PARAMS = ModelParams(temperature=2.0, alpha=1.0, p_min=1e-6, l_max=9)
FLAGS = ["--lmax", "9"]
N_PER = 6  # demonstrations per hypothesis and mode
N_LONG = 3


def _long_paths() -> list[list[int]]:
    """Paths of 11-13 steps (longer than l_max 9): loops on the white column, then straight to the goal."""
    s = WORLD.state
    out = []
    for loops in range(2, N_LONG + 2):
        path = [s((0, 2))]
        for _ in range(loops):
            path += [s((0, 3)), s((0, 2))]
        path += [s((0, 1)), s((0, 2))] + [s((x, 2)) for x in range(1, 6)]
        out.append(path)
    return out


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """Demonstrations file + each demonstration's source posterior per model."""
    tmp = tmp_path_factory.mktemp("learners")
    model = build_model(WORLD, PARAMS)
    rng = np.random.default_rng(7)
    prag = np.exp(pragmatic_log_posterior(model.log_p_showing, model.log_prior))
    demos, posts = [], []
    for h in WORLD.hypotheses:
        for mode in ("showing", "doing"):
            for k, j in enumerate(model.sample(h, mode, rng, N_PER)):
                states = model.trajectories.states(int(j))
                d = demonstration_from_states(WORLD, states, demo=f"{h}-{mode}-{k}", hypothesis=h,
                                              condition={"showing": "show", "doing": "do"}[mode],
                                              participant=f"T{k}")
                lit = np.exp(batch_log_posterior(model.log_pi, d.states[:-1], d.actions, model.log_prior))
                demos.append(d)
                posts.append({"literal": lit, "pragmatic": prag[:, int(j)]})
    for k, path in enumerate(_long_paths()):
        d = demonstration_from_states(WORLD, path, demo=f"long-{k}", hypothesis="xxx", condition="show",
                                      participant="TL")
        lit = np.exp(batch_log_posterior(model.log_pi, d.states[:-1], d.actions, model.log_prior))
        demos.append(d)
        posts.append({"literal": lit, "pragmatic": lit})  # the documented fallback
    path = tmp / "demos.jsonl"
    write_demonstrations(path, demos, {"exp2": WORLD})
    return path, demos, posts


def _draw(demos, posts, source: str, seed: int, question: str = "feature") -> list[Judgment]:
    """Two learners told showing and two told doing per demonstration, answering from the source posterior."""
    rng = np.random.default_rng(seed)
    out = []
    for d, post in zip(demos, posts, strict=True):
        p = post[source]
        for n, told in enumerate(("showing", "showing", "doing", "doing")):
            who = f"{d.demo}/L{n}"
            if question == "reward":
                said = WORLD.hypotheses[rng.choice(len(p), p=p / p.sum())]
                out.append(Judgment(participant=who, demo=d.demo, condition=told, question="reward", judgment=said,
                                    confidence=float(rng.integers(0, 101))))
                continue
            for feature in judgeable_features(WORLD):
                p_safe = sum(p[i] for i, h in enumerate(WORLD.hypotheses) if feature_safe(WORLD, h, feature))
                said = "safe" if rng.random() < p_safe else "dangerous"
                out.append(Judgment(participant=who, demo=d.demo, condition=told, question="feature",
                                    feature=feature, judgment=said, confidence=float(rng.integers(0, 101))))
    return out


def _run(tmp_path, demos_path, judgments, *extra) -> dict:
    jpath = tmp_path / "judgments.jsonl"
    write_judgments(jpath, judgments)
    out = tmp_path / "summary.json"
    assert main(["learners", str(demos_path), str(jpath), *FLAGS, "--json", str(out), *extra]) == 0
    return json.loads(out.read_text())


@pytest.mark.parametrize(("source", "seed"), [("literal", 1), ("pragmatic", 2)])
def test_recovers_the_source_model(tmp_path, capsys, synthetic, source, seed):
    demos_path, demos, posts = synthetic
    summary = _run(tmp_path, demos_path, _draw(demos, posts, source, seed), "--graded")
    n_demos = len(demos)
    assert summary["n_demonstrations"] == n_demos and summary["n_judgments"] == n_demos * 12
    assert summary["pragmatic_fallback"] == {"demonstrations": N_LONG, "longer_than_l_max": N_LONG,
                                             "judgments": N_LONG * 12}
    best = {(b["learner"], b["graded"]): b["model"] for b in summary["best"]}
    assert best[("all", False)] == source
    assert best[("showing", False)] == source and best[("doing", False)] == source
    other = "pragmatic" if source == "literal" else "literal"
    fits = {(f["learner"], f["model"]): f for f in summary["fits"] if not f["graded"]}
    assert fits[("all", source)]["log_likelihood"] > fits[("all", other)]["log_likelihood"]
    assert fits[("all", source)]["lapse"] < 0.2  # drawn without lapses (the estimate varies: 0 to 0.11 over 40 seeds)
    assert fits[("all", source)]["log_likelihood"] > fits[("all", source)]["chance"]
    comparison = next(c for c in summary["comparisons"] if c["learner"] == "all" and not c["graded"])
    assert comparison["best"] == source and comparison["difference"] > 2 * comparison["se"]
    for cell in summary["cells"]:
        human_mean, human_se = cell["human"]
        predicted, _ = cell["model"][source]
        assert abs(human_mean - predicted) < 3 * human_se, cell
    r = {(c["learner"]): c["r"][source] for c in summary["correlations"]}
    assert r["all"] > 0.3
    out = capsys.readouterr().out
    assert f"learners told 'showing' (feature questions): the {source} observer fits best" in out
    assert f"learners told 'doing' (feature questions): the {source} observer fits best" in out
    assert f"{N_LONG} of {n_demos} demonstrations outside its trajectory set ({N_LONG} longer than l_max 9" in out


def test_reward_question_recovers_the_source_model(tmp_path, synthetic):
    demos_path, demos, posts = synthetic
    png = tmp_path / "reward.png"
    summary = _run(tmp_path, demos_path, _draw(demos, posts, "pragmatic", 3, question="reward"), "--figure", str(png))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    best = {(b["question"], b["learner"], b["graded"]): b["model"] for b in summary["best"]}
    assert best[("reward", "all", False)] == "pragmatic"
    chance = next(f["chance"] for f in summary["fits"] if f["learner"] == "all")
    assert math.isclose(chance, len(demos) * 4 * math.log(1 / 8))
    for cell in summary["cells"]:
        assert cell["question"] == "reward"
        assert abs(cell["human"][0] - cell["model"]["pragmatic"][0]) < 3 * cell["human"][1]


def test_posteriors_match_the_core(synthetic):
    _, demos, posts = synthetic
    post = analysis.demo_posteriors(demos, PARAMS)
    for k, source in enumerate(posts):
        for m in analysis.MODELS:
            np.testing.assert_allclose(post.posterior[m][k], source[m], rtol=1e-9, atol=1e-12)
    assert post.off_tree.sum() == N_LONG and post.longer_than_l_max.sum() == N_LONG
    model, observer = analysis.observer_model(WORLD, PARAMS)
    again = analysis.observer_model(WORLD, PARAMS)
    assert again[0] is model and again[1] is observer  # built once per world and parameters


def test_likelihood_pieces():
    p = np.full((4, 2), 0.5)
    n = np.full(4, 2)
    w = analysis.answer_weights(n, 2, None)
    ll, lapse = analysis.fit_log_likelihood(p, n, w)
    assert math.isclose(ll, 4 * math.log(0.5))
    sure = np.array([[1.0, 0.0], [0.0, 1.0]])  # the model is sure and right once, sure and wrong once
    ll, lapse = analysis.fit_log_likelihood(sure, np.full(2, 2), analysis.answer_weights(np.full(2, 2), 2, None))
    assert math.isclose(lapse, 1.0, abs_tol=1e-5) and math.isclose(ll, 2 * math.log(0.5), rel_tol=1e-6)
    graded = analysis.answer_weights(np.array([2, 8]), 8, np.array([0.75, 0.5]))
    np.testing.assert_allclose(graded.sum(axis=1), 1.0)
    np.testing.assert_allclose(graded[0, :2], [0.75, 0.25])
    np.testing.assert_allclose(graded[1, 1:], 0.5 / 7)


def test_figure_and_csv(tmp_path, synthetic):
    demos_path, demos, posts = synthetic
    judgments = _draw(demos, posts, "literal", 4)
    jpath = tmp_path / "j.jsonl"
    write_judgments(jpath, judgments)
    png, table, posteriors = tmp_path / "f.png", tmp_path / "p.csv", tmp_path / "post.csv"
    assert main(["learners", str(demos_path), str(jpath), *FLAGS, "--figure", str(png), "--csv", str(table),
                 "--posteriors", str(posteriors)]) == 0
    rows = list(csv.DictReader(posteriors.open()))
    assert len(rows) == len(demos)
    assert [r["pragmatic_fallback"] for r in rows].count("longer_than_l_max") == N_LONG
    k = 5
    for m in analysis.MODELS:
        got = np.array([float(rows[k][f"{m}_{h}"]) for h in WORLD.hypotheses])
        np.testing.assert_allclose(got, posts[k][m], rtol=1e-5)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = table.read_text().splitlines()
    assert len(lines) == len(judgments) + 1
    assert lines[0].startswith("participant,demo,condition,demonstrator_condition,question,feature,judgment")


def _bad_file(tmp_path: Path, synthetic, change: dict, *, duplicate: bool = False) -> tuple[Path, Path]:
    demos_path, demos, posts = synthetic
    good = _draw(demos[:2], posts[:2], "literal", 5)
    path = tmp_path / "bad.jsonl"
    write_judgments(path, good)
    lines = path.read_text().splitlines()
    record = json.loads(lines[1]) if duplicate else {**json.loads(lines[1]), **change}
    lines.insert(3, json.dumps(record))
    path.write_text("\n".join(lines) + "\n")
    return demos_path, path


@pytest.mark.parametrize(("change", "message"), [
    ({"demo": "nobody-7"}, "field 'demo': unknown demonstration 'nobody-7'"),
    ({"feature": "blue"}, "field 'feature': unknown feature 'blue' for world 'exp2'"),
    ({"confidence": 100.5}, "field 'confidence': expected a number in [0, 100], got 100.5"),
    (None, "duplicate judgment"),
])
def test_malformed_judgments_exit_2_with_one_line(tmp_path, capsys, synthetic, change, message):
    demos_path, path = _bad_file(tmp_path, synthetic, change or {}, duplicate=change is None)
    assert main(["learners", str(demos_path), str(path), *FLAGS]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pedirl learners: error: {path}:4: "), err
    assert message in err and err.count("\n") == 1


def test_bad_options_and_files(tmp_path, capsys, synthetic):
    demos_path, demos, posts = synthetic
    jpath = tmp_path / "j.jsonl"
    write_judgments(jpath, _draw(demos[:1], posts[:1], "literal", 6))
    assert main(["learners", str(demos_path), str(jpath), "--lapse", "1.5"]) == 2
    assert "--lapse: expected a number in [0, 1]" in capsys.readouterr().err
    assert main(["learners", str(demos_path), str(tmp_path / "none.jsonl")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["learners", str(demos_path), str(jpath), "--lambda", "0"]) == 2
    assert "lambda" in capsys.readouterr().err
    assert read_demonstrations(demos_path)  # the fixture's file is intact
    out = tmp_path / "one.json"  # one learner: the SEs are undefined, written as null (strict JSON)
    write_judgments(jpath, _draw(demos[:1], posts[:1], "literal", 6)[:3])
    assert main(["learners", str(demos_path), str(jpath), *FLAGS, "--json", str(out)]) == 0
    summary = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert summary["cells"][0]["human"][1] is None
    # a figure path that cannot be a figure: one line, exit 2, before the work, nothing written beside it
    folder = tmp_path / "figs"
    folder.mkdir()
    for target, message in [(folder / "f.txt", "unknown figure format '.txt'"), (folder, "is a directory")]:
        assert main(["learners", str(demos_path), str(jpath), *FLAGS, "--figure", str(target)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("pedirl learners: error: ") and message in err and err.count("\n") == 1, err
    assert list(folder.iterdir()) == [] and not (tmp_path / "figs.png").exists()
    for flag in ("--csv", "--posteriors", "--json"):  # also refused before the work (no tables printed first)
        assert main(["learners", str(demos_path), str(jpath), *FLAGS, flag, str(folder)]) == 2
        captured = capsys.readouterr()
        assert captured.out == "" and "is a directory" in captured.err and captured.err.count("\n") == 1
    with pytest.raises(SystemExit) as exit_info:
        main(["learners", str(demos_path), str(jpath), "--seed", "-1"])
    assert exit_info.value.code == 2 and "argument --seed: expected an integer" in capsys.readouterr().err


def test_demonstrations_of_worlds_with_other_hypotheses_are_refused(tmp_path, capsys, synthetic):
    _, demos, posts = synthetic
    exp1 = load_world("exp1")
    other = demonstration_from_states(exp1, _path_to_a_goal(exp1), demo="e1", hypothesis=exp1.hypotheses[0],
                                      condition="show", participant="X")
    mixed = tmp_path / "mixed.jsonl"
    write_demonstrations(mixed, [*demos[:2], other], {"exp2": WORLD, "exp1": exp1})
    jpath = tmp_path / "j.jsonl"
    judgments = _draw(demos[:2], posts[:2], "literal", 8)
    judgments.append(Judgment(participant="x1", demo="e1", condition="showing", question="reward",
                              judgment=exp1.hypotheses[0]))
    write_judgments(jpath, judgments)
    assert main(["learners", str(mixed), str(jpath), *FLAGS]) == 2
    assert "score one hypothesis set at a time" in capsys.readouterr().err


def _path_to_a_goal(world) -> list[int]:
    """A shortest path (breadth-first) from the start to the nearest absorbing cell."""
    parent: dict[int, int | None] = {world.start: None}
    queue = [world.start]
    while queue:
        s = queue.pop(0)
        if world.absorbing[s]:
            path = [s]
            while parent[path[-1]] is not None:
                path.append(parent[path[-1]])
            return path[::-1]
        for nxt in (int(n) for n in world.next_state[s] if n >= 0):
            if nxt not in parent:
                parent[nxt] = s
                queue.append(nxt)
    raise AssertionError("no absorbing cell reachable")
