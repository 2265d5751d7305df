"""`pedirl reproduce exp1|exp2|all --output DIR`: the paper's Figures 1 and 2 (and their tables) from the model.

The experiments are pedirl_ros/analysis/reproduce.py (its docstring says what each computes and with which
settings); this module parses, runs them, draws the figures and writes and prints the tables.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

from pedirl_ros.analysis.tables import format_table, markdown_table
from pedirl_ros.cli.options import seed_arg


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("experiment", choices=("exp1", "exp2", "all"), help="which experiment to reproduce")
    parser.add_argument("--output", "-o", default="reproduce", help="output folder (default ./reproduce)")
    parser.add_argument("--seed", type=seed_arg, default=0, help="seed for sampling and path jitter (default 0)")
    parser.add_argument("--exp1-world", default="exp1", help="world for Figure 1 (default exp1)")
    parser.add_argument("--exp2-world", default="exp2", help="world for Figure 2 (default exp2)")
    parser.add_argument("--demonstrations", default=None, metavar="FILE",
                        help="human demonstrations of exp2 (e.g. from `pedirl import comdem`): Figure 2b gets human "
                             "bars, MLIRL on each demonstration alone, per condition")


def _write_tables(out: Path, tables: dict[str, tuple[list[str], list[list]]]) -> None:
    from pedirl_ros.core.textfile import atomic_output, write_text_atomic
    for name, (header, rows) in tables.items():
        with atomic_output(out / f"{name}.csv", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            writer.writerows(rows)
        write_text_atomic(out / f"{name}.md", markdown_table(header, rows) + "\n")
        print(f"\n{name}")
        print(format_table(header, rows))


def run(args: argparse.Namespace) -> int:
    from pedirl_ros.analysis.reproduce import exp1_tables, exp2_tables, read_human, run_exp1_readings, run_exp2
    from pedirl_ros.core.errors import ModelError
    from pedirl_ros.core.textfile import ensure_folder
    from pedirl_ros.core.world import load_world
    # the inputs are checked before the output folder is made: a bad world or file leaves nothing behind
    if args.experiment in ("exp1", "all"):
        load_world(args.exp1_world)
    if args.experiment in ("exp2", "all"):
        load_world(args.exp2_world)
    if args.demonstrations is not None:
        if args.experiment == "exp1":
            raise ModelError("--demonstrations: human demonstrations are for Figure 2b; give exp2 or all")
        read_human(load_world(args.exp2_world), args.demonstrations)
    out = ensure_folder(args.output)
    from pedirl_ros.plotting import figures  # lazily: matplotlib only when drawing

    if args.experiment in ("exp1", "all"):
        t0 = time.perf_counter()
        r1 = run_exp1_readings(args.exp1_world, seed=args.seed)
        png = figures.figure1(r1, out / "figure1.png", seed=args.seed)
        _write_tables(out, exp1_tables(r1))
        for res in r1:
            e = res.effect
            if e is not None:
                verdict = "prefers up-then-right, as the paper says" if e.ratio_showing > 1 else \
                    "does NOT prefer up-then-right"
                print(f"goal reading {res.reading!r}: showing P({e.up_then_right})/P({e.right_then_up}) = "
                      f"{e.ratio_showing:.4f} ({verdict}); doing {e.ratio_doing:.4f}; showing/doing "
                      f"{e.ratio_of_ratios:.3f}")
        print(f"\nwrote {png} ({time.perf_counter() - t0:.1f} s)")
    if args.experiment in ("exp2", "all"):
        r2 = run_exp2(args.exp2_world, seed=args.seed, demonstrations=args.demonstrations)
        png = figures.figure2(r2, out / "figure2.png", seed=args.seed)
        _write_tables(out, exp2_tables(r2))
        (d_m, d_se, _), (s_m, s_se, _) = r2.summary("doing"), r2.summary("showing")
        verdict = "showing < doing, as in the paper" if s_m < d_m else "NOT the paper's ordering"
        print(f"\nFigure 2b (model): mean distance doing {d_m:.3f} (SE {d_se:.3f}), showing {s_m:.3f} "
              f"(SE {s_se:.3f}): {verdict}")
        if r2.human is not None and {"do", "show"} <= set(r2.human.distances):
            (hd, hd_se, nd), (hs, hs_se, ns) = r2.human.summary("do"), r2.human.summary("show")
            verdict = "show < do, as in the paper" if hs < hd else "NOT the paper's ordering"
            print(f"Figure 2b (human, {nd} + {ns} demonstrations): mean distance do {hd:.3f} (SE {hd_se:.3f}), "
                  f"show {hs:.3f} (SE {hs_se:.3f}): {verdict}")
        for note in r2.notes:
            print(f"note: {note}", file=sys.stderr)
        print(f"wrote {png} ({r2.seconds:.1f} s)")
    return 0
