"""Shared fixtures: a network-safe ROS environment per test, node processes, and an in-test rclpy node.

- `ros_env`: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, a ROS_DOMAIN_ID in 1..100 unique within the run
  (random order, so that concurrent runs on one machine rarely meet), ROS_LOG_DIR under tmp_path; set in
  this process (monkeypatch) and given to every child through `ros_env.env`.
- `ros_processes`: start console scripts (`pedirl-planner`, ...) as subprocesses in that environment and
  stop them (SIGINT, then SIGKILL after a timeout); anything still running is killed at teardown.
- `ros_node`: an rclpy node in the test process (own context) with helpers that spin until a condition
  holds, instead of sleeping blindly.
- `exp2`: the shipped Experiment 2 world.

Helpers that are not fixtures live in test/support/ (imported as `support.<module>`; setup.cfg puts test/
on pytest's path): small worlds, brute-force references, motion rendering, the QoS profiles of the topic
contract (`support.qos`), the study server, crafted recordings.

Tests that need rclpy are skipped with the reason when the ros extra is not installed.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from support import script_command

_DOMAIN_IDS = iter(random.Random(os.getpid() ^ time.time_ns()).sample(range(1, 101), 100))
DEFAULT_TIMEOUT = 60.0
"""Generous: the CI machine has 2 cores shared with other jobs."""


@dataclass
class RosEnv:
    """The environment of one test: domain id, log folder, and the variables for child processes."""

    domain_id: int
    log_dir: Path
    env: dict[str, str]


@pytest.fixture
def ros_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> RosEnv:
    try:
        domain_id = next(_DOMAIN_IDS)
    except StopIteration:  # more than 100 ROS tests in one run: reuse ids, still random
        domain_id = random.randint(1, 100)
    log_dir = tmp_path / "ros_log"
    log_dir.mkdir()
    values = {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_DOMAIN_ID": str(domain_id),
        "ROS_LOG_DIR": str(log_dir),
        "AMENT_PREFIX_PATH": os.environ.get("AMENT_PREFIX_PATH") or sys.prefix,
        "PYTHONUNBUFFERED": "1",
    }
    for key, value in values.items():
        monkeypatch.setenv(key, value)
    monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
    return RosEnv(domain_id, log_dir, dict(os.environ) | values)


@dataclass
class RosProcess:
    """A started node or script; its stdout and stderr go to files (read them with .output())."""

    name: str
    popen: subprocess.Popen
    stdout_path: Path
    stderr_path: Path

    def output(self) -> tuple[str, str]:
        return self.stdout_path.read_text(errors="replace"), self.stderr_path.read_text(errors="replace")

    def stop(self, sig: int = signal.SIGINT, timeout: float = 30.0) -> int:
        """Send `sig`, wait for exit (SIGKILL after `timeout`), return the exit code."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(10)
        return self.popen.returncode

    def wait(self, timeout: float = DEFAULT_TIMEOUT) -> int:
        return self.popen.wait(timeout)


@dataclass
class RosProcesses:
    ros_env: RosEnv
    folder: Path
    started: list[RosProcess] = field(default_factory=list)

    def start(self, script: str, *args: str, ros_args: list[str] | None = None,
              env: dict[str, str] | None = None, cwd: Path | None = None) -> RosProcess:
        """Start a console script; `ros_args` go after --ros-args (e.g. ['-r', '__ns:=/show', '-p', 'a:=1'])."""
        command = script_command(script) + list(args)
        if ros_args:
            command += ["--ros-args", *ros_args]
        index = len(self.started)
        out = self.folder / f"{index:02d}_{script}.out"
        err = self.folder / f"{index:02d}_{script}.err"
        with out.open("wb") as fo, err.open("wb") as fe:
            popen = subprocess.Popen(command, stdout=fo, stderr=fe, env=env or self.ros_env.env,
                                     cwd=cwd or self.folder, start_new_session=True)
        proc = RosProcess(script, popen, out, err)
        self.started.append(proc)
        return proc

    def kill_all(self) -> None:
        for proc in self.started:
            if proc.popen.poll() is None:
                proc.popen.kill()
                proc.popen.wait(10)


@pytest.fixture
def ros_processes(ros_env: RosEnv, tmp_path: Path) -> Iterator[RosProcesses]:
    folder = tmp_path / "processes"
    folder.mkdir()
    procs = RosProcesses(ros_env, folder)
    try:
        yield procs
    finally:
        procs.kill_all()


class RosTestNode:
    """An rclpy node in the test process with its own context and executor."""

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.subscriptions: dict[str, Any] = {}

    def collect(self, msg_type: Any, topic: str, qos: Any = 1000) -> list:
        """Subscribe and return the list that received messages are appended to."""
        received: list = []
        self.subscriptions[topic] = self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def wait_matched(self, topic: str, count: int = 1, timeout: float = DEFAULT_TIMEOUT) -> None:
        """Spin until the subscription made by collect(topic) is matched with `count` publishers."""
        sub = self.subscriptions[topic]
        self.spin_until(lambda: sub.get_publisher_count() >= count, timeout,
                        f"{count} publisher(s) matched on {topic}")

    def spin_until(self, condition: Callable[[], bool], timeout: float = DEFAULT_TIMEOUT,
                   what: str = "condition") -> None:
        """Spin until condition() holds; AssertionError naming `what` after `timeout` seconds."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.05)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.02)

    def wait_subscribers(self, publisher: Any, count: int = 1, timeout: float = DEFAULT_TIMEOUT) -> None:
        self.spin_until(lambda: publisher.get_subscription_count() >= count, timeout,
                        f"{count} subscriber(s) on {publisher.topic_name}")

    def wait_publishers(self, topic: str, count: int = 1, timeout: float = DEFAULT_TIMEOUT) -> None:
        self.spin_until(lambda: self.node.count_publishers(topic) >= count, timeout,
                        f"{count} publisher(s) on {topic}")

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


@pytest.fixture
def ros_node(ros_env: RosEnv) -> Iterator[RosTestNode]:
    pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")
    node = RosTestNode(f"pedirl_test_{os.getpid()}")
    try:
        yield node
    finally:
        node.close()


@pytest.fixture(scope="module")
def exp2():
    """The paper's Experiment 2 world (shipped), loaded once per test module."""
    from pedirl_ros.core.world import load_world

    return load_world("exp2")
