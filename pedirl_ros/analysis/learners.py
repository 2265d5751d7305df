"""Observer models against learners: does the literal or the pragmatic observer predict what learners infer?

For every demonstration a learner saw, each observer model gives a posterior over the world's hypotheses:

- literal (Eq. 3): P(R | j) proportional to P(R) prod_t P_doing(a_t | s_t, R), defined for any path;
- pragmatic: P(R | j) proportional to P(R) P_showing(j | R) (Eq. 5, core/pragmatic.py). It is defined only
  for the kept trajectory set of Algorithm 1 (l_max, p_min). A demonstration outside it (longer than l_max,
  or a path whose doing probability fell below p_min) gets the pragmatic observer's documented fallback,
  the literal posterior of the whole path, and is counted (`off_tree`).

From the posterior, for a feature question P(feature safe | j) = sum_R P(R | j) [feature safe under R]; the
model's predicted probability of a correct judgment is that of the true answer (P(safe) when the feature is
safe under the demonstrator's hypothesis, else 1 - P(safe)); for a reward question it is P(R_true | j).

A model's likelihood of a learner's answer treats the learner as sampling the answer from the model's
posterior (probability matching) with a lapse rate eps (an answer at random): P(answer) = eps / n_options
+ (1 - eps) P_model(answer). eps is fitted per model and group by maximum likelihood in [0, 1] (eps = 1 is
chance), or fixed. Graded: the confidence c (0..100) makes each answer a soft label: weight
y = 1/n + (1 - 1/n) c/100 on the given answer and the rest shared by the others; the log-likelihood is then
sum y log P(answer) + (1 - y) log P(other answers), a confidence of 0 saying nothing.

Accuracies are averaged per learner first (a learner's share of correct answers, and the model's mean
predicted probability of a correct answer over the same judgments); means and standard errors are over
learners. Everything here is numpy; the CLI prints, the plotting module draws.
"""

from __future__ import annotations

import math
from collections import OrderedDict, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pedirl_ros.core.demonstrations import Demonstration, WorldCache
from pedirl_ros.core.errors import JudgmentError
from pedirl_ros.core.judgments import Judgment, condition_mode, feature_safe
from pedirl_ros.core.measures import mean_se
from pedirl_ros.core.model import ModelParams, TrajectoryModel, build_model
from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.pragmatic import OBSERVER_MODELS, PragmaticObserver
from pedirl_ros.core.world import World

MODELS = OBSERVER_MODELS
"""("literal", "pragmatic"), the observer models scored."""

_MODEL_CACHE: OrderedDict[tuple[int, ModelParams], tuple[World, TrajectoryModel, PragmaticObserver]] = OrderedDict()
_MODEL_CACHE_SIZE = 4


def observer_model(world: World, params: ModelParams) -> tuple[TrajectoryModel, PragmaticObserver]:
    """Algorithm 1 for (world, params) and the pragmatic observer over it: built once, then cached.

    The cache keeps the last few (world, parameters) pairs of this process; the world is held, so its
    identity stays valid as the key.
    """
    key = (id(world), params)
    hit = _MODEL_CACHE.get(key)
    if hit is not None and hit[0] is world:
        _MODEL_CACHE.move_to_end(key)
        return hit[1], hit[2]
    model = build_model(world, params)
    observer = PragmaticObserver(model)
    _MODEL_CACHE[key] = (world, model, observer)
    while len(_MODEL_CACHE) > _MODEL_CACHE_SIZE:
        _MODEL_CACHE.popitem(last=False)
    return model, observer


@dataclass(frozen=True)
class DemoPosteriors:
    """Each observer model's posterior after each demonstration.

    Fields:
        demos: the demonstration ids, in order.
        hypotheses: the world's hypotheses (axis 1 of the posteriors) per demonstration's world.
        posterior: model -> float[n_demos, n_hypotheses] (the worlds of the demonstrations must share one
            hypothesis list, so that the axis means the same for all of them).
        off_tree: bool[n_demos], the pragmatic observer fell back to the literal posterior.
        longer_than_l_max: bool[n_demos], of those, the ones longer than l_max (the rest left the kept set
            through a step below p_min).
    """

    demos: tuple[str, ...]
    hypotheses: tuple[tuple[str, ...], ...]
    posterior: dict[str, np.ndarray]
    off_tree: np.ndarray
    longer_than_l_max: np.ndarray


def demo_posteriors(
    demos: Sequence[Demonstration], params: ModelParams, worlds: WorldCache | None = None
) -> DemoPosteriors:
    """Literal and pragmatic posteriors for each demonstration (module docstring), with the fallback counted."""
    worlds = worlds or WorldCache()
    n_h: tuple[str, ...] | None = None
    rows: dict[str, list[np.ndarray]] = {m: [] for m in MODELS}
    off, longer, hyps = [], [], []
    for d in demos:
        world = worlds.get(d.world)
        if n_h is None:
            n_h = world.hypotheses
        elif world.hypotheses != n_h:
            raise JudgmentError(f"{d.source}: world {world.name!r} has the hypotheses {', '.join(world.hypotheses)}, "
                                f"the other demonstrations' worlds {', '.join(n_h)}: score one hypothesis set at a "
                                "time")
        model, pragmatic = observer_model(world, params)
        literal = batch_log_posterior(model.log_pi, d.states[:-1], d.actions, model.log_prior)
        pragmatic.reset()
        for s, a in zip(d.states[:-1], d.actions, strict=True):
            pragmatic.update(int(s), int(a))
        rows["literal"].append(np.exp(literal))
        rows["pragmatic"].append(pragmatic.posterior)
        off.append(not pragmatic.on_tree)
        longer.append(not pragmatic.on_tree and d.n_steps > params.l_max)
        hyps.append(world.hypotheses)
    return DemoPosteriors(
        demos=tuple(d.demo for d in demos),
        hypotheses=tuple(hyps),
        posterior={m: np.array(v).reshape(len(demos), -1) for m, v in rows.items()},
        off_tree=np.array(off, dtype=bool),
        longer_than_l_max=np.array(longer, dtype=bool),
    )


@dataclass(frozen=True)
class ScoredJudgments:
    """Per-judgment predictions; arrays are float[n_judgments] or bool[n_judgments] in file order.

    Fields:
        judgments: the judgments.
        teacher: the demonstrator's condition per judgment (showing / doing, or the file's label).
        learner: the learner's condition (showing / doing, or the file's label).
        correct: the learner's answer is right.
        p_correct: model -> the model's probability of the right answer.
        p_answer: model -> the model's probability of the learner's answer.
        p_options: model -> float[n_judgments, max_options]: the model's probability of every possible answer,
            the learner's answer first (feature questions: 2 columns; padding columns nan).
        p_safe: model -> P(feature safe | demonstration) (nan for reward questions).
        graded: weight y of the given answer as a soft label (from the confidence; 1 when none).
        n_options: 2 for feature questions, n_hypotheses for reward questions.
        off_tree: the pragmatic observer used its fallback on this judgment's demonstration.
    """

    judgments: tuple[Judgment, ...]
    teacher: tuple[str, ...]
    learner: tuple[str, ...]
    correct: np.ndarray
    p_correct: dict[str, np.ndarray]
    p_answer: dict[str, np.ndarray]
    p_options: dict[str, np.ndarray]
    p_safe: dict[str, np.ndarray]
    graded: np.ndarray
    n_options: np.ndarray
    off_tree: np.ndarray


def score_judgments(
    demos: Sequence[Demonstration],
    judgments: Sequence[Judgment],
    params: ModelParams,
    worlds: WorldCache | None = None,
) -> tuple[DemoPosteriors, ScoredJudgments]:
    """Each model's prediction for each judgment (judgments checked against the demonstrations first)."""
    worlds = worlds or WorldCache()
    by_id = {d.demo: i for i, d in enumerate(demos)}
    missing = [j for j in judgments if j.demo not in by_id]
    if missing:
        raise JudgmentError(f"{missing[0].source}: field 'demo': unknown demonstration {missing[0].demo!r}")
    used = sorted({by_id[j.demo] for j in judgments})
    seen = [demos[i] for i in used]
    post = demo_posteriors(seen, params, worlds)
    row_of = {d.demo: k for k, d in enumerate(seen)}
    # safe[k, h, f]-style lookups: per (world, feature), which hypotheses make the feature safe
    safe_mask: dict[tuple[str, str], np.ndarray] = {}
    n = len(judgments)
    p_correct = {m: np.empty(n) for m in MODELS}
    n_max = post.posterior[MODELS[0]].shape[1] if any(j.question == "reward" for j in judgments) else 2
    p_options = {m: np.full((n, n_max), np.nan) for m in MODELS}
    p_safe = {m: np.full(n, np.nan) for m in MODELS}
    correct = np.empty(n, dtype=bool)
    graded = np.empty(n)
    n_options = np.empty(n, dtype=np.int64)
    off = np.empty(n, dtype=bool)
    teacher, learner = [], []
    for i, j in enumerate(judgments):
        d = demos[by_id[j.demo]]
        world = worlds.get(d.world)
        k = row_of[j.demo]
        off[i] = post.off_tree[k]
        teacher.append(condition_mode(d.condition) or d.condition)
        learner.append(condition_mode(j.condition) or j.condition)
        c = 1.0 if j.confidence is None else j.confidence / 100.0
        if j.question == "feature":
            key = (d.world, j.feature)
            if key not in safe_mask:
                safe_mask[key] = np.array([feature_safe(world, h, j.feature) for h in world.hypotheses])
            mask = safe_mask[key]
            truth_safe = bool(mask[world.hypothesis_index(d.hypothesis)])
            correct[i] = j.judged_safe == truth_safe
            n_options[i] = 2
            for m in MODELS:
                ps = float(post.posterior[m][k, mask].sum())
                ps = min(max(ps, 0.0), 1.0)
                p_safe[m][i] = ps
                p_correct[m][i] = ps if truth_safe else 1.0 - ps
                p_options[m][i, :2] = (ps, 1.0 - ps) if j.judged_safe else (1.0 - ps, ps)
        else:
            h_true = world.hypothesis_index(d.hypothesis)
            h_said = world.hypothesis_index(j.judgment)
            correct[i] = h_true == h_said
            n_options[i] = world.n_hypotheses
            for m in MODELS:
                row = post.posterior[m][k]
                p_correct[m][i] = row[h_true]
                p_options[m][i, : len(row)] = np.r_[row[h_said], np.delete(row, h_said)]
        base = 1.0 / n_options[i]
        graded[i] = base + (1.0 - base) * c
    return post, ScoredJudgments(
        judgments=tuple(judgments), teacher=tuple(teacher), learner=tuple(learner), correct=correct,
        p_correct=p_correct, p_answer={m: v[:, 0].copy() for m, v in p_options.items()}, p_options=p_options,
        p_safe=p_safe, graded=graded, n_options=n_options, off_tree=off,
    )


# --------------------------------------------------------------------------- summaries


@dataclass(frozen=True)
class Cell:
    """One cell of the 2 x 2: demonstrator condition x learner condition, for one question kind.

    Fields: n_learners, n_judgments; human (mean, SE) of per-learner accuracy; model -> (mean, SE) of the
    per-learner mean predicted probability of a correct answer.
    """

    question: str
    teacher: str
    learner: str
    n_learners: int
    n_judgments: int
    human: tuple[float, float]
    model: dict[str, tuple[float, float]]


def _order(labels: set[str]) -> list[str]:
    known = [x for x in ("showing", "doing") if x in labels]
    return known + sorted(labels - set(known))


def accuracy_table(scored: ScoredJudgments) -> list[Cell]:
    """The teacher x learner table per question kind, per-learner averages first (module docstring)."""
    groups: dict[tuple[str, str, str, str], list[int]] = defaultdict(list)
    for i, j in enumerate(scored.judgments):
        groups[(j.question, scored.teacher[i], scored.learner[i], j.participant)].append(i)
    cells = []
    questions = [q for q in ("feature", "reward") if any(j.question == q for j in scored.judgments)]
    for q in questions:
        teachers = _order({t for (qq, t, _, _) in groups if qq == q})
        learners = _order({lc for (qq, _, lc, _) in groups if qq == q})
        for t in teachers:
            for lc in learners:
                members = [idx for (qq, tt, ll, _), idx in groups.items() if (qq, tt, ll) == (q, t, lc)]
                if not members:
                    continue
                human = np.array([scored.correct[idx].mean() for idx in members])
                model = {m: mean_se(np.array([scored.p_correct[m][idx].mean() for idx in members]))
                         for m in MODELS}
                cells.append(Cell(q, t, lc, len(members), sum(len(idx) for idx in members), mean_se(human), model))
    return cells


@dataclass(frozen=True)
class Correlation:
    """Pearson r across demonstrations between human accuracy and a model's predicted accuracy."""

    question: str
    learner: str  # a learner condition, or "all"
    n_demos: int
    r: dict[str, float]


def _pearson(a: np.ndarray, b: np.ndarray) -> float:
    if len(a) < 3 or a.std() == 0 or b.std() == 0:
        return math.nan
    return float(np.corrcoef(a, b)[0, 1])


def demo_correlations(scored: ScoredJudgments) -> list[Correlation]:
    """Per demonstration (and learner condition): mean correct vs mean predicted P(correct), Pearson r."""
    out = []
    for q in ("feature", "reward"):
        idx_q = [i for i, j in enumerate(scored.judgments) if j.question == q]
        if not idx_q:
            continue
        for lc in ["all", *_order({scored.learner[i] for i in idx_q})]:
            by_demo: dict[str, list[int]] = defaultdict(list)
            for i in idx_q:
                if lc == "all" or scored.learner[i] == lc:
                    by_demo[scored.judgments[i].demo].append(i)
            human = np.array([scored.correct[v].mean() for v in by_demo.values()])
            r = {m: _pearson(human, np.array([scored.p_correct[m][v].mean() for v in by_demo.values()]))
                 for m in MODELS}
            out.append(Correlation(q, lc, len(by_demo), r))
    return out


@dataclass(frozen=True)
class Fit:
    """Log-likelihood of a group's judgments under one model.

    Fields: question, learner (condition or "all"), model, graded (confidence as a soft label),
    n_judgments, lapse (fitted or given), log_likelihood (natural log), chance (the log-likelihood of
    answering at random, the same scale).
    """

    question: str
    learner: str
    model: str
    graded: bool
    n_judgments: int
    lapse: float
    log_likelihood: float
    chance: float


def answer_weights(n_options: np.ndarray, n_columns: int, graded: np.ndarray | None) -> np.ndarray:
    """float[n_judgments, n_columns]: how much each possible answer (the learner's first) counts.

    Not graded: 1 on the learner's answer. Graded: y on it and (1 - y) / (n - 1) on each other answer.
    """
    n = len(n_options)
    w = np.zeros((n, n_columns))
    y = np.ones(n) if graded is None else np.asarray(graded, dtype=float)
    w[:, 0] = y
    cols = np.arange(n_columns)[None, :]
    others = (cols >= 1) & (cols < n_options[:, None])
    w = np.where(others, ((1.0 - y) / np.maximum(n_options - 1, 1))[:, None], w)
    return w


def _log_likelihood_terms(
    p_options: np.ndarray, n_options: np.ndarray, weights: np.ndarray, lapse: float
) -> np.ndarray:
    """float[n_judgments]: each judgment's log-likelihood under the lapse model (module docstring)."""
    p = lapse / n_options[:, None] + (1.0 - lapse) * np.nan_to_num(p_options, nan=0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(weights > 0, weights * np.log(p), 0.0)
    return terms.sum(axis=1)


def _log_likelihood(p_options: np.ndarray, n_options: np.ndarray, weights: np.ndarray, lapse: float) -> float:
    return float(_log_likelihood_terms(p_options, n_options, weights, lapse).sum())


def fit_log_likelihood(
    p_options: np.ndarray, n_options: np.ndarray, weights: np.ndarray, lapse: float | None = None
) -> tuple[float, float]:
    """(log-likelihood, lapse) of the answers (module docstring); the lapse is fitted in [0, 1] when None.

    p_options: float[n_judgments, n_columns], the model's probability of each answer (learner's first);
    weights: float[n_judgments, n_columns] from `answer_weights`. The log-likelihood is concave in the lapse.
    """
    if lapse is not None:
        return _log_likelihood(p_options, n_options, weights, lapse), lapse
    def ll(e: float) -> float:
        return _log_likelihood(p_options, n_options, weights, e)

    low, high = 0.0, 1.0  # golden-section search: the log-likelihood is concave in the lapse
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = high - ratio * (high - low), low + ratio * (high - low)
    fa, fb = ll(a), ll(b)
    while high - low > 1e-7:
        if fa >= fb:
            high, b, fb = b, a, fa
            a = high - ratio * (high - low)
            fa = ll(a)
        else:
            low, a, fa = a, b, fb
            b = low + ratio * (high - low)
            fb = ll(b)
    middle = (low + high) / 2.0
    candidates = [(ll(e), e) for e in (middle, 0.0, 1.0)]
    ll, eps = max(candidates, key=lambda t: (t[0], -t[1]))
    return ll, eps


def log_likelihoods(scored: ScoredJudgments, *, graded: bool = False, lapse: float | None = None) -> list[Fit]:
    """Per question kind and learner condition (and "all"), each model's log-likelihood of the answers."""
    out = []
    for q in ("feature", "reward"):
        idx_q = np.array([i for i, j in enumerate(scored.judgments) if j.question == q], dtype=np.int64)
        if len(idx_q) == 0:
            continue
        for lc in ["all", *_order({scored.learner[i] for i in idx_q})]:
            idx = idx_q if lc == "all" else idx_q[[scored.learner[i] == lc for i in idx_q]]
            opts = scored.n_options[idx]
            n_columns = scored.p_options[MODELS[0]].shape[1]
            weights = answer_weights(opts, n_columns, scored.graded[idx] if graded else None)
            chance = _log_likelihood(np.zeros((len(idx), n_columns)), opts, weights, 1.0)
            for m in MODELS:
                ll, eps = fit_log_likelihood(scored.p_options[m][idx], opts, weights, lapse)
                out.append(Fit(q, lc, m, graded, len(idx), eps, ll, chance))
    return out


@dataclass(frozen=True)
class Comparison:
    """The best model of a group against the runner-up: the log-likelihood difference (each model at its
    fitted lapse) and its standard error over learners (sqrt(n) x SD of the per-learner differences)."""

    question: str
    learner: str
    graded: bool
    best: str
    other: str
    difference: float
    se: float
    n_learners: int


def compare_models(scored: ScoredJudgments, fits: Sequence[Fit]) -> list[Comparison]:
    """Per (question, learner condition, graded) group of `fits`: best vs runner-up, with an SE over learners."""
    out = []
    groups = list(dict.fromkeys((f.question, f.learner, f.graded) for f in fits))
    n_columns = scored.p_options[MODELS[0]].shape[1]
    for q, lc, graded in groups:
        ranked = sorted((f for f in fits if (f.question, f.learner, f.graded) == (q, lc, graded)),
                        key=lambda f: -f.log_likelihood)
        if len(ranked) < 2:
            continue
        idx = np.array([i for i, j in enumerate(scored.judgments)
                        if j.question == q and (lc == "all" or scored.learner[i] == lc)], dtype=np.int64)
        opts = scored.n_options[idx]
        weights = answer_weights(opts, n_columns, scored.graded[idx] if graded else None)
        diff = (_log_likelihood_terms(scored.p_options[ranked[0].model][idx], opts, weights, ranked[0].lapse)
                - _log_likelihood_terms(scored.p_options[ranked[1].model][idx], opts, weights, ranked[1].lapse))
        learners = np.array([scored.judgments[i].participant for i in idx])
        _, which = np.unique(learners, return_inverse=True)
        per_learner = np.bincount(which, weights=diff)
        n = len(per_learner)
        se = float(per_learner.std(ddof=1) * math.sqrt(n)) if n > 1 else math.nan
        out.append(Comparison(q, lc, graded, ranked[0].model, ranked[1].model,
                              ranked[0].log_likelihood - ranked[1].log_likelihood, se, n))
    return out


def best_models(fits: Sequence[Fit]) -> dict[tuple[str, str, bool], str]:
    """(question, learner condition, graded) -> the model with the highest log-likelihood."""
    best: dict[tuple[str, str, bool], Fit] = {}
    for f in fits:
        key = (f.question, f.learner, f.graded)
        if key not in best or f.log_likelihood > best[key].log_likelihood:
            best[key] = f
    return {k: f.model for k, f in best.items()}
