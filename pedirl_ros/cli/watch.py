"""`pedirl watch [--ns NS]`: the observer's beliefs per hypothesis after every step, until Ctrl-C."""

from __future__ import annotations

import argparse

from pedirl_ros.core.errors import PedirlError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ns", default="", help="namespace of the observer (e.g. show; default /)")
    parser.add_argument("--timeout", type=float, default=30.0,
                        help="seconds to wait for an observer to appear (default 30)")
    parser.add_argument("--count", type=int, default=None, help="stop after this many steps (default: never)")


def run(args: argparse.Namespace) -> int:
    if not args.timeout > 0:
        raise PedirlError(f"--timeout: expected seconds > 0, got {args.timeout}")
    if args.count is not None and args.count < 1:
        raise PedirlError(f"--count: expected a positive number, got {args.count}")
    from pedirl_ros.nodes.client import watch  # rclpy only when the command runs

    try:
        return watch(args.ns, timeout=args.timeout, count=args.count)
    except KeyboardInterrupt:
        return 0  # the way to stop it
