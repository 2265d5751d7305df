"""`pedirl import SOURCE PATH --out FILE`: other people's data converted into our file formats.

One subcommand per source; each module under pedirl_ros/cli defines `add_arguments(parser)` and
`run(args) -> int`, like the top-level verbs. Add a line to IMPORTERS to add a source.
"""

from __future__ import annotations

import argparse
import importlib

# source name -> (module under pedirl_ros.cli, one-line help)
IMPORTERS: dict[str, tuple[str, str]] = {
    "comdem": ("import_comdem", "the paper's public Experiment 2 demonstrations (comdem-data-code) -> "
               "a demonstrations file"),
    "comdem-learners": ("import_comdem_learners", "the paper's public learner judgments (exp1L-trials) -> "
                        "a learner-judgments file"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="source", required=True, parser_class=type(parser))
    for name, (module_name, help_text) in IMPORTERS.items():
        module = importlib.import_module(f"pedirl_ros.cli.{module_name}")
        sp = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(sp)
        sp.set_defaults(_import_run=module.run)


def run(args: argparse.Namespace) -> int:
    return int(args._import_run(args) or 0)
