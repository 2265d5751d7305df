"""`pedirl fit FILE`: the doing and showing models' best parameters per hypothesis x condition (Section 4.2.1),
and the normalised median fits per condition (Figure 3)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.cli.progress import Progress
from pedirl_ros.core.errors import DemonstrationError, ModelError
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


def data_label(demos) -> str:
    """What the demonstrations are, from their `meta.source`: human (comdem import), synthetic (pedirl sample)."""
    sources = {str((d.meta or {}).get("source", "")) for d in demos}
    if sources and all(src.startswith("comdem-data-code") for src in sources):
        return "Human data: the paper's Experiment 2 participants (comdem-data-code)"
    if sources and all(src == "pedirl sample" for src in sources):
        return "Synthetic data: demonstrations drawn from the models (pedirl sample)"
    return "Data as given (not marked as human or synthetic)"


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
    from pedirl_ros.core.demonstrations import WorldCache, read_demonstrations
    from pedirl_ros.core.fitting import fit_models
    if args.jobs is not None and args.jobs < 1:
        raise ModelError(f"--jobs: expected >= 1, got {args.jobs}")
    for lm in args.lmaxes:
        check_l_max(lm, "--lmaxes")
    grid = FitGrid(temperatures=args.lambdas, l_maxes=args.lmaxes, p_mins=args.pmins, alphas=args.alphas)
    if args.plot:
        check_figure_target(args.plot)  # before the work: a bad target fails at once
    worlds = WorldCache()
    demos = read_demonstrations(args.file, worlds=worlds, allow_incomplete=args.allow_incomplete)
    if not demos:
        raise DemonstrationError(f"{args.file}: no demonstrations")
    world = worlds.get(demos[0].world)
    progress = None if args.no_progress else Progress(None, "settings", logs=True)
    try:
        result = fit_models(world, demos, grid=grid, epsilon=args.epsilon, include_cutoff=args.cutoff,
                            observing=args.observing, jobs=args.jobs, max_model_mb=args.max_model_mb,
                            progress=progress.update if progress else None)
    finally:
        if progress:
            progress.close()
    if args.plot:
        from pedirl_ros.plotting import figures  # lazily: matplotlib only when drawing

        figures.figure3(result, args.plot, title=f"{data_label(demos)}\n{world.name}: {len(demos)} demonstrations "
                        f"({Path(args.file).name})")
        print(f"wrote {args.plot}", file=sys.stderr)
    if args.json:
        print(json.dumps({
            "world": world.name, "epsilon": result.epsilon, "seconds": result.seconds,
            "groups": [{"hypothesis": g.hypothesis, "condition": g.condition, "n": g.n_demonstrations,
                        "doing": {"lambda": g.doing_temperature,
                                  "median_log_likelihood": g.doing_median_log_likelihood},
                        "showing": None if g.showing_params is None else {
                            "lambda": g.showing_params.temperature, "l_max": g.showing_params.l_max,
                            "p_min": g.showing_params.p_min, "alpha": g.showing_params.alpha,
                            "median_log_likelihood": g.showing_median_log_likelihood},
                        "normalized": dict(zip(("doing", "showing"), g.normalized, strict=True)),
                        "edges": list(g.edges)}
                       for g in result.groups],
            "by_condition": {c: {"doing": d, "showing": s, "n_hypotheses": n}
                             for c, (d, s, n) in result.by_condition().items()},
            "notes": list(result.notes)}, indent=2))
        return 0
    print(f"fit of {len(demos)} demonstrations of world {world.name}: {len(grid.temperatures)} lambdas (doing), "
          f"{grid.n_showing} showing settings, epsilon={result.epsilon:g}, {result.seconds:.1f} s")
    rows = []
    for g in result.groups:
        sp = g.showing_params
        d, s = g.normalized
        rows.append([g.hypothesis, g.condition, g.n_demonstrations, f"{g.doing_temperature:g}",
                     f"{g.doing_median_log_likelihood:.3f}",
                     "-" if sp is None else f"{sp.temperature:g}", "-" if sp is None else sp.l_max,
                     "-" if sp is None else f"{sp.p_min:g}", "-" if sp is None else f"{sp.alpha:g}",
                     f"{g.showing_median_log_likelihood:.3f}", f"{d:.3f}", f"{s:.3f}"])
    print(format_table(["hypothesis", "condition", "n", "do lambda", "do log med-lik", "show lambda", "l_max",
                        "p_min", "alpha", "show log med-lik", "norm do", "norm show"], rows))
    print("\nnormalised median fit per condition (Figure 3; mean over hypotheses)")
    print(format_table(["condition", "doing model", "showing model", "hypotheses"],
                       [[c, f"{d:.3f}", f"{s:.3f}", n] for c, (d, s, n) in result.by_condition().items()]))
    edges = [f"{g.hypothesis} {g.condition}: {e}" for g in result.groups for e in g.edges]
    print(f"\nbest fits at an edge of the search (likelihood still changing there): {len(edges) or 'none'}")
    for line in edges:
        print(f"  {line}")
    for note in result.notes:
        if not any(note == e for e in edges):
            print(f"note: {note}", file=sys.stderr)
    return 0
