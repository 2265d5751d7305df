"""`pedirl evaluate`: the 2 x 2 table, checked against numbers computed directly from the model."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pedirl_ros.analysis.evaluate import evaluate_model
from pedirl_ros.cli.main import main
from pedirl_ros.core.belief_planner import BeliefParams, BeliefPlanner
from pedirl_ros.core.legibility import legibility
from pedirl_ros.core.measures import stratified_mean_se
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.pragmatic import pragmatic_log_posterior
from pedirl_ros.core.world import load_world


@pytest.fixture(scope="module")
def model():
    return build_model(load_world("exp2"), ModelParams(l_max=9))


def _cells(cells):
    return {(c.observer, c.demonstrator): c for c in cells}


def test_best_selection_matches_direct_computation(model) -> None:
    cells = _cells(evaluate_model(model, n_samples=1, selection="best", threshold=0.8,
                                  rng=np.random.default_rng(0)))
    assert set(cells) == {(o, d) for o in ("literal", "pragmatic") for d in ("doing", "showing")}
    prag = pragmatic_log_posterior(model.log_p_showing, model.log_prior)
    n = model.world.n_hypotheses
    for mode in ("doing", "showing"):
        tops = [int(model.top(h, mode, 1)[0]) for h in range(n)]
        literal_final = np.array([np.exp(model.log_p_observing[h, j]) for h, j in enumerate(tops)])
        prag_final = np.array([np.exp(prag[h, j]) for h, j in enumerate(tops)])
        c = cells[("literal", mode)]
        assert c.final_mean == pytest.approx(literal_final.mean())
        assert c.final_se == pytest.approx(literal_final.std(ddof=1) / np.sqrt(n))
        assert cells[("pragmatic", mode)].final_mean == pytest.approx(prag_final.mean())
        assert c.n_demonstrations == n and cells[("pragmatic", mode)].off_tree == 0.0
        # Legibility of the literal observer, from the posterior after each step.
        leg = []
        for h, j in enumerate(tops):
            acts = model.trajectories.action_matrix()[j]
            sts = model.trajectories.state_matrix()[j]
            t_len = int(model.trajectories.lengths[j])
            steps = model.log_pi[:, sts[:t_len], acts[:t_len]].cumsum(axis=1) + model.log_prior[:, None]
            post = np.exp(steps - np.log(np.exp(steps).sum(axis=0)))
            leg.append(legibility(post[h]))
        assert c.legibility_mean == pytest.approx(np.mean(leg))


def test_sampled_table_is_seeded(model) -> None:
    def run(seed):
        return evaluate_model(model, n_samples=30, selection="sample", threshold=0.8,
                              rng=np.random.default_rng(seed))
    a, b, c = run(1), run(1), run(2)
    assert repr(a) == repr(b)  # nan-safe equality
    assert repr(a) != repr(c)
    for cell in a:
        assert 0.0 < cell.final_mean < 1.0 and cell.final_se > 0 and cell.n_demonstrations == 30 * 8
        assert 0.0 <= cell.reached <= 1.0


def test_sampled_means_are_near_the_exact_expectations(model) -> None:
    """Many samples: the literal observer's mean final posterior approaches sum_j P(j | R) P(R | j)."""
    cells = _cells(evaluate_model(model, n_samples=600, selection="sample", threshold=0.8,
                                  rng=np.random.default_rng(7)))
    for mode in ("doing", "showing"):
        p = np.exp(model.log_distribution(mode))
        expected = np.mean((p * np.exp(model.log_p_observing)).sum(axis=1))
        c = cells[("literal", mode)]
        assert abs(c.final_mean - expected) < 4 * c.final_se


def test_belief_demonstrator_row(model) -> None:
    planner = BeliefPlanner(model.world, model.params, BeliefParams(l_max=9, p_min=model.params.p_min))
    cells = _cells(evaluate_model(model, n_samples=5, selection="best", threshold=0.8,
                                  rng=np.random.default_rng(0), belief=planner))
    c = cells[("literal", "showing (belief)")]
    n = model.world.n_hypotheses
    finals = [np.exp(planner.plan(h).log_posterior[-1, h]) for h in range(n)]
    assert c.final_mean == pytest.approx(np.mean(finals))
    assert cells[("literal", "showing (belief)")].final_mean > cells[("literal", "doing")].final_mean


def test_stratified_standard_error_by_hand() -> None:
    mean, se = stratified_mean_se([np.array([1.0, 3.0]), np.array([2.0, 2.0, 5.0])])
    assert mean == pytest.approx((2.0 + 3.0) / 2)
    assert se == pytest.approx(np.sqrt(2.0 / 2 + 3.0 / 3) / 2)  # sample variances 2 and 3


def test_cli_prints_the_table_and_json(capsys: pytest.CaptureFixture) -> None:
    assert main(["evaluate", "--world", "exp2", "--lmax", "7", "--samples", "10", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    for word in ("literal", "pragmatic", "doing", "showing", "final P(R*)", "legibility", "steps to 0.8"):
        assert word in out
    assert main(["evaluate", "--world", "exp2", "--lmax", "7", "--samples", "10", "--seed", "3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["seed"] == 3 and len(data["cells"]) == 4


def test_belief_planner_table_without_enumeration(capsys: pytest.CaptureFixture) -> None:
    world = load_world("exp2")
    planner = BeliefPlanner(world, ModelParams(), BeliefParams(l_max=9))
    argv = ["evaluate", "--world", "exp2", "--planner", "belief", "--lmax", "9", "--selection", "best", "--json"]
    assert main(argv) == 0
    cells = {c["demonstrator"]: c for c in json.loads(capsys.readouterr().out)["cells"]}
    assert set(cells) == {"doing", "showing (belief)"}
    n = world.n_hypotheses
    show = np.mean([np.exp(planner.plan(h).log_posterior[-1, h]) for h in range(n)])
    doing = np.mean([np.exp(planner.plan(h, "doing").log_posterior[-1, h]) for h in range(n)])
    assert cells["showing (belief)"]["final_mean"] == pytest.approx(show)
    assert cells["doing"]["final_mean"] == pytest.approx(doing)


@pytest.mark.parametrize("argv, message", [
    (["--samples", "0"], "--samples"),
    (["--threshold", "1.5"], "--threshold"),
    (["--world", "grid30", "--planner", "exact"], "no trajectory"),
    (["--world", "grid30", "--planner", "belief", "--lmax", "50"], "shortest path: 92"),
])
def test_bad_input_is_one_line_exit_2(argv, message, capsys: pytest.CaptureFixture) -> None:
    assert main(["evaluate", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
