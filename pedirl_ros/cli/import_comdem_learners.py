"""`pedirl import comdem-learners PATH --out FILE`: the paper's public learner judgments, read in place.

PATH is the user's copy of `experiments/data/exp1L-trials.csv` (or `.pd.pkl`, which needs pandas: pip
install 'pedirl_ros[data]') from markkho/comdem-data-code: 5,568 safe/dangerous judgments by learners who
watched the colored-tile demonstrations of `pedirl import comdem`. The data has no licence: it is read
where the user keeps it. Our reading of its columns: pedirl_ros/analysis/comdem_learners.py, docs/learners.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pedirl_ros.core.errors import JudgmentError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="exp1L-trials.csv (or exp1L-trials.pd.pkl, needs pandas) of comdem-data-code")
    parser.add_argument("--out", required=True, help="learner-judgments file to write (.jsonl, docs/judgments.md)")
    parser.add_argument("--demonstrations", default=None, metavar="FILE",
                        help="the demonstrations from `pedirl import comdem`: each judgment then refers to the "
                             "demonstration of its demonstrator and reward there, and the demonstrator's "
                             "condition is checked (default: ids S<N>-<rf>, as `pedirl import comdem` names them)")
    parser.add_argument("--world", default="exp2", help="the world of the demonstrations (default exp2)")


def run(args: argparse.Namespace) -> int:
    from pedirl_ros.analysis.comdem_learners import import_learners
    from pedirl_ros.core.demonstrations import WorldCache, read_demonstrations
    from pedirl_ros.core.judgments import write_judgments

    if Path(args.out).suffix.lower() != ".jsonl":
        raise JudgmentError(f"--out {args.out}: expected a .jsonl file (the learner-judgments format)")
    worlds = WorldCache()
    world = worlds.get(args.world)
    demos = read_demonstrations(args.demonstrations, worlds=worlds) if args.demonstrations else None
    judgments = import_learners(args.path, world, demos)
    n = write_judgments(args.out, judgments)
    print(f"wrote {n} judgments by {len({j.participant for j in judgments})} learners of "
          f"{len({j.demo for j in judgments})} demonstrations to {args.out}")
    return 0
