"""`pedirl learners DEMONSTRATIONS JUDGMENTS`: do the literal or the pragmatic observer predict learners?

Reads a demonstrations file and a learner-judgments file (docs/judgments.md), scores every judgment under
both observer models (pedirl_ros/analysis/learners.py) and prints: the demonstrator x learner condition
table of human accuracy beside each model's predicted accuracy (SE over learners), the per-demonstration
correlation, the log-likelihood of the judgments under each model (lapse fitted; --graded also with the
confidence as a soft label), and which model fits each learner condition. --figure draws the table.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.cli.options import add_model_arguments, model_params
from pedirl_ros.core.errors import JudgmentError
from pedirl_ros.core.textfile import check_figure_target, check_output_target


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("demonstrations", help="demonstrations file (.jsonl or .csv, docs/demonstrations.md)")
    parser.add_argument("judgments", help="learner-judgments file (.jsonl, docs/judgments.md)")
    add_model_arguments(parser, l_max=11, world=False, seed=False)
    parser.add_argument("--graded", action="store_true",
                        help="also the log-likelihood with the confidence as a graded judgment (a soft label)")
    parser.add_argument("--lapse", type=float, default=None,
                        help="fixed lapse rate in [0, 1] of the learner model (default: fitted per model and group)")
    parser.add_argument("--figure", default=None, metavar="PNG", help="write the 2 x 2 figure (PNG)")
    parser.add_argument("--data-label", default=None, metavar="TEXT",
                        help="what the data is, for the figure's caption (default: the two file names)")
    parser.add_argument("--csv", default=None, metavar="OUT", help="write the per-judgment predictions (CSV)")
    parser.add_argument("--posteriors", default=None, metavar="OUT",
                        help="write each model's posterior over the hypotheses per demonstration seen (CSV)")
    parser.add_argument("--json", default=None, metavar="OUT", help="write the summary (JSON)")
    parser.add_argument("--allow-incomplete", action="store_true",
                        help="accept demonstrations that do not end in an absorbing cell")


def _f(x: float, digits: int = 3) -> str:
    return "nan" if x is None or math.isnan(x) else f"{x:.{digits}f}"


def _ms(mean_se: tuple[float, float]) -> str:
    return f"{_f(mean_se[0])} ({_f(mean_se[1])})"


def _caption(args: argparse.Namespace, question: str, n_judgments: int, n_learners: int, n_demos: int, params,
             post) -> str:
    data = args.data_label or f"{Path(args.judgments).name} on {Path(args.demonstrations).name}"
    if question == "feature":
        what = "feature judgments"
        bars = ("people's proportion of correct safe/dangerous judgments and each observer model's predicted "
                "probability of a correct judgment (from its posterior, P(feature safe | demonstration))")
    else:
        what = "which-reward answers"
        bars = ("people's proportion of answers naming the demonstrator's reward and each observer model's "
                "posterior probability of that reward")
    return (f"Data: {data}: {n_judgments} {what} by {n_learners} learners of {n_demos} demonstrations. Bars: "
            f"{bars}, averaged per learner, then over learners; error bars 1 SE over learners. Models: lambda "
            f"{params.temperature:g} (temperature), alpha {params.alpha:g}, l_max {params.l_max}, p_min "
            f"{params.p_min:g}; the pragmatic observer falls back to the literal posterior on "
            f"{int(post.off_tree.sum())} demonstrations outside its trajectory set.")


def _json_safe(value: object) -> object:
    """The summary with nan (an undefined SE or correlation) as null, so that it is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def _write_csv(path: str, scored, post) -> None:
    from pedirl_ros.analysis.learners import MODELS

    header = ["participant", "demo", "condition", "demonstrator_condition", "question", "feature", "judgment",
              "confidence", "correct", *[f"p_safe_{m}" for m in MODELS], *[f"p_correct_{m}" for m in MODELS],
              *[f"p_answer_{m}" for m in MODELS], "pragmatic_fallback"]
    try:
        with open(path, "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            for i, j in enumerate(scored.judgments):
                writer.writerow([j.participant, j.demo, j.condition, scored.teacher[i], j.question, j.feature or "",
                                 j.judgment, "" if j.confidence is None else f"{j.confidence:g}",
                                 int(scored.correct[i]),
                                 *["" if math.isnan(scored.p_safe[m][i]) else f"{scored.p_safe[m][i]:.6f}"
                                   for m in MODELS],
                                 *[f"{scored.p_correct[m][i]:.6f}" for m in MODELS],
                                 *[f"{scored.p_answer[m][i]:.6f}" for m in MODELS], int(scored.off_tree[i])])
    except OSError as exc:
        raise JudgmentError(f"{path}: cannot write: {exc.strerror}") from None


def _write_posteriors(path: str, post, demos) -> None:
    from pedirl_ros.analysis.learners import MODELS

    by_id = {d.demo: d for d in demos}
    hypotheses = post.hypotheses[0] if post.hypotheses else ()
    header = ["demo", "world", "hypothesis", "condition", "steps", "pragmatic_fallback",
              *[f"{m}_{h}" for m in MODELS for h in hypotheses]]
    try:
        with open(path, "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            for k, demo_id in enumerate(post.demos):
                d = by_id[demo_id]
                reason = ("longer_than_l_max" if post.longer_than_l_max[k] else "below_p_min") if post.off_tree[k] \
                    else ""
                writer.writerow([d.demo, d.world, d.hypothesis, d.condition, d.n_steps, reason,
                                 *[f"{post.posterior[m][k, i]:.6g}" for m in MODELS for i in range(len(hypotheses))]])
    except OSError as exc:
        raise JudgmentError(f"{path}: cannot write: {exc.strerror}") from None


def _fits_table(fits: Sequence, models: Sequence[str]) -> str:
    rows = []
    keys = list(dict.fromkeys((f.question, f.learner, f.graded) for f in fits))
    for key in keys:
        group = {f.model: f for f in fits if (f.question, f.learner, f.graded) == key}
        first = group[models[0]]
        best = max(models, key=lambda m: group[m].log_likelihood)
        rows.append([key[0], "all learners" if key[1] == "all" else f"told {key[1]}",
                     "graded" if key[2] else "answer", first.n_judgments, _f(first.chance, 1),
                     *[f"{_f(group[m].log_likelihood, 1)} ({_f(group[m].lapse, 2)})" for m in models], best])
    return format_table(["question", "learners", "scored as", "judgments", "chance LL",
                         *[f"{m} LL (lapse)" for m in models], "best"], rows)


def run(args: argparse.Namespace) -> int:
    from pedirl_ros.analysis import learners as analysis
    from pedirl_ros.core.demonstrations import WorldCache, read_demonstrations
    from pedirl_ros.core.judgments import read_judgments

    if args.lapse is not None and not (math.isfinite(args.lapse) and 0.0 <= args.lapse <= 1.0):
        raise JudgmentError(f"--lapse: expected a number in [0, 1], got {args.lapse!r}")
    if args.figure:
        check_figure_target(args.figure)  # before the work: a bad target fails at once
    for target in (args.csv, args.posteriors, args.json):
        if target:
            check_output_target(target)
    params = model_params(args)
    started = time.perf_counter()
    worlds = WorldCache()
    demos = read_demonstrations(args.demonstrations, worlds=worlds, allow_incomplete=args.allow_incomplete)
    notes: list[str] = []
    judgments = read_judgments(args.judgments, demos, worlds=worlds, on_torn_tail=notes.append)
    post, scored = analysis.score_judgments(demos, judgments, params, worlds)
    cells = analysis.accuracy_table(scored)
    correlations = analysis.demo_correlations(scored)
    fits = analysis.log_likelihoods(scored, lapse=args.lapse)
    if args.graded:
        fits += analysis.log_likelihoods(scored, graded=True, lapse=args.lapse)
    elapsed = time.perf_counter() - started
    models = analysis.MODELS

    for note in notes:
        print(f"note: {note}")
    learners = {j.participant for j in judgments}
    kinds = {q: sum(j.question == q for j in judgments) for q in ("feature", "reward")}
    n_off = int(post.off_tree.sum())
    n_long = int(post.longer_than_l_max.sum())
    print(f"{len(judgments)} judgments ({', '.join(f'{q} {n}' for q, n in kinds.items() if n)}) by {len(learners)} "
          f"learners of {len(post.demos)} demonstrations, from {args.judgments} and {args.demonstrations}")
    print(f"models: lambda {params.temperature:g} (a temperature), alpha {params.alpha:g}, l_max {params.l_max}, "
          f"p_min {params.p_min:g}; read and scored in {elapsed:.2f} s")
    print(f"pragmatic observer: {n_off} of {len(post.demos)} demonstrations outside its trajectory set "
          f"({n_long} longer than l_max {params.l_max}, {n_off - n_long} through a step below p_min): the literal "
          f"posterior used for them ({int(scored.off_tree.sum())} judgments)")
    for q in ("feature", "reward"):
        rows = [[c.teacher, c.learner, c.n_learners, c.n_judgments, _ms(c.human), *[_ms(c.model[m]) for m in models]]
                for c in cells if c.question == q]
        if not rows:
            continue
        what = "safe/dangerous judgments" if q == "feature" else "which reward was shown"
        print(f"\nAccuracy, {what}: mean over learners (SE); models: predicted P(correct)")
        print(format_table(["demonstrator", "learner told", "learners", "judgments", "people",
                            *models], rows))
    print("\nPer-demonstration correlation (Pearson r) of people's accuracy with each model's prediction")
    print(format_table(["question", "learners", "demonstrations", *models],
                       [[c.question, "all" if c.learner == "all" else f"told {c.learner}", c.n_demos,
                         *[_f(c.r[m]) for m in models]] for c in correlations]))
    print("\nLog-likelihood of the judgments (natural log; learner answers by the model's posterior, with a "
          "lapse rate " + ("fitted per model and group" if args.lapse is None else f"of {args.lapse:g}") + ")")
    print(_fits_table(fits, models))
    best = analysis.best_models(fits)
    comparisons = analysis.compare_models(scored, fits)
    print()
    for c in comparisons:
        if c.learner == "all" or c.graded:
            continue
        print(f"learners told {c.learner!r} ({c.question} questions): the {c.best} observer fits best "
              f"(log-likelihood higher by {c.difference:.1f} than the {c.other}, SE {_f(c.se, 1)} over "
              f"{c.n_learners} learners)")
    if args.figure:
        from pedirl_ros.plotting.learners import learners_figure

        question = "feature" if kinds["feature"] else "reward"
        drawn = [c for c in cells if c.question == question]
        n_learners = len({j.participant for j in judgments if j.question == question})
        caption = _caption(args, question, kinds[question], n_learners, len(post.demos), params, post)
        n_options = 2 if question == "feature" else int(scored.n_options.max())
        try:
            learners_figure(drawn, models, Path(args.figure), caption=caption, chance=1.0 / n_options)
        except OSError as exc:
            raise JudgmentError(f"{args.figure}: cannot write: {exc.strerror}") from None
        print(f"\nwrote {args.figure}" + (" (feature questions; the reward questions are in the tables)"
                                         if kinds["feature"] and kinds["reward"] else ""))
    if args.csv:
        _write_csv(args.csv, scored, post)
        print(f"wrote per-judgment predictions to {args.csv}")
    if args.posteriors:
        _write_posteriors(args.posteriors, post, demos)
        print(f"wrote per-demonstration posteriors to {args.posteriors}")
    if args.json:
        summary = {
            "judgments": args.judgments, "demonstrations": args.demonstrations,
            "params": {"lambda": params.temperature, "alpha": params.alpha, "l_max": params.l_max,
                       "p_min": params.p_min, "discount": params.discount, "include_cutoff": params.include_cutoff},
            "n_judgments": len(judgments), "n_learners": len(learners), "n_demonstrations": len(post.demos),
            "pragmatic_fallback": {"demonstrations": n_off, "longer_than_l_max": n_long,
                                   "judgments": int(scored.off_tree.sum())},
            "cells": [asdict(c) for c in cells], "correlations": [asdict(c) for c in correlations],
            "fits": [asdict(f) for f in fits],
            "best": [{"question": q, "learner": lc, "graded": g, "model": m} for (q, lc, g), m in best.items()],
            "comparisons": [asdict(c) for c in comparisons],
        }
        try:
            text = json.dumps(_json_safe(summary), indent=1, allow_nan=False)
            Path(args.json).write_text(text + "\n", encoding="utf-8")
        except OSError as exc:
            raise JudgmentError(f"{args.json}: cannot write: {exc.strerror}") from None
        print(f"wrote {args.json}")
    return 0
