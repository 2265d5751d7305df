"""The belief-space showing planner: valid paths, exactness with a wide beam against brute
force over the enumerated set, and its showing against exact showing and doing on exp2 and on the 30 x 30
world.
"""

from __future__ import annotations

import numpy as np
import pytest

from pedirl_ros.core.belief_planner import (
    BeliefParams,
    BeliefPlanner,
    PlannedPath,
    belief_showing_path,
    default_l_max,
    doing_path,
    l_max_ceiling,
)
from pedirl_ros.core.errors import ModelError, WorldError
from pedirl_ros.core.legibility import path_return
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.planning import logsumexp
from pedirl_ros.core.world import ACTIONS, World, load_world


def assert_valid_demonstration(world: World, demo: PlannedPath, l_max: int) -> None:
    """Start to an absorbing cell, available actions only, nothing entered after the absorbing cell."""
    states, actions = demo.states, demo.actions
    assert states[0] == world.start
    assert 1 <= len(actions) <= l_max
    for t, a in enumerate(actions):
        assert not world.absorbing[states[t]], f"step {t + 1} leaves an absorbing cell"
        assert world.next_state[states[t], a] >= 0, f"step {t + 1}: {ACTIONS[a]} unavailable"
        assert world.next_state[states[t], a] == states[t + 1]
    assert world.absorbing[states[-1]] and demo.complete


@pytest.fixture(scope="module")
def grid30():
    return load_world("grid30")


def test_grid30_is_the_world_the_issue_asks_for(grid30) -> None:
    colored = {"orange", "purple", "cyan", "green"}
    assert grid30.width == 30 and grid30.height == 30
    assert colored <= set(grid30.features) and grid30.n_hypotheses == 16
    assert grid30.n_states < 30 * 30  # it has walls
    # The 16 hypotheses are all safe/dangerous assignments of the 4 colors.
    signs = {tuple(grid30.feature_reward[h, grid30.features.index(f)] < 0 for f in sorted(colored))
             for h in range(16)}
    assert len(signs) == 16


@pytest.mark.parametrize("l_max", [7, 9, 11])
def test_exp2_demonstrations_are_valid_paths(exp2, l_max: int) -> None:
    planner = BeliefPlanner(exp2, ModelParams(l_max=l_max), BeliefParams(l_max=l_max))
    for h in range(exp2.n_hypotheses):
        demo = planner.plan(h, "showing")
        assert_valid_demonstration(exp2, demo, l_max)
        # Its posterior is the literal observer's (Eq. 3) along the path.
        np.testing.assert_allclose(
            demo.log_posterior[-1],
            batch_log_posterior(planner.log_pi, demo.states[:-1], demo.actions, planner.log_prior), atol=1e-12)
        assert demo.task_return == pytest.approx(path_return(exp2, h, demo.states))
        doing = planner.plan(h, "doing")
        assert_valid_demonstration(exp2, doing, l_max)


def _brute_force_objective(model, h: int, weight: float) -> np.ndarray:
    """J of every enumerated trajectory: discounted task return + weight * (log b_T(R*) - log b_0(R*))."""
    ts = model.trajectories
    world = model.world
    returns = np.array([path_return(world, h, ts.states(j)) for j in range(ts.n_trajectories)])
    log_b0 = model.log_prior[h] - logsumexp(model.log_prior)
    return returns + weight * (model.log_p_observing[h] - log_b0)


@pytest.mark.parametrize("weight", [0.0, 1.0, 10.0])
def test_wide_beam_finds_the_brute_force_optimum(exp2, weight: float) -> None:
    """With no beam limit the search is a DP over (cell, posterior): it must find max J exactly."""
    l_max = 7
    model = build_model(exp2, ModelParams(l_max=l_max, p_min=0.0))  # every complete path of <= 7 actions
    params = BeliefParams(weight=weight, l_max=l_max, beam_width=10**6, per_cell=10**6)
    for h in (0, 3, 6):
        demo = belief_showing_path(exp2, model.log_pi, model.q, h, model.log_prior, params)
        best = _brute_force_objective(model, h, weight).max()
        assert demo.objective == pytest.approx(best, abs=1e-9)
        j = model.trajectories.find(demo.action_string)
        assert j is not None  # the path is one of the enumerated complete trajectories


def test_p_min_keeps_the_search_inside_the_kept_set(exp2) -> None:
    model = build_model(exp2, ModelParams(l_max=9))
    params = BeliefParams(l_max=9, p_min=model.params.p_min, weight=30.0)
    for h in range(exp2.n_hypotheses):
        demo = belief_showing_path(exp2, model.log_pi, model.q, h, model.log_prior, params)
        assert model.trajectories.find(demo.action_string) is not None


@pytest.mark.parametrize("l_max", [9, 11])
def test_exp2_belief_showing_close_to_exact_showing_and_above_doing(exp2, l_max: int) -> None:
    """The literal observer's mean final P(R*) from the belief planner's demonstrations is within
    10% of exact showing's (its most probable demonstration per hypothesis), and clearly above doing's."""
    model = build_model(exp2, ModelParams(l_max=l_max))
    planner = BeliefPlanner(exp2, model.params, BeliefParams(l_max=l_max, p_min=model.params.p_min))
    n = exp2.n_hypotheses
    exact = np.mean([np.exp(model.log_p_observing[h, model.top(h, "showing", 1)[0]]) for h in range(n)])
    doing = np.mean([np.exp(model.log_p_observing[h, model.top(h, "doing", 1)[0]]) for h in range(n)])
    belief = np.mean([np.exp(planner.plan(h).log_posterior[-1, h]) for h in range(n)])
    assert belief >= 0.9 * exact
    assert belief >= doing + 0.5 * (exact - doing)


def test_doing_best_is_the_exact_models_most_probable_doing_trajectory(exp2) -> None:
    model = build_model(exp2, ModelParams(l_max=11))
    for h in range(exp2.n_hypotheses):
        demo = doing_path(exp2, model.log_pi, h, 11, model.log_prior)
        j = int(model.top(h, "doing", 1)[0])
        assert demo.action_string == model.trajectories.actions(j)


def test_doing_sample_follows_the_doing_distribution_over_complete_paths(exp2) -> None:
    """Sampled doing paths (p_min = 0) have the frequencies of P_doing(j | R) renormalised over the set."""
    l_max, h, n = 6, 2, 4000
    model = build_model(exp2, ModelParams(l_max=l_max, p_min=0.0))
    p = np.exp(model.log_distribution("doing")[h])
    rng = np.random.default_rng(5)
    counts: dict[str, int] = {}
    for _ in range(n):
        a = doing_path(exp2, model.log_pi, h, l_max, model.log_prior, selection="sample", rng=rng).action_string
        counts[a] = counts.get(a, 0) + 1
    assert all(model.trajectories.find(a) is not None for a in counts)
    for j in np.argsort(-p)[:5]:
        freq = counts.get(model.trajectories.actions(int(j)), 0) / n
        assert abs(freq - p[j]) <= 4 * np.sqrt(p[j] * (1 - p[j]) / n) + 1e-3


def test_planner_is_deterministic_and_checks_its_input(exp2) -> None:
    planner = BeliefPlanner(exp2, ModelParams(), BeliefParams(l_max=9))
    assert planner.l_max == 9
    a, b = planner.plan("oxo"), planner.plan("oxo")
    assert a.action_string == b.action_string and a.objective == b.objective
    with pytest.raises(ModelError, match=r"l_max 3: .*shortest path: 5"):
        BeliefPlanner(exp2, ModelParams(), BeliefParams(l_max=3)).plan(0)
    with pytest.raises(ModelError, match="belief l_max: expected an integer >= 1"):
        BeliefParams(l_max=0)
    with pytest.raises(ModelError, match="mode"):
        planner.plan(0, "teaching")
    with pytest.raises(ModelError, match="beam_width"):
        BeliefParams(beam_width=0)
    with pytest.raises(ModelError, match="gain"):
        BeliefParams(gain="entropy")
    with pytest.raises(WorldError, match="unknown hypothesis"):
        planner.plan("nope")
    with pytest.raises(ModelError, match="out of range"):
        planner.plan(99)
    assert default_l_max(exp2) == 5 + 6


def test_the_older_names_of_l_max_still_work_and_say_so(exp2) -> None:
    with pytest.warns(DeprecationWarning, match="use l_max"):
        assert BeliefParams(horizon=7).l_max == 7
    with pytest.warns(DeprecationWarning, match=r"BeliefParams\(l_max=...\)"):
        planner = BeliefPlanner(exp2, ModelParams(l_max=9), horizon_from_l_max=True)
    assert planner.l_max == 9 and len(planner.plan(0).actions) <= 9


def test_posterior_gain_variant_also_gives_valid_paths(exp2) -> None:
    planner = BeliefPlanner(exp2, ModelParams(l_max=9), BeliefParams(l_max=9, gain="posterior"))
    for h in (0, 5):
        assert_valid_demonstration(exp2, planner.plan(h), 9)


@pytest.mark.expensive
def test_grid30_showing_beats_doing_for_every_hypothesis(grid30) -> None:
    """On the 30 x 30 world (where enumeration cannot finish) the literal observer ends with a
    higher posterior on the truth after the belief planner's showing demonstration than after the most
    probable doing demonstration, for every one of the 16 hypotheses; the paths are valid."""
    planner = BeliefPlanner(grid30, ModelParams())
    for h in range(grid30.n_hypotheses):
        show = planner.plan(h, "showing")
        doing = planner.plan(h, "doing")
        assert_valid_demonstration(grid30, show, l_max_ceiling(grid30))
        assert_valid_demonstration(grid30, doing, planner.doing_l_max)
        assert show.log_posterior[-1, h] > doing.log_posterior[-1, h]


def test_sampled_showing_is_seeded_valid_and_follows_alpha(exp2) -> None:
    planner = BeliefPlanner(exp2, ModelParams(l_max=9), BeliefParams(l_max=9))
    first = [planner.plan(h, "showing", "sample", np.random.default_rng(4)).action_string for h in range(8)]
    again = [planner.plan(h, "showing", "sample", np.random.default_rng(4)).action_string for h in range(8)]
    assert first == again
    rng = np.random.default_rng(9)
    draws = [planner.plan(2, "showing", "sample", rng) for _ in range(30)]
    for demo in draws:
        assert_valid_demonstration(exp2, demo, 9)
    assert len({d.action_string for d in draws}) > 1
    # A very maximising teacher (alpha = 1e5) picks the candidate the observer believes most: at least as
    # informative as the best-J path, which is one of the candidates.
    greedy = BeliefPlanner(exp2, ModelParams(l_max=9, alpha=1e5), BeliefParams(l_max=9))
    for h in range(exp2.n_hypotheses):
        sampled = greedy.plan(h, "showing", "sample", np.random.default_rng(0))
        assert sampled.log_posterior[-1, h] >= greedy.plan(h).log_posterior[-1, h] - 1e-3
    with pytest.raises(ModelError, match="needs an rng"):
        planner.plan(0, "showing", "sample")


def test_automatic_l_max_follows_the_gain_rule(exp2) -> None:
    """l_max None: the search extends while P(R*) rises by gain_per_step per extra action. With a
    price of 1 per step nothing longer than the first complete path pays; with a lower price the paths
    grow and the observer ends more convinced; the search stops where no longer path could pay."""
    shortest = int(exp2.distance_to_absorbing()[exp2.start])
    for h in range(exp2.n_hypotheses):
        strict = BeliefPlanner(exp2, ModelParams(), BeliefParams(gain_per_step=1.0)).plan(h)
        assert len(strict.actions) == shortest
        demo = BeliefPlanner(exp2, ModelParams(), BeliefParams()).plan(h)
        assert_valid_demonstration(exp2, demo, l_max_ceiling(exp2))
        p = float(demo.p_true[-1])
        assert p >= float(strict.p_true[-1]) - 1e-12
        stop_bound = len(demo.actions) + (1 - p) / BeliefParams().gain_per_step
        assert len(demo.actions) <= demo.l_max <= stop_bound + 1


def test_automatic_l_max_shows_better_than_the_fixed_default(exp2) -> None:
    """The old fixed default (shortest path + 6 on exp2) left the observer at a mean P(R*) near one half;
    the gain rule goes on while it pays."""
    fixed = BeliefPlanner(exp2, ModelParams(), BeliefParams(l_max=default_l_max(exp2)))
    auto = BeliefPlanner(exp2, ModelParams(), BeliefParams())
    p_fixed = np.mean([fixed.plan(h).p_true[-1] for h in range(exp2.n_hypotheses)])
    p_auto = np.mean([auto.plan(h).p_true[-1] for h in range(exp2.n_hypotheses)])
    assert p_auto > p_fixed + 0.1
    assert p_auto > 0.85
