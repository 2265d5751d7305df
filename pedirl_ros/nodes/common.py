"""What every pedirl node shares: parameter declaration, refusals, health reporting, and main().

Health is reported in one place (`HealthReporter`) from one set of fields, two ways: the node's relative
`status` topic (std_msgs/String JSON, latched, for scripts and tests) and one
`diagnostic_msgs/DiagnosticStatus` per node on the absolute `/diagnostics` topic (what rqt_robot_monitor,
the diagnostic aggregator and Foxglove's diagnostics panels read). The refusal counts in both come from the
node's `Refusals`, so a new refusal reason shows up in both without further code.
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable
from typing import Any

from pedirl_ros.core.errors import PedirlError
from pedirl_ros.core.world import GridFrame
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


def declare_grid(node, world) -> GridFrame:
    """Declare `cell_size` and `grid_origin` ([x, y, yaw] of the grid's (0, 0) corner in `frame_id`, the
    nav_msgs/OccupancyGrid.info.origin convention); defaults from a map world's own placement, else 1 m
    cells at the origin. Returns the placement; NodeConfigError when it is not finite."""
    own = getattr(world, "frame", None) or GridFrame(1.0)
    cell_size = declare(node, "cell_size", float(own.cell_size), "cell side in metres", read_only=True,
                        float_range=(1e-3, 1e3))
    origin = declare(node, "grid_origin", [float(own.origin_x), float(own.origin_y), float(own.yaw)],
                     "[x, y, yaw] of the grid's (0, 0) corner in frame_id (metres, radians; the "
                     "OccupancyGrid.info.origin convention)", read_only=True)
    values = list(origin)
    if len(values) != 3 or not all(isinstance(v, float) and math.isfinite(v) for v in values):
        raise NodeConfigError(f"parameter 'grid_origin': expected three finite numbers [x, y, yaw], got {values}")
    return GridFrame(float(cell_size), *values)


class Refusals:
    """Counts refused inputs per reason and logs at most one warning per reason per `period_s`.

    The counts are what the nodes expose (diagnostics topic, estimate JSON): nothing is dropped silently,
    and a burst of bad input cannot flood the log.
    """

    def __init__(self, logger, period_s: float = 1.0) -> None:
        self._logger = logger
        self._period_ns = int(period_s * 1e9)
        self.counts: dict[str, int] = {}
        self.last_ns: dict[str, int] = {}
        """reason -> time.monotonic_ns() of its latest refusal."""
        self._last_log: dict[str, int] = {}
        self._suppressed: dict[str, int] = {}
        self.changed = False

    def refuse(self, reason: str, detail: str, *, error: bool = False, quiet: bool = False) -> None:
        """Count one refusal; log it unless `quiet` or one was logged for `reason` within `period_s`."""
        self.counts[reason] = self.counts.get(reason, 0) + 1
        self.changed = True
        now = time.monotonic_ns()
        self.last_ns[reason] = now
        if quiet:
            return
        last = self._last_log.get(reason)
        if last is not None and now - last < self._period_ns:
            self._suppressed[reason] = self._suppressed.get(reason, 0) + 1
            return
        self._last_log[reason] = now
        more = self._suppressed.pop(reason, 0)
        suffix = f" ({more} more '{reason}' refusals since the last warning)" if more else ""
        # Two call sites: rclpy refuses one logging call site used with two severities (ValueError).
        if error:
            self._logger.error(f"refused ({reason}): {detail}{suffix}")
        else:
            self._logger.warning(f"refused ({reason}): {detail}{suffix}")

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def recent(self, window_s: float, now_ns: int | None = None) -> list[str]:
        """The reasons refused within the last `window_s` seconds, sorted."""
        now = time.monotonic_ns() if now_ns is None else now_ns
        return sorted(r for r, t in self.last_ns.items() if now - t <= window_s * 1e9)


def serialized(lock: Any, callback: Callable[..., Any]) -> Callable[..., Any]:
    """`callback`, run while holding `lock` (a node whose state a thread of its own also changes: see
    nodes/take_thread.py); `callback` itself when `lock` is None."""
    if lock is None:
        return callback

    @functools.wraps(callback)  # rclpy reads the callback's signature (a timer's TimerInfo, a MessageInfo)
    def run_locked(*args: Any) -> Any:
        with lock:
            return callback(*args)

    return run_locked


OK, WARN, ERROR = 0, 1, 2
"""diagnostic_msgs/DiagnosticStatus levels (bytes 0, 1, 2 on the wire)."""
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}
DIAGNOSTICS_TOPIC = "/diagnostics"
RECENT_REFUSALS_S = 10.0
"""Refusals within this many seconds make a node's health WARN; it returns to OK on its own after that."""
DIAGNOSTICS_PERIOD_S = 1.0
"""Seconds between two DiagnosticArray messages (diagnostic_updater's default rate)."""
STATUS_CHECK_PERIOD_S = 0.2
"""Seconds between two looks at whether the `status` JSON changed (so a flood of refusals is one message)."""
SPIN_TIMEOUT_S = 0.1
"""run_node's longest wait for a callback: a signal is acted on within it (a Python handler runs only between two
waits), or within the node's shortest timer period when it sets a longer `spin_timeout_s`."""
Problem = tuple[int, str]
"""(level, one line): something a node reports beyond refusals, e.g. (WARN, "no publisher on 'pose'")."""


def health(refusals: Refusals | None, problems: list[Problem], now_ns: int | None = None) -> tuple[int, str]:
    """(level, message) of a node: the worst of its problems and of refusals in the last RECENT_REFUSALS_S.

    >>> health(None, [])
    (0, 'ok')
    """
    found = list(problems)
    if refusals is not None:
        recent = refusals.recent(RECENT_REFUSALS_S, now_ns)
        if recent:
            listed = ", ".join(f"{r} ({refusals.counts[r]})" for r in recent)
            found.append((WARN, f"refused input in the last {RECENT_REFUSALS_S:g} s: {listed}"))
    if not found:
        return OK, "ok"
    level = max(lv for lv, _ in found)
    return level, "; ".join(text for lv, text in sorted(found, key=lambda p: -p[0]))


def key_values(fields: dict[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    """Flatten a status JSON object into DiagnosticStatus key/values: nested keys joined with '.', strings
    as they are, numbers and lists as JSON, None as ''."""
    out: list[tuple[str, str]] = []
    for key, value in fields.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out += key_values(value, f"{name}.")
        elif isinstance(value, dict):
            continue
        elif value is None:
            out.append((name, ""))
        elif isinstance(value, str):
            out.append((name, value))
        elif isinstance(value, float) and not math.isfinite(value):
            out.append((name, str(value)))
        else:
            out.append((name, json.dumps(value)))
    return out


class HealthReporter:
    """A node's health on `status` (JSON, latched; optional) and on `/diagnostics` (one status per node).

    `fields()` returns the node's own status fields (JSON-able); the reporter adds `level`, `message` and
    `refused` (the counts by reason). `problems()` returns what is wrong besides refusals. The JSON is
    published at start, whenever `mark()` was called, the refusals or `watch()` changed, or the level
    changed, checked every `check_period_s`; the DiagnosticArray every DIAGNOSTICS_PERIOD_S and with each JSON
    status. A check period of DIAGNOSTICS_PERIOD_S makes one timer of the two (a node whose every wake-up
    counts: the observer of a robot's stream). The timers hold `lock` (if any) while they read the node.
    """

    def __init__(self, node, fields: Callable[[], dict[str, Any]], *, refusals: Refusals | None = None,
                 problems: Callable[[], list[Problem]] | None = None, watch: Callable[[], Any] | None = None,
                 status_topic: str | None = "status", hardware_id: str = "pedirl_ros", lock: Any = None,
                 check_period_s: float = STATUS_CHECK_PERIOD_S) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        from pedirl_ros.nodes.qos import LATCHED

        self._node = node
        self._fields = fields
        self._refusals = refusals
        self._problems = problems or (lambda: [])
        self._watch = watch or (lambda: None)
        self._watched: Any = None
        self._hardware_id = hardware_id
        self._changed = True
        self._status_level: str | None = None
        self.pub_status = None
        if status_topic:
            self.pub_status = node.create_publisher(String, status_topic, LATCHED)
        self.pub_diagnostics = node.create_publisher(
            DiagnosticArray, DIAGNOSTICS_TOPIC,
            QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE))
        if check_period_s == DIAGNOSTICS_PERIOD_S:  # one timer: a check that publishes the array if it did not
            node.create_timer(check_period_s, serialized(lock, lambda: self._check() or self.publish_diagnostics()))
        else:
            node.create_timer(check_period_s, serialized(lock, self._check))
            node.create_timer(DIAGNOSTICS_PERIOD_S, serialized(lock, self.publish_diagnostics))

    def mark(self) -> None:
        """Something in fields() changed: publish `status` at the next check (within the check period)."""
        self._changed = True

    def snapshot(self) -> dict[str, Any]:
        """The status JSON object: level and message first, the node's fields, the refusal counts."""
        level, message = health(self._refusals, self._problems())
        counts = dict(self._refusals.counts) if self._refusals is not None else {}
        return {"level": LEVEL_NAMES[level], "message": message, **self._fields(), "refused": counts}

    def _check(self) -> bool:
        """Publish `status` (and the array) if something changed; True if it did."""
        watched = self._watch()
        refusals_changed = self._refusals is not None and self._refusals.changed
        level, _ = health(self._refusals, self._problems())
        if self._changed or refusals_changed or watched != self._watched or LEVEL_NAMES[level] != self._status_level:
            self.publish()
            return True
        return False

    def publish(self) -> None:
        """Publish `status` (if any) and `/diagnostics` now."""
        self._changed = False
        if self._refusals is not None:
            self._refusals.changed = False
        self._watched = self._watch()
        data = self.snapshot()
        self._status_level = data["level"]
        if self.pub_status is not None:
            from std_msgs.msg import String

            self.pub_status.publish(String(data=json.dumps(data)))
        self._publish_array(data)

    def publish_diagnostics(self) -> None:
        self._publish_array(self.snapshot())

    def _publish_array(self, data: dict[str, Any]) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        level = {name: lv for lv, name in LEVEL_NAMES.items()}[data["level"]]
        fields = {k: v for k, v in data.items() if k not in ("level", "message", "refused")}
        refused = data["refused"]
        pairs = [("refused", str(sum(refused.values()))), *key_values(refused, "refused."), *key_values(fields)]
        values = [KeyValue(key=k, value=v) for k, v in pairs]
        status = DiagnosticStatus(level=bytes([level]), name=self._node.get_fully_qualified_name(),
                                  message=data["message"], hardware_id=self._hardware_id, values=values)
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._node.get_clock().now().to_msg()
        self.pub_diagnostics.publish(array)


def params_file_problem(argv: list[str]) -> str | None:
    """Why a `--params-file FILE` of the ROS arguments cannot be read (missing, a folder, unreadable), else None:
    checked before rclpy.init, which would print rcl's log line and a traceback instead."""
    in_ros_args = False
    for k, arg in enumerate(argv):
        if arg == "--ros-args":
            in_ros_args = True
        elif arg == "--":
            in_ros_args = False
        elif in_ros_args and arg == "--params-file":
            if k + 1 >= len(argv):
                return "--params-file: expected a parameter file after it"
            path = argv[k + 1]
            if not os.path.exists(path):
                return f"--params-file {path}: no such file"
            if not os.path.isfile(path):
                return f"--params-file {path}: not a file"
            if not os.access(path, os.R_OK):
                return f"--params-file {path}: not readable"
    return None


def rcl_reason(exc: Exception) -> str:
    """rcl's error text in one line, without its source locations (", at /project/src/...")."""
    text = " ".join(str(exc).split())
    return re.sub(r"\s*,\s*at \S+:\d+", "", text).strip() or type(exc).__name__


FINISH_S = 2.0
"""Most seconds a stopping node waits for its reliable publishers' last messages to be acknowledged."""


def finish_publishing(node, timeout_s: float = FINISH_S) -> bool:
    """Wait (at most `timeout_s` in all) until every reliable publisher of `node` has its messages acknowledged
    by the subscribers it matched: a message written just before the node leaves still reaches them (a
    participant that leaves first can make a reader drop what it had not yet taken in). True when all were."""
    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy

    deadline = time.monotonic() + timeout_s
    acked = True
    for pub in list(node.publishers):
        if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE or pub.get_subscription_count() == 0:
            continue
        left = max(0.0, deadline - time.monotonic())
        acked = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and acked
    return acked


def make_executor(node, default: Callable[[], Any]) -> Any:
    """The executor that spins `node`: rclpy's events executor (C++, no Python wait set rebuilt for each
    message) when the node asks for it (`node.events_executor` true) and this rclpy has it, else `default()`."""
    if getattr(node, "events_executor", False):
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:  # an older rclpy without it: the default executor does the same work
            pass
        else:
            return EventsExecutor()
    return default()


def run_node(name: str, factory: Callable[[], Any], args: list[str] | None = None) -> int:
    """main() of a node: safe environment, rclpy.init, build, spin until SIGINT/SIGTERM, clean exit.

    The signal stops the spinning, not rclpy: the node then finishes while its handles still work (its
    `finish()` if it has one, e.g. the recorder taking what is queued; then `finish_publishing`), closes
    (`close()`) and is destroyed; a second signal skips what is left of the finish.
    Returns 0 on a clean shutdown, 2 with one line on stderr when the configuration is invalid.
    """
    apply_safe_defaults()
    import faulthandler
    import signal

    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    node = None
    problem = params_file_problem(sys.argv if args is None else args)
    if problem:
        print(f"{name}: error: {problem}", file=sys.stderr)
        return 2
    try:
        initialised = rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:  # arguments rcl cannot parse (e.g. a malformed parameter file): one line
        print(f"{name}: error: {rcl_reason(exc)}", file=sys.stderr)
        return 2
    stopping: list[int] = []

    def on_signal(signum: int, _frame: Any) -> None:
        stopping.append(signum)
        if len(stopping) > 1:
            raise KeyboardInterrupt  # asked twice: stop finishing

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    # SIGUSR1 writes every thread's Python stack to stderr (the demo asks a process that does not stop so).
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    try:
        with initialised:
            try:
                node = factory()
            except PedirlError as exc:
                print(f"{name}: error: {exc}", file=sys.stderr)
                return 2
            executor = make_executor(node, SingleThreadedExecutor)
            executor.add_node(node)
            # A node with a loop of its own (the recorder's) is turned by it; the executor runs what it hands on.
            step = getattr(node, "spin_step", None)
            timeout = getattr(node, "spin_timeout_s", SPIN_TIMEOUT_S)
            try:
                # Short waits (SPIN_TIMEOUT_S): a Python signal handler runs only between two of them.
                while not stopping and rclpy.ok():
                    if step is not None:
                        step(executor, timeout)
                    else:
                        executor.spin_once(timeout_sec=timeout)
                finish = getattr(node, "finish", None)
                if finish is not None:
                    finish()
                finish_publishing(node)
            except RCLError:
                if rclpy.ok():
                    raise
            finally:
                closer = getattr(node, "close", None)
                if closer is not None:
                    closer()
                executor.shutdown(timeout_sec=1.0)
                node.destroy_node()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0
