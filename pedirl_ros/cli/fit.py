"""`pedirl fit FILE`: the doing and showing models' best parameters per hypothesis x condition (Section 4.2.1),
and the normalised median fits per condition (Figure 3)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.cli.progress import Progress
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.limits import LIMITS, MIB, check_l_max
from pedirl_ros.core.params import DOING_LAMBDA_RANGE, OBSERVING, FitGrid
from pedirl_ros.core.textfile import check_figure_target

_DEFAULT = FitGrid()


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None


def _join(values: tuple) -> str:
    return ",".join(f"{v:g}" for v in values)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="demonstrations file (.jsonl or .csv) of one world")
    parser.add_argument("--lambdas", type=_floats, default=_DEFAULT.temperatures,
                        help=f"temperatures lambda of the showing model (default {_join(_DEFAULT.temperatures)}); "
                             "the doing model's lambda is optimised per group in "
                             f"[{DOING_LAMBDA_RANGE[0]:g}, {DOING_LAMBDA_RANGE[1]:g}]")
    parser.add_argument("--lmaxes", type=_ints, default=_DEFAULT.l_maxes,
                        help=f"showing l_max values (default {_join(_DEFAULT.l_maxes)})")
    parser.add_argument("--pmins", type=_floats, default=_DEFAULT.p_mins,
                        help=f"showing p_min values (default {_join(_DEFAULT.p_mins)})")
    parser.add_argument("--alphas", type=_floats, default=_DEFAULT.alphas,
                        help=f"showing alpha values (default {_join(_DEFAULT.alphas)})")
    parser.add_argument("--epsilon", type=float, default=1e-4,
                        help="mix this much of the uniform policy into the showing policy, so that actions no kept "
                             "trajectory takes keep a likelihood (default 1e-4; 0 = exact)")
    parser.add_argument("--cutoff", action="store_true", help="also keep trajectories cut off at l_max")
    parser.add_argument("--observing", choices=OBSERVING, default="raw",
                        help="P_doing in Eq. 3: raw product (default) or renormalised over the kept set")
    parser.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    parser.add_argument("--max-model-mb", type=float, default=None,
                        help="memory budget of all workers' trajectory sets together, MiB "
                             f"(default {LIMITS.trajectory_bytes // MIB})")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.add_argument("--allow-incomplete", action="store_true",
                        help="accept demonstrations that do not end in an absorbing cell")
    parser.add_argument("--json", action="store_true", help="print JSON instead of tables")
    parser.add_argument("--plot", default=None, metavar="PNG", help="also draw Figure 3 (normalised fits) to PNG")


def run(args: argparse.Namespace) -> int:
    from pedirl_ros.analysis.fit import data_label, fit_file

    if args.jobs is not None and args.jobs < 1:
        raise ModelError(f"--jobs: expected >= 1, got {args.jobs}")
    for lm in args.lmaxes:
        check_l_max(lm, "--lmaxes")
    grid = FitGrid(temperatures=args.lambdas, l_maxes=args.lmaxes, p_mins=args.pmins, alphas=args.alphas)
    if args.plot:
        check_figure_target(args.plot)  # before the work: a bad target fails at once
    bar: list[Progress] = []  # drawn from the first setting fitted (not while the file is read)

    def progress(done: int, total: int, text: str) -> None:
        if not bar:
            bar.append(Progress(None, "settings", logs=True))
        bar[0].update(done, total, text)

    try:
        report = fit_file(args.file, grid, epsilon=args.epsilon, include_cutoff=args.cutoff, observing=args.observing,
                          jobs=args.jobs, max_model_mb=args.max_model_mb, allow_incomplete=args.allow_incomplete,
                          progress=None if args.no_progress else progress)
    finally:
        if bar:
            bar[0].close()
    world, demos, result = report.world, report.demos, report.result
    if args.plot:
        from pedirl_ros.plotting import figures  # lazily: matplotlib only when drawing

        figures.figure3(result, args.plot, title=f"{data_label(demos)}\n{world.name}: {len(demos)} demonstrations "
                        f"({Path(args.file).name})")
        print(f"wrote {args.plot}", file=sys.stderr)
    if args.json:
        print(json.dumps(report.summary(), indent=2))
        return 0
    print(f"fit of {len(demos)} demonstrations of world {world.name}: {len(grid.temperatures)} lambdas (doing), "
          f"{grid.n_showing} showing settings, epsilon={result.epsilon:g}, {result.seconds:.1f} s")
    print(format_table(*report.group_table()))
    print("\nnormalised median fit per condition (Figure 3; mean over hypotheses)")
    print(format_table(*report.condition_table()))
    edges = report.edges()
    print(f"\nbest fits at an edge of the search (likelihood still changing there): {len(edges) or 'none'}")
    for line in edges:
        print(f"  {line}")
    for note in result.notes:
        if not any(note == e for e in edges):
            print(f"note: {note}", file=sys.stderr)
    return 0
