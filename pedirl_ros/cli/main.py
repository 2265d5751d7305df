"""`pedirl` entry point: dispatches to one module per subcommand.

Each subcommand module defines `add_arguments(parser)` and `run(args) -> int`. Bad input raises a
PedirlError (or argparse's error), which becomes one line on stderr and exit code 2.

Start-up is lazy, so that `pedirl --help`, `pedirl <command> --help` and quick commands do not pay for
the rest of the package:
- only the module of the command being run is imported (SUBCOMMANDS below names it without importing it);
- a subcommand module's top level imports only the standard library and light modules (core.errors,
  cli.options, analysis.tables, ...): numpy, scipy, mcap, rclpy and the heavy parts of the core are imported
  inside `run` (or the helpers it calls). `add_arguments` must work without them.
test/cli/test_cli_startup.py checks both for every entry of SUBCOMMANDS.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from pedirl_ros.core.errors import PedirlError

# subcommand name -> (module under pedirl_ros.cli, one-line help). Add a line to add a subcommand.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "plan": ("plan", "print the most probable showing or doing demonstrations for a reward"),
    "worlds": ("worlds", "list the shipped worlds and their hypotheses"),
    "reproduce": ("reproduce", "the paper's Figures 1 and 2 and their tables, from the model"),
    "sample": ("sample", "write the model's own demonstrations in the demonstrations file format"),
    "metrics": ("metrics", "behavioural measures of a demonstrations file per condition, Welch's t-tests"),
    "mlirl": ("mlirl", "maximum-likelihood IRL feature weights from a demonstrations file"),
    "fit": ("fit", "fit the doing and showing models to a demonstrations file (median likelihood)"),
    "evaluate": ("evaluate", "literal vs pragmatic observer x doing vs showing: posterior, legibility, steps"),
    "bag": ("bag", "look into a recording without ROS: info, export (CSV), recover (killed writer)"),
    "import": ("imports", "convert other people's data into our file formats (pedirl import comdem ...)"),
    "learners": ("learners", "literal vs pragmatic observer against learners' judgments of demonstrations"),
    "analyze": ("analyze", "rebuild and score every episode of recordings: offline observer, legibility, PNGs"),
    "teach": ("teach", "ROS: ask the planner for one demonstration, follow the observer's estimate to the end"),
    "watch": ("watch", "ROS: the observer's beliefs per hypothesis after every step, until Ctrl-C"),
    "study": ("study", "show demonstrations to people in a browser and record what they learn; progress"),
}


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line, exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")

    def _get_formatter(self) -> argparse.HelpFormatter:
        # argparse makes a formatter for every argument added; its default width imports shutil (and with it
        # zlib, bz2 and lzma), a few milliseconds of every command's start-up. The same width, without it:
        return self.formatter_class(prog=self.prog, width=_terminal_columns() - 2)


def _terminal_columns() -> int:
    """shutil.get_terminal_size().columns: $COLUMNS if a positive integer, else the terminal of stdout, else 80."""
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns > 0:
        return columns
    try:
        return os.get_terminal_size(sys.__stdout__.fileno()).columns or 80
    except (AttributeError, ValueError, OSError):
        return 80


def build_parser(command: str | None = None, *, only: bool = False) -> argparse.ArgumentParser:
    """The `pedirl` parser. Every subcommand is listed (with its help line), but only `command`'s module
    is imported and given its arguments; command=None loads them all. only: `command` is the only
    subcommand the parser has (for running it: the usage line still names every subcommand)."""
    parser = _Parser(prog="pedirl", description="Showing versus doing: teaching by demonstration.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser,
                                metavar="{" + ",".join(SUBCOMMANDS) + "}" if only else None)
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        if only and name != command:
            continue
        sp = sub.add_parser(name, help=help_text, description=help_text)
        if command is None or name == command:
            module = importlib.import_module(f"pedirl_ros.cli.{module_name}")
            module.add_arguments(sp)
            sp.set_defaults(_run=module.run)
    return parser


def _command(argv: list[str]) -> str | None:
    """The subcommand named on the command line (its first argument that is not an option), if any."""
    for arg in argv:
        if arg == "--":
            return None
        if not arg.startswith("-"):
            return arg if arg in SUBCOMMANDS else None
    return None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # numpy asks the kernel for transparent huge pages on every array of 4 MiB or more; where memory is
    # fragmented the first touch then waits for compaction (seconds per command, measured in
    # docs/benchmarks.md). A one-shot command gains nothing from huge pages; a user's own setting wins.
    # Set before numpy is imported (it reads the variable once), and inherited by `fit`'s workers.
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
    command = _command(argv)
    # the command first (the usual case): a parser of that subcommand alone (no help of the others is built)
    parser = build_parser(command or "", only=bool(command) and argv[0] == command)
    args = parser.parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except PedirlError as exc:
        print(f"pedirl {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt:
        print(f"pedirl {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
