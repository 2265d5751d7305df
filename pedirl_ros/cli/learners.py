"""`pedirl learners DEMONSTRATIONS JUDGMENTS`: do the literal or the pragmatic observer predict learners?

Reads a demonstrations file and a learner-judgments file (docs/judgments.md), scores every judgment under
both observer models (pedirl_ros/analysis/learners_report.py, one call) and prints: the demonstrator x learner condition
table of human accuracy beside each model's predicted accuracy (SE over learners), the per-demonstration
correlation, the log-likelihood of the judgments under each model (lapse fitted; --graded also with the
confidence as a soft label), and which model fits each learner condition. --figure draws the table.
"""

from __future__ import annotations

import argparse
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


def run(args: argparse.Namespace) -> int:
    from pedirl_ros.analysis import learners_report as learners
    from pedirl_ros.analysis.learners import MODELS

    if args.figure:
        check_figure_target(args.figure)  # before the work: a bad target fails at once
    for target in (args.csv, args.posteriors, args.json):
        if target:
            check_output_target(target)
    params = model_params(args)
    report = learners.compare_learners(args.demonstrations, args.judgments, params, graded=args.graded,
                                       lapse=args.lapse, allow_incomplete=args.allow_incomplete)
    for note in report.notes:
        print(f"note: {note}")
    kinds, n_demos, n_off, n_long = report.kinds, len(report.post.demos), report.n_off_tree, report.n_longer
    print(f"{len(report.judgments)} judgments ({', '.join(f'{q} {n}' for q, n in kinds.items() if n)}) by "
          f"{report.n_learners} learners of {n_demos} demonstrations, from {args.judgments} and {args.demonstrations}")
    print(f"models: lambda {params.temperature:g} (a temperature), alpha {params.alpha:g}, l_max {params.l_max}, "
          f"p_min {params.p_min:g}; read and scored in {report.elapsed_s:.2f} s")
    print(f"pragmatic observer: {n_off} of {n_demos} demonstrations outside its trajectory set "
          f"({n_long} longer than l_max {params.l_max}, {n_off - n_long} through a step below p_min): the literal "
          f"posterior used for them ({int(report.scored.off_tree.sum())} judgments)")
    for q in learners.QUESTIONS:
        rows = report.accuracy_rows(q)
        if rows:
            what = "safe/dangerous judgments" if q == "feature" else "which reward was shown"
            print(f"\nAccuracy, {what}: mean over learners (SE); models: predicted P(correct)")
            print(format_table(["demonstrator", "learner told", "learners", "judgments", "people", *MODELS], rows))
    print("\nPer-demonstration correlation (Pearson r) of people's accuracy with each model's prediction")
    print(format_table(["question", "learners", "demonstrations", *MODELS], report.correlation_rows()))
    print("\nLog-likelihood of the judgments (natural log; learner answers by the model's posterior, with a "
          "lapse rate " + ("fitted per model and group" if args.lapse is None else f"of {args.lapse:g}") + ")")
    print(format_table(*report.fit_table()))
    print()
    for c in report.comparisons:
        if c.learner != "all" and not c.graded:
            print(f"learners told {c.learner!r} ({c.question} questions): the {c.best} observer fits best "
                  f"(log-likelihood higher by {c.difference:.1f} than the {c.other}, SE "
                  f"{c.se:.1f} over {c.n_learners} learners)")
    if args.figure:
        from pedirl_ros.plotting.learners import learners_figure

        question = report.figure_question()
        n_options = 2 if question == "feature" else int(report.scored.n_options.max())
        try:
            learners_figure([c for c in report.cells if c.question == question], MODELS, Path(args.figure),
                            caption=report.caption(question, args.data_label), chance=1.0 / n_options)
        except OSError as exc:
            raise JudgmentError(f"{args.figure}: cannot write: {exc.strerror}") from None
        print(f"\nwrote {args.figure}" + (" (feature questions; the reward questions are in the tables)"
                                         if kinds["feature"] and kinds["reward"] else ""))
    for target, write, what in ((args.csv, learners.write_predictions, "per-judgment predictions to "),
                                (args.posteriors, learners.write_posteriors, "per-demonstration posteriors to "),
                                (args.json, learners.write_summary, "")):
        if target:
            write(target, report)
            print(f"wrote {what}{target}")
    return 0
