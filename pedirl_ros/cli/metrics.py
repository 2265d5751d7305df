"""`pedirl metrics FILE`: the behavioural measures of Sections 3.2 and 4.2.2 per condition, Welch's t-tests."""

from __future__ import annotations

import argparse
import csv
import math

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.core.errors import DemonstrationError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="demonstrations file (.jsonl or .csv; format in docs/demonstrations.md)")
    parser.add_argument("--hypothesis", action="append", default=None,
                        help="only demonstrations of this hypothesis (repeatable), e.g. '#' for swerving")
    parser.add_argument("--csv", default=None, metavar="OUT", help="also write the per-demonstration measures")
    parser.add_argument("--allow-incomplete", action="store_true",
                        help="accept demonstrations that do not end in an absorbing cell")


def _fmt(x: float, digits: int = 3) -> str:
    return "nan" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def run(args: argparse.Namespace) -> int:
    from pedirl_ros.core import measures
    from pedirl_ros.core.demonstrations import WorldCache, read_demonstrations
    from pedirl_ros.core.textfile import atomic_output
    worlds = WorldCache()
    demos = read_demonstrations(args.file, worlds=worlds, allow_incomplete=args.allow_incomplete)
    if args.hypothesis:
        demos = [d for d in demos if d.hypothesis in set(args.hypothesis)]
    if not demos:
        raise DemonstrationError(f"{args.file}: no demonstrations" + (" of the chosen hypotheses" if args.hypothesis
                                                                      else ""))
    records = []
    per_demo = []
    for d in demos:
        world = worlds.get(d.world)
        m = measures.path_measures(world, d.states, hypothesis=d.hypothesis)
        records.append((d.condition, d.participant, m))
        per_demo.append([d.demo, d.world, d.hypothesis, d.condition, d.participant, m.length,
                         _fmt(m.variety_entropy, 4), _fmt(m.colored_preference, 4), m.revisits,
                         "" if m.showing_entrance is None else int(m.showing_entrance), int(m.swerving),
                         m.direction_changes])
    summaries, tests = measures.summarize(records)
    print(f"{len(demos)} demonstrations, {len({(c, p) for c, p, _ in records})} participant x condition pairs, "
          f"from {args.file}")
    print(format_table(["measure", "condition", "M", "SE", "participants", "demos"],
                       [[s.measure, s.condition, _fmt(s.mean), _fmt(s.se), s.n_participants, s.n_demonstrations]
                        for s in summaries]))
    if tests:
        print()
        print(format_table(["measure", "A", "B", "t (A - B)", "df", "p (two-sided Welch)"],
                           [[t.measure, t.condition_a, t.condition_b, _fmt(t.t, 2), _fmt(t.df, 1), _fmt(t.p, 4)]
                            for t in tests]))
    if args.csv:
        header = ["demo", "world", "hypothesis", "condition", "participant", "steps", "variety_entropy",
                  "colored_preference", "revisits", "showing_entrance", "swerving", "direction_changes"]
        with atomic_output(args.csv, newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            writer.writerows(per_demo)
        print(f"\nwrote per-demonstration measures to {args.csv}")
    return 0
