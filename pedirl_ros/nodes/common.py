"""What every pedirl node shares: parameter declaration, rate-limited refusals, and main()."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any

from pedirl_ros.core.errors import PedirlError
from pedirl_ros.nodes.env import apply_safe_defaults


class NodeConfigError(PedirlError):
    """A node parameter is invalid at start-up: the node exits with this one line and code 2."""


def descriptor(description: str, *, read_only: bool = False, float_range: tuple[float, float] | None = None,
               int_range: tuple[int, int] | None = None, constraints: str = ""):
    """A ParameterDescriptor with a description, an optional inclusive range and a constraints text."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    desc = ParameterDescriptor(description=description, read_only=read_only, additional_constraints=constraints)
    if float_range is not None:
        desc.floating_point_range = [FloatingPointRange(from_value=float_range[0], to_value=float_range[1])]
    if int_range is not None:
        desc.integer_range = [IntegerRange(from_value=int_range[0], to_value=int_range[1], step=1)]
    return desc


def declare(node, name: str, default: Any, description: str, **kwargs: Any) -> Any:
    """Declare a parameter and return its value; an override out of range becomes a NodeConfigError."""
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    try:
        return node.declare_parameter(name, default, descriptor(description, **kwargs)).value
    except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
        raise NodeConfigError(f"parameter {name!r}: {exc}") from None


class Refusals:
    """Counts refused inputs per reason and logs at most one warning per reason per `period_s`.

    The counts are what the nodes expose (diagnostics topic, estimate JSON): nothing is dropped silently,
    and a burst of bad input cannot flood the log.
    """

    def __init__(self, logger, period_s: float = 1.0) -> None:
        self._logger = logger
        self._period_ns = int(period_s * 1e9)
        self.counts: dict[str, int] = {}
        self._last_log: dict[str, int] = {}
        self._suppressed: dict[str, int] = {}
        self.changed = False

    def refuse(self, reason: str, detail: str, *, error: bool = False) -> None:
        self.counts[reason] = self.counts.get(reason, 0) + 1
        self.changed = True
        now = time.monotonic_ns()
        last = self._last_log.get(reason)
        if last is not None and now - last < self._period_ns:
            self._suppressed[reason] = self._suppressed.get(reason, 0) + 1
            return
        self._last_log[reason] = now
        more = self._suppressed.pop(reason, 0)
        suffix = f" ({more} more '{reason}' refusals since the last warning)" if more else ""
        (self._logger.error if error else self._logger.warning)(f"refused ({reason}): {detail}{suffix}")

    @property
    def total(self) -> int:
        return sum(self.counts.values())


def run_node(name: str, factory: Callable[[], Any], args: list[str] | None = None) -> int:
    """main() of a node: safe environment, rclpy.init, build, spin until SIGINT/SIGTERM, clean exit.

    Returns 0 on a clean shutdown, 2 with one line on stderr when the configuration is invalid.
    """
    apply_safe_defaults()
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import ExternalShutdownException

    node = None
    try:
        with rclpy.init(args=args):
            try:
                node = factory()
            except PedirlError as exc:
                print(f"{name}: error: {exc}", file=sys.stderr)
                return 2
            try:
                rclpy.spin(node)
            except RCLError:
                # SIGINT/SIGTERM shut the context down between two executor rounds: the next round then
                # fails to build its wait set instead of raising ExternalShutdownException. Same clean exit.
                if rclpy.ok():
                    raise
            finally:
                closer = getattr(node, "close", None)
                if closer is not None:
                    closer()
                node.destroy_node()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0
