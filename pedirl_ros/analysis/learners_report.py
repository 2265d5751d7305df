"""`pedirl learners` as one library call: read a demonstrations file and a learner-judgments file, score every
judgment under both observer models (analysis.learners) and return the report: its tables as rows, the
figure's caption, and the writers of its files (per-judgment predictions, per-demonstration posteriors, the
JSON summary). No printing, no matplotlib: the command line prints and draws.
"""

from __future__ import annotations

import csv
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from pedirl_ros.analysis import learners as scoring
from pedirl_ros.analysis.learners import MODELS, Cell, Comparison, Correlation, DemoPosteriors, Fit, ScoredJudgments
from pedirl_ros.core.demonstrations import Demonstration, WorldCache, read_demonstrations
from pedirl_ros.core.errors import JudgmentError
from pedirl_ros.core.judgments import Judgment, read_judgments
from pedirl_ros.core.model import ModelParams

QUESTIONS = ("feature", "reward")


def _f(x: float | None, digits: int = 3) -> str:
    return "nan" if x is None or math.isnan(x) else f"{x:.{digits}f}"


def _ms(mean_se: tuple[float, float]) -> str:
    return f"{_f(mean_se[0])} ({_f(mean_se[1])})"


def _json_safe(value: object) -> object:
    """The summary with nan (an undefined SE or correlation) as null, so that it is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


@dataclass(frozen=True)
class LearnersReport:
    """What `pedirl learners` found: the inputs, each model's posteriors and predictions, and the summaries.

    Fields: demonstrations_path, judgments_path (as given); params; lapse (given, or None: fitted); demos;
    judgments; notes (what reading the judgments noticed, e.g. a torn last line); post, scored
    (analysis.learners.score_judgments); cells (the accuracy table), correlations, fits (the answers'
    log-likelihoods, graded ones after the others when asked for), comparisons; elapsed_s (reading and scoring).
    """

    demonstrations_path: str
    judgments_path: str
    params: ModelParams
    lapse: float | None
    demos: tuple[Demonstration, ...]
    judgments: tuple[Judgment, ...]
    notes: tuple[str, ...]
    post: DemoPosteriors
    scored: ScoredJudgments
    cells: tuple[Cell, ...]
    correlations: tuple[Correlation, ...]
    fits: tuple[Fit, ...]
    comparisons: tuple[Comparison, ...]
    elapsed_s: float

    @property
    def n_learners(self) -> int:
        return len({j.participant for j in self.judgments})

    @property
    def kinds(self) -> dict[str, int]:
        """Question kind -> number of judgments."""
        return {q: sum(j.question == q for j in self.judgments) for q in QUESTIONS}

    @property
    def n_off_tree(self) -> int:
        """Demonstrations outside the pragmatic observer's trajectory set."""
        return int(self.post.off_tree.sum())

    @property
    def n_longer(self) -> int:
        """Of those, the ones longer than l_max."""
        return int(self.post.longer_than_l_max.sum())

    def accuracy_rows(self, question: str) -> list[list[object]]:
        """Rows of the accuracy table for one question kind: demonstrator, learner told, learners, judgments,
        people's mean (SE), then each model's."""
        return [[c.teacher, c.learner, c.n_learners, c.n_judgments, _ms(c.human), *[_ms(c.model[m]) for m in MODELS]]
                for c in self.cells if c.question == question]

    def correlation_rows(self) -> list[list[object]]:
        """Rows of the per-demonstration correlation table: question, learners, demonstrations, r per model."""
        return [[c.question, "all" if c.learner == "all" else f"told {c.learner}", c.n_demos,
                 *[_f(c.r[m]) for m in MODELS]] for c in self.correlations]

    def fit_table(self) -> tuple[list[str], list[list[object]]]:
        """(header, rows) of the log-likelihood table: per group each model's log-likelihood (lapse), the best."""
        rows = []
        for key in dict.fromkeys((f.question, f.learner, f.graded) for f in self.fits):
            group = {f.model: f for f in self.fits if (f.question, f.learner, f.graded) == key}
            first = group[MODELS[0]]
            best = max(MODELS, key=lambda m: group[m].log_likelihood)
            rows.append([key[0], "all learners" if key[1] == "all" else f"told {key[1]}",
                         "graded" if key[2] else "answer", first.n_judgments, _f(first.chance, 1),
                         *[f"{_f(group[m].log_likelihood, 1)} ({_f(group[m].lapse, 2)})" for m in MODELS], best])
        return (["question", "learners", "scored as", "judgments", "chance LL", *[f"{m} LL (lapse)" for m in MODELS],
                 "best"], rows)

    def figure_question(self) -> str:
        """The question kind the figure draws: feature judgments when there are any."""
        return "feature" if self.kinds["feature"] else "reward"

    def caption(self, question: str, data_label: str | None = None) -> str:
        """The figure's caption: the data (`data_label`, default the two file names), the bars, the models."""
        data = data_label or f"{Path(self.judgments_path).name} on {Path(self.demonstrations_path).name}"
        n_learners = len({j.participant for j in self.judgments if j.question == question})
        if question == "feature":
            what = "feature judgments"
            bars = ("people's proportion of correct safe/dangerous judgments and each observer model's predicted "
                    "probability of a correct judgment (from its posterior, P(feature safe | demonstration))")
        else:
            what = "which-reward answers"
            bars = ("people's proportion of answers naming the demonstrator's reward and each observer model's "
                    "posterior probability of that reward")
        p = self.params
        return (f"Data: {data}: {self.kinds[question]} {what} by {n_learners} learners of {len(self.post.demos)} "
                f"demonstrations. Bars: {bars}, averaged per learner, then over learners; error bars 1 SE over "
                f"learners. Models: lambda {p.temperature:g} (temperature), alpha {p.alpha:g}, l_max {p.l_max}, "
                f"p_min {p.p_min:g}; the pragmatic observer falls back to the literal posterior on "
                f"{self.n_off_tree} demonstrations outside its trajectory set.")

    def summary(self) -> dict[str, object]:
        """The JSON summary (nan as None)."""
        p = self.params
        best = scoring.best_models(self.fits)
        return _json_safe({
            "judgments": self.judgments_path, "demonstrations": self.demonstrations_path,
            "params": {"lambda": p.temperature, "alpha": p.alpha, "l_max": p.l_max, "p_min": p.p_min,
                       "discount": p.discount, "include_cutoff": p.include_cutoff},
            "n_judgments": len(self.judgments), "n_learners": self.n_learners, "n_demonstrations": len(self.post.demos),
            "pragmatic_fallback": {"demonstrations": self.n_off_tree, "longer_than_l_max": self.n_longer,
                                   "judgments": int(self.scored.off_tree.sum())},
            "cells": [asdict(c) for c in self.cells], "correlations": [asdict(c) for c in self.correlations],
            "fits": [asdict(f) for f in self.fits],
            "best": [{"question": q, "learner": lc, "graded": g, "model": m} for (q, lc, g), m in best.items()],
            "comparisons": [asdict(c) for c in self.comparisons],
        })


def compare_learners(demonstrations: str, judgments: str, params: ModelParams, *, graded: bool = False,
                     lapse: float | None = None, allow_incomplete: bool = False) -> LearnersReport:
    """Read both files, score every judgment under each observer model and summarise (module docstring).

    lapse: a fixed lapse rate in [0, 1], or None to fit one per model and group; graded: also score the
    confidence as a soft label. JudgmentError / DemonstrationError (one line) on bad input."""
    if lapse is not None and not (math.isfinite(lapse) and 0.0 <= lapse <= 1.0):
        raise JudgmentError(f"--lapse: expected a number in [0, 1], got {lapse!r}")
    started = time.perf_counter()
    worlds = WorldCache()
    demos = read_demonstrations(demonstrations, worlds=worlds, allow_incomplete=allow_incomplete)
    notes: list[str] = []
    judged = read_judgments(judgments, demos, worlds=worlds, on_torn_tail=notes.append)
    post, scored = scoring.score_judgments(demos, judged, params, worlds)
    fits = scoring.log_likelihoods(scored, lapse=lapse)
    if graded:
        fits += scoring.log_likelihoods(scored, graded=True, lapse=lapse)
    return LearnersReport(
        demonstrations_path=str(demonstrations), judgments_path=str(judgments), params=params, lapse=lapse,
        demos=tuple(demos), judgments=tuple(judged), notes=tuple(notes), post=post, scored=scored,
        cells=tuple(scoring.accuracy_table(scored)), correlations=tuple(scoring.demo_correlations(scored)),
        fits=tuple(fits), comparisons=tuple(scoring.compare_models(scored, fits)),
        elapsed_s=time.perf_counter() - started,
    )


def _write_rows(path: str, header: list[str], rows) -> None:
    try:
        with open(path, "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            writer.writerows(rows)
    except OSError as exc:
        raise JudgmentError(f"{path}: cannot write: {exc.strerror}") from None


def write_predictions(path: str, report: LearnersReport) -> None:
    """The per-judgment predictions (CSV): each judgment with each model's P(safe), P(correct), P(answer)."""
    scored = report.scored
    header = ["participant", "demo", "condition", "demonstrator_condition", "question", "feature", "judgment",
              "confidence", "correct", *[f"p_safe_{m}" for m in MODELS], *[f"p_correct_{m}" for m in MODELS],
              *[f"p_answer_{m}" for m in MODELS], "pragmatic_fallback"]
    _write_rows(path, header, (
        [j.participant, j.demo, j.condition, scored.teacher[i], j.question, j.feature or "", j.judgment,
         "" if j.confidence is None else f"{j.confidence:g}", int(scored.correct[i]),
         *["" if math.isnan(scored.p_safe[m][i]) else f"{scored.p_safe[m][i]:.6f}" for m in MODELS],
         *[f"{scored.p_correct[m][i]:.6f}" for m in MODELS], *[f"{scored.p_answer[m][i]:.6f}" for m in MODELS],
         int(scored.off_tree[i])]
        for i, j in enumerate(scored.judgments)))


def write_posteriors(path: str, report: LearnersReport) -> None:
    """Each model's posterior over the hypotheses per demonstration seen (CSV), with why it fell back."""
    post = report.post
    by_id = {d.demo: d for d in report.demos}
    hypotheses = post.hypotheses[0] if post.hypotheses else ()
    header = ["demo", "world", "hypothesis", "condition", "steps", "pragmatic_fallback",
              *[f"{m}_{h}" for m in MODELS for h in hypotheses]]

    def row(k: int, d: Demonstration) -> list[object]:
        reason = ("longer_than_l_max" if post.longer_than_l_max[k] else "below_p_min") if post.off_tree[k] else ""
        return [d.demo, d.world, d.hypothesis, d.condition, d.n_steps, reason,
                *[f"{post.posterior[m][k, i]:.6g}" for m in MODELS for i in range(len(hypotheses))]]

    _write_rows(path, header, (row(k, by_id[demo_id]) for k, demo_id in enumerate(post.demos)))


def write_summary(path: str, report: LearnersReport) -> None:
    """The JSON summary (`LearnersReport.summary`), strict JSON."""
    try:
        Path(path).write_text(json.dumps(report.summary(), indent=1, allow_nan=False) + "\n", encoding="utf-8")
    except OSError as exc:
        raise JudgmentError(f"{path}: cannot write: {exc.strerror}") from None
