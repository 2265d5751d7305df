"""The paper's Experiments 1 and 2 from the model (`pedirl reproduce`): results and tables for Figures 1 and 2.

Experiment 1 (Section 3, Figure 1), world exp1 at lambda=2, alpha=1, p_min=1e-6, l_max=4, under both goal
readings side by side (core/world.GOAL_READINGS: every goal absorbing under every hypothesis, or only the
hypothesis's own): per goal the two most probable showing trajectories that end in that goal and, for
contrast, the most probable doing one; the counts of penultimate cells among seeded samples (30 per goal and
mode, like the ~30 participants per condition); P(up-then-right)/P(right-then-up) for & under showing (the
paper's claim), under doing, and their ratio; and a looping showing trajectory for % at l_max=10 chosen by
the paper's mechanism (`find_loop`), with the signal of each step.

Experiment 2 (Section 4.3, Figure 2), world exp2 at lambda=2, alpha=1, p_min=1e-6, l_max=11: per reward
code the model's top-2 doing and showing demonstrations, MLIRL on each one alone, and the distance
between the learned and the true (orange, purple, cyan) weights (Figure 2b). MLIRL settings: temperature
2 (the model's own lambda), Boltzmann backup (the cited MLIRL's), goal weight fixed at the true +10, non-goal weights in
[-10, 0] (the bound is the goal's magnitude, not the true penalty -2), 3 restarts.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.params import GOAL_READINGS, MLIRLOptions, ModelParams

if TYPE_CHECKING:
    import numpy as np

    from pedirl_ros.core.mlirl import MLIRLResult
    from pedirl_ros.core.model import TrajectoryModel
    from pedirl_ros.core.world import World

EXP1_PARAMS = ModelParams(temperature=2.0, alpha=1.0, p_min=1e-6, l_max=4)
EXP1_LOOP_L_MAX = 10
EXP2_PARAMS = ModelParams(temperature=2.0, alpha=1.0, p_min=1e-6, l_max=11)
EXP2_MLIRL = MLIRLOptions(temperature=2.0, weight_bound=10.0, restarts=3, backup="boltzmann")
COLORED = ("orange", "purple", "cyan")


@dataclass(frozen=True)
class Ranked:
    """One trajectory of a ranking: its rank (1 = most probable), actions, states and probability."""

    rank: int
    actions: str
    states: tuple[int, ...]
    p: float


def _ranked(model: TrajectoryModel, h: int, mode: str, k: int) -> tuple[Ranked, ...]:
    import numpy as np
    ts = model.trajectories
    log_p = model.log_distribution(mode)
    return tuple(Ranked(r, ts.actions(int(j)), tuple(int(s) for s in ts.states(int(j))), float(np.exp(log_p[h, j])))
                 for r, j in enumerate(model.top(h, mode, k), start=1))


# --------------------------------------------------------------------------- experiment 1


@dataclass(frozen=True)
class Exp1Goal:
    hypothesis: str
    showing: tuple[Ranked, ...]
    doing: tuple[Ranked, ...]
    penultimate_showing: dict[tuple[int, int], int]
    penultimate_doing: dict[tuple[int, int], int]


@dataclass(frozen=True)
class Exp1Effect:
    """For the up-and-right goal: P(up-then-right) / P(right-then-up) under showing and under doing."""

    hypothesis: str
    up_then_right: str
    right_then_up: str
    ratio_showing: float
    ratio_doing: float

    @property
    def ratio_of_ratios(self) -> float:
        return self.ratio_showing / self.ratio_doing


@dataclass(frozen=True)
class Exp1Loop:
    """Figure 1d: a showing trajectory that loops back to a state to take a signalling action again.

    signals: float[n_steps], each step's signal for the true goal (`step_signals`); loop: (first, last)
    step indices of the loop, from the step that leaves the state to the step that leaves it again.
    """

    ranked: Ranked
    signals: tuple[float, ...]
    loop: tuple[int, int]


@dataclass(frozen=True)
class Exp1Result:
    world: World
    params: ModelParams
    goals: tuple[Exp1Goal, ...]
    effect: Exp1Effect | None
    loop_hypothesis: str | None
    loop_l_max: int
    loop: Exp1Loop | None
    n_samples: int
    seed: int

    @property
    def reading(self) -> str:
        return self.world.goal_reading


def own_goal_mask(world: World) -> np.ndarray:
    """bool[n_hypotheses, n_states]: the goal cells of each hypothesis (absorbing cells it rewards most),
    whatever the world's goal reading: Figure 1 draws only trajectories that end there."""
    from pedirl_ros.core.world import own_goals
    return own_goals(world.absorbing, world.reward)


def _ranked_to_goal(model: TrajectoryModel, h: int, mode: str, k: int) -> tuple[Ranked, ...]:
    """The k most probable trajectories of a mode among those that end in hypothesis h's own goal."""
    import numpy as np
    ts = model.trajectories
    ends = own_goal_mask(model.world)[h, ts.node_state[ts.leaf]]
    log_p = np.where(ends, model.log_distribution(mode)[h], -np.inf)
    order = np.lexsort((np.arange(len(log_p)), -log_p))[:k]
    return tuple(Ranked(r, ts.actions(int(j)), tuple(int(s) for s in ts.states(int(j))), float(np.exp(log_p[j])))
                 for r, j in enumerate(order, start=1) if np.isfinite(log_p[j]))


def _penultimate(model: TrajectoryModel, h: int, mode: str, rng: np.random.Generator, n: int) -> dict:
    """Penultimate cells of n demonstrations drawn from the mode's P(j | R) given that j ends in R's goal."""
    import numpy as np
    counts: dict[tuple[int, int], int] = {}
    ts = model.trajectories
    ends = own_goal_mask(model.world)[h, ts.node_state[ts.leaf]]
    p = np.where(ends, np.exp(model.log_distribution(mode)[h]), 0.0)
    for j in rng.choice(len(p), size=n, p=p / p.sum()):
        states = ts.states(int(j))
        if len(states) >= 2:
            cell = model.world.cell(int(states[-2]))
            counts[cell] = counts.get(cell, 0) + 1
    return counts


def up_right_effect(world: World, model: TrajectoryModel, hypothesis: str) -> Exp1Effect | None:
    """The Section 3 effect for a goal up and to the right of the start; None if it does not apply."""
    import numpy as np
    h = world.hypothesis_index(hypothesis)
    goal_cells = [world.cell(s) for s in np.flatnonzero(world.absorbing) if world.reward[h, s] > 0]
    if len(goal_cells) != 1:
        return None
    (gx, gy), (sx, sy) = goal_cells[0], world.cell(world.start)
    dx, dy = gx - sx, gy - sy
    if dx <= 0 or dy <= 0:
        return None
    utr, rtu = "^" * dy + ">" * dx, ">" * dx + "^" * dy
    ts = model.trajectories
    ju, jr = ts.find(utr), ts.find(rtu)
    if ju is None or jr is None:
        return None
    show, do = model.log_distribution("showing")[h], model.log_distribution("doing")[h]
    return Exp1Effect(hypothesis, utr, rtu, float(np.exp(show[ju] - show[jr])), float(np.exp(do[ju] - do[jr])))


def step_signals(model: TrajectoryModel, h: int, states: Sequence[int], actions: str) -> np.ndarray:
    """Each step's signal for hypothesis h, float[n_steps]: log P_doing(a|s, R_h) - log sum_R P(R) P_doing(a|s, R),
    the log factor by which the step alone moves a literal observer's belief in R_h (> 0: evidence for R_h,
    < 0: it signals another hypothesis)."""
    import numpy as np

    from pedirl_ros.core.planning import logsumexp
    from pedirl_ros.core.world import ACTIONS
    log_pi, prior = model.log_pi, model.log_prior
    out = []
    for s, a in zip(states[:-1], actions, strict=False):
        col = log_pi[:, int(s), ACTIONS.index(a)]
        out.append(float(col[h] - logsumexp(col + prior)))
    return np.array(out)


def find_loop(signals: np.ndarray, states: Sequence[int]) -> tuple[int, int] | None:
    """The paper's looping mechanism in one trajectory: it returns to a state s (steps i..k-1 lead from s back to
    s) at low signalling cost (no step of the loop has a negative signal) to take from s a step whose signal is
    positive and at least that of every step in the loop. Returns (i, k) of the first such loop, or None."""
    for k in range(1, len(signals)):
        for i in range(k):
            if states[i] == states[k]:
                inner = signals[i:k]
                if signals[k] > 0 and inner.min() >= 0 and signals[k] >= inner.max():
                    return i, k
    return None


def _loop(world: World, params: ModelParams, hypothesis: str, l_max: int, search: int = 2000) -> Exp1Loop | None:
    """The most probable showing trajectory (at a long l_max) that loops by the paper's mechanism (find_loop)."""
    from pedirl_ros.core import measures
    from pedirl_ros.core.model import build_model
    try:
        model = build_model(world, dataclasses.replace(params, l_max=l_max))
    except ModelError:
        return None
    h = world.hypothesis_index(hypothesis)
    for r in _ranked_to_goal(model, h, "showing", search):
        if measures.revisits(r.states) == 0:
            continue
        signals = step_signals(model, h, r.states, r.actions)
        found = find_loop(signals, r.states)
        if found is not None:
            return Exp1Loop(r, tuple(float(v) for v in signals), found)
    return None


def run_exp1(world_name: str | World = "exp1", *, seed: int = 0, n_samples: int = 30,
             reading: str | None = None, params: ModelParams = EXP1_PARAMS) -> Exp1Result:
    """Figure 1's data under one goal reading (None: the world file's): top showing/doing trajectories per goal
    (among those that end in that goal), penultimate counts, the & effect, a loop."""
    import numpy as np

    from pedirl_ros.core.model import build_model
    from pedirl_ros.core.world import World, load_world, with_goal_reading
    world = load_world(world_name) if not isinstance(world_name, World) else world_name
    if reading is not None:
        world = with_goal_reading(world, reading)
    rng = np.random.default_rng(seed)
    model = build_model(world, params)
    goals = []
    for h, name in enumerate(world.hypotheses):
        goals.append(Exp1Goal(
            hypothesis=name,
            showing=_ranked_to_goal(model, h, "showing", 2),
            doing=_ranked_to_goal(model, h, "doing", 1),
            penultimate_showing=_penultimate(model, h, "showing", rng, n_samples),
            penultimate_doing=_penultimate(model, h, "doing", rng, n_samples),
        ))
    effect = None
    for name in world.hypotheses:
        effect = up_right_effect(world, model, name)
        if effect is not None and name == "&":
            break
    loop_h = "%" if "%" in world.hypotheses else world.hypotheses[0]
    loop = _loop(world, params, loop_h, EXP1_LOOP_L_MAX)
    return Exp1Result(world, params, tuple(goals), effect, loop_h, EXP1_LOOP_L_MAX, loop, n_samples, seed)


def run_exp1_readings(world_name: str = "exp1", *, seed: int = 0, n_samples: int = 30) -> tuple[Exp1Result, ...]:
    """Experiment 1 under both goal readings, "all" first (GOAL_READINGS), same seed."""
    from pedirl_ros.core.world import load_world
    world = load_world(world_name)
    return tuple(run_exp1(world, seed=seed, n_samples=n_samples, reading=r) for r in GOAL_READINGS)


def exp1_tables(results: Sequence[Exp1Result]) -> dict[str, tuple[list[str], list[list]]]:
    top_rows, pen_rows, effect_rows, loop_rows = [], [], [], []
    n_samples = results[0].n_samples
    for res in results:
        for g in res.goals:
            for mode, ranked in (("showing", g.showing), ("doing", g.doing)):
                for r in ranked:
                    top_rows.append([res.reading, g.hypothesis, mode, r.rank, r.actions, f"{r.p:.4f}"])
            cells = sorted(set(g.penultimate_showing) | set(g.penultimate_doing))
            for c in cells:
                pen_rows.append([res.reading, g.hypothesis, f"({c[0]}, {c[1]})", g.penultimate_showing.get(c, 0),
                                 g.penultimate_doing.get(c, 0)])
        if res.effect is not None:
            e = res.effect
            effect_rows.append([res.reading, e.hypothesis, e.up_then_right, e.right_then_up, f"{e.ratio_showing:.4f}",
                                f"{e.ratio_doing:.4f}", f"{e.ratio_of_ratios:.3f}",
                                "yes" if e.ratio_showing > 1 else "no"])
        if res.loop is not None:
            lp = res.loop
            i, k = lp.loop
            steps = " ".join(f"{a}{v:+.2f}" for a, v in zip(lp.ranked.actions, lp.signals, strict=True))
            loop_rows.append([res.reading, res.loop_hypothesis, res.loop_l_max, lp.ranked.rank, lp.ranked.actions,
                              f"{i}-{k}", steps, f"{lp.ranked.p:.3g}"])
    tables = {"exp1_top": (["goal reading", "goal", "mode", "rank", "actions", "P(j|R)"], top_rows)}
    tables["exp1_penultimate"] = (["goal reading", "goal", "penultimate cell", f"showing (of {n_samples})",
                                   f"doing (of {n_samples})"], pen_rows)
    if effect_rows:
        tables["exp1_effect"] = (["goal reading", "goal", "up-then-right", "right-then-up", "P ratio showing",
                                  "P ratio doing", "showing / doing", "showing prefers up-then-right"], effect_rows)
    if loop_rows:
        tables["exp1_loop"] = (["goal reading", "goal", "l_max", "rank", "actions", "loop (steps)",
                                "signal of each step (nats)", "P_showing"], loop_rows)
    return tables


# --------------------------------------------------------------------------- experiment 2


@dataclass(frozen=True)
class Exp2Demo:
    mode: str
    ranked: Ranked
    fit: MLIRLResult
    distance: float


@dataclass(frozen=True)
class Exp2Code:
    hypothesis: str
    true_weights: np.ndarray  # float[3], orange, purple, cyan
    demos: tuple[Exp2Demo, ...]

    def of(self, mode: str) -> tuple[Exp2Demo, ...]:
        return tuple(d for d in self.demos if d.mode == mode)


@dataclass(frozen=True)
class Exp2Human:
    """MLIRL on each human demonstration alone (Figure 2b's human bars).

    distances: condition -> float[n_demonstrations], |learned - true| over (orange, purple, cyan).
    mean_weights: (hypothesis, condition) -> float[n_features], MLIRL's weights averaged over the group.
    """

    source: str
    distances: dict[str, np.ndarray]
    mean_weights: dict[tuple[str, str], np.ndarray]
    n_unconverged: int

    def summary(self, condition: str) -> tuple[float, float, int]:
        from pedirl_ros.core.measures import mean_se
        d = self.distances[condition]
        return (*mean_se(d), len(d))


@dataclass(frozen=True)
class Exp2Result:
    world: World
    params: ModelParams
    mlirl: MLIRLOptions
    codes: tuple[Exp2Code, ...]
    top_k: int
    seconds: float = 0.0
    notes: tuple[str, ...] = field(default=())
    human: Exp2Human | None = None

    def distances(self, mode: str) -> np.ndarray:
        """float[n_codes * top_k]: |learned - true| over (orange, purple, cyan), every code and rank."""
        import numpy as np
        return np.array([d.distance for c in self.codes for d in c.of(mode)])

    def summary(self, mode: str) -> tuple[float, float, int]:
        """(mean distance, standard error, n) for a mode (Figure 2b)."""
        from pedirl_ros.core.measures import mean_se
        d = self.distances(mode)
        return (*mean_se(d), len(d))

    def mean_weights(self, hypothesis: str, mode: str) -> np.ndarray:
        """float[n_features], MLIRL's weights averaged over the top-k demonstrations (Figure 2 rows 4-5)."""
        import numpy as np
        code = next(c for c in self.codes if c.hypothesis == hypothesis)
        return np.mean([d.fit.weights for d in code.of(mode)], axis=0)


def read_human(world: World, path: str) -> list:
    """The demonstrations of a file, all of `world` (ModelError otherwise)."""
    from pedirl_ros.core.demonstrations import WorldCache, read_demonstrations

    demos = read_demonstrations(path, worlds=WorldCache({world.name: world}))
    if not demos:
        raise ModelError(f"{path}: no demonstrations")
    other = sorted({d.world for d in demos} - {world.name})
    if other:
        raise ModelError(f"{path}: demonstrations of world {other[0]!r}; Figure 2 needs world {world.name!r}")
    return demos


def human_mlirl(world: World, path: str, *, options: MLIRLOptions = EXP2_MLIRL, seed: int = 0,
                demos: list | None = None) -> Exp2Human:
    """MLIRL on each demonstration of a demonstrations file alone (the human bars of Figure 2b), per condition."""
    import numpy as np

    from pedirl_ros.core.mlirl import mlirl
    demos = read_human(world, path) if demos is None else demos
    cols = [world.features.index(f) for f in COLORED]
    distances: dict[str, list[float]] = {}
    weights: dict[tuple[str, str], list[np.ndarray]] = {}
    unconverged = 0
    fits: dict[tuple, MLIRLResult] = {}  # MLIRL sees a demonstration only through its steps: same path, same fit
    for d in demos:
        key = (tuple(d.states.tolist()), tuple(d.actions.tolist()))
        if key not in fits:
            fits[key] = mlirl(world, [d], options=options, rng=np.random.default_rng([seed, len(fits)]))
        fit = fits[key]
        h = world.hypothesis_index(d.hypothesis)
        distance = float(np.linalg.norm(fit.weights[cols] - world.feature_reward[h, cols]))
        distances.setdefault(d.condition, []).append(distance)
        weights.setdefault((d.hypothesis, d.condition), []).append(fit.weights)
        unconverged += not fit.converged
    return Exp2Human(str(path), {c: np.array(v) for c, v in sorted(distances.items())},
                     {k: np.mean(v, axis=0) for k, v in weights.items()}, unconverged)


def run_exp2(
    world_name: str = "exp2", *, params: ModelParams = EXP2_PARAMS, options: MLIRLOptions = EXP2_MLIRL,
    top_k: int = 2, seed: int = 0, demonstrations: str | None = None,
) -> Exp2Result:
    """Figure 2's data: the model's top-k demonstrations per code and mode, MLIRL on each, the distances; with a
    demonstrations file (e.g. `pedirl import comdem`'s), MLIRL on each human demonstration too."""
    import numpy as np

    from pedirl_ros.core.mlirl import mlirl
    from pedirl_ros.core.model import build_model
    from pedirl_ros.core.world import load_world
    t0 = time.perf_counter()
    world = load_world(world_name)
    missing = [f for f in COLORED if f not in world.features]
    if missing:
        raise ModelError(f"reproduce exp2: world {world.name!r} has no feature {missing[0]!r}")
    cols = [world.features.index(f) for f in COLORED]
    human_demos = read_human(world, demonstrations) if demonstrations is not None else None
    model = build_model(world, params)
    rng = np.random.default_rng(seed)
    codes = []
    for h, name in enumerate(world.hypotheses):
        demos = []
        for mode in ("doing", "showing"):
            for r in _ranked(model, h, mode, top_k):
                states = np.array(r.states)
                actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
                fit = mlirl(world, [(states, actions)], options=options, rng=rng)
                dist = float(np.linalg.norm(fit.weights[cols] - world.feature_reward[h, cols]))
                demos.append(Exp2Demo(mode, r, fit, dist))
        codes.append(Exp2Code(name, world.feature_reward[h, cols].copy(), tuple(demos)))
    notes = []
    unconverged = sum(not d.fit.converged for c in codes for d in c.demos)
    if unconverged:
        notes.append(f"{unconverged} MLIRL runs on model demonstrations stopped before convergence")
    human = None
    if demonstrations is not None:
        human = human_mlirl(world, demonstrations, options=options, seed=seed, demos=human_demos)
        if human.n_unconverged:
            notes.append(f"{human.n_unconverged} MLIRL runs on human demonstrations stopped before convergence")
    return Exp2Result(world, params, options, tuple(codes), top_k, time.perf_counter() - t0, tuple(notes), human)


def exp2_tables(result: Exp2Result) -> dict[str, tuple[list[str], list[list]]]:
    from pedirl_ros.core import measures
    world = result.world
    rows = []
    for c in result.codes:
        for d in c.demos:
            w = d.fit.weights
            rows.append([c.hypothesis, d.mode, d.ranked.rank, d.ranked.actions,
                         *[f"{w[world.features.index(f)]:.2f}" for f in world.features],
                         f"{d.distance:.3f}", f"{d.fit.log_likelihood:.3f}", "yes" if d.fit.converged else "no"])
    tables = {"exp2_mlirl": (["code", "mode", "rank", "actions", *[f"w_{f}" for f in world.features],
                              "distance", "log-lik", "converged"], rows)}
    summary = []
    for mode in ("doing", "showing"):
        m, se, n = result.summary(mode)
        summary.append([mode, f"{m:.3f}", f"{se:.3f}", n])
    summary = [["model", *row] for row in summary]
    if result.human is not None:
        for cond in result.human.distances:
            m, se, n = result.human.summary(cond)
            summary.append(["human", cond, f"{m:.3f}", f"{se:.3f}", n])
    tables["exp2_distance"] = (["data", "mode / condition", "mean distance", "SE", "n"], summary)
    # behavioural measures of the same model demonstrations (Section 4.2.2), per mode
    recs = []
    for c in result.codes:
        for d in c.demos:
            recs.append((d.mode, f"{c.hypothesis}-{d.ranked.rank}",
                         measures.path_measures(world, d.ranked.states, hypothesis=c.hypothesis)))
    summaries, _ = measures.summarize(recs, measures=("variety_entropy", "colored_preference", "revisits"))
    tables["exp2_measures"] = (["measure", "mode", "mean", "SE", "n"],
                               [[s.measure, s.condition, f"{s.mean:.3f}", f"{s.se:.3f}", s.n_demonstrations]
                                for s in summaries])
    return tables


# --------------------------------------------------------------------------- command
