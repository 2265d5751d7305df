"""`pedirl teach REWARD [--ns NS]`: ask the planner for one demonstration and follow the observer."""

from __future__ import annotations

import argparse

from pedirl_ros.core.errors import PedirlError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("reward", help="the hypothesis to demonstrate, e.g. oxo (a name of the planner's world)")
    parser.add_argument("--ns", default="", help="namespace of the planner and observer (e.g. show; default /)")
    parser.add_argument("--timeout", type=float, default=30.0,
                        help="seconds to wait for a planner and an observer to appear (default 30)")


def run(args: argparse.Namespace) -> int:
    if not args.timeout > 0:
        raise PedirlError(f"--timeout: expected seconds > 0, got {args.timeout}")
    from pedirl_ros.nodes.client import teach  # rclpy only when the command runs

    return teach(args.reward, args.ns, timeout=args.timeout)
