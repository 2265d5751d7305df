"""`pedirl analyze RUN.mcap [MORE.mcap ...] --output DIR`: what recorded runs say, without ROS.

Per episode: the offline observer (recorded parameters or --lambda / --prior / --observer) against the
recorded beliefs, legibility measures and the behavioural measures; a table (CSV and markdown) with
one row per episode, a summary with the conditions side by side, and a PNG per episode. The analysis
itself is pedirl_ros/analysis/analyze.py; this module parses, calls it and prints.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.cli.progress import Progress
from pedirl_ros.core.params import OBSERVER_MODELS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bags", nargs="+", metavar="RUN.mcap", help="recordings to analyse")
    parser.add_argument("--output", "-o", required=True, metavar="DIR", help="folder for tables and figures")
    parser.add_argument("--world", default=None,
                        help="analyse in this world (shipped name or YAML path) instead of the recorded one; "
                             "episodes recorded in another world are reported and skipped")
    parser.add_argument("--lambda", dest="temperature", type=float, default=None, metavar="LAMBDA",
                        help="observer's Boltzmann temperature lambda (default: the recorded one)")
    parser.add_argument("--prior", default=None,
                        help="observer's prior: comma-separated probabilities in the world's hypothesis order, "
                             "or 'uniform' (default: the recorded one)")
    parser.add_argument("--observer", choices=OBSERVER_MODELS, default=None,
                        help="observer model re-run offline (default: the recorded one, else literal)")
    parser.add_argument("--alpha", type=float, default=None, help="teacher alpha for --observer pragmatic")
    parser.add_argument("--lmax", dest="l_max", type=int, default=None, help="l_max for --observer pragmatic")
    parser.add_argument("--pmin", dest="p_min", type=float, default=None, help="p_min for --observer pragmatic")
    parser.add_argument("--cell-size", type=float, default=None, help="metres per cell (default: recorded, else 1)")
    parser.add_argument("--threshold", type=float, default=0.8,
                        help="P(R*) level for steps_to_threshold (default 0.8)")
    parser.add_argument("--no-figures", action="store_true", help="skip the per-episode PNGs")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bar on stderr (default: when stderr is a terminal)")


def run(args: argparse.Namespace) -> int:
    from pedirl_ros.analysis.analyze import AnalyzeOptions, analyze_recordings, row_columns

    options = AnalyzeOptions(bags=args.bags, output=args.output, world=args.world, threshold=args.threshold,
                             temperature=args.temperature, prior=args.prior, observer=args.observer,
                             alpha=args.alpha, l_max=args.l_max, p_min=args.p_min, cell_size=args.cell_size)
    bar = Progress(len(args.bags), "bags", enabled=args.progress)

    def say(text: str) -> None:
        bar.clear()
        print(f"pedirl analyze: {text}", file=sys.stderr)

    plot = None
    if not args.no_figures:
        from pedirl_ros.plotting.episode import plot_episode  # matplotlib only when figures are wanted

        plot = plot_episode
    try:
        result = analyze_recordings(options, say=say, progress=bar.update, plot=plot)
    finally:
        bar.close()
    columns = row_columns(args.threshold)
    if result.rows:
        if len(result.rows) <= 40:
            keep = [columns.index(c) for c in columns if c not in ("bag", "notes", "world")]
            print(format_table([columns[i] for i in keep], [[r[i] for i in keep] for r in result.rows]))
            print()
        header, rows = result.summary.side_by_side(args.threshold)
        print(format_table(header, rows))
    else:
        print("no episodes analysed")
    out = Path(args.output)
    print(f"\nwrote {out / 'episodes.csv'}, episodes.md, summary.csv, summary.md"
          + (f" and {len(result.figures)} figures in {out / 'figures'}" if result.figures else ""))
    return 2 if result.failed_bags else 0
