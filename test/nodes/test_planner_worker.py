"""The planner builds its models on a daemon thread: results and errors reach the node's poll, and a
process whose model is still being built exits at once (SIGINT does not wait for the build)."""

from __future__ import annotations

import subprocess
import sys
import threading

import pytest

pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from pedirl_ros.nodes.planner import in_daemon_thread


def test_the_result_or_the_error_is_the_futures() -> None:
    release = threading.Event()
    future = in_daemon_thread(lambda a, b: release.wait(30) and a + b, 2, 3)
    assert not future.done()
    release.set()
    assert future.result(timeout=30) == 5
    failing = in_daemon_thread(lambda: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        failing.result(timeout=30)


def test_a_process_exits_while_its_model_is_still_being_built() -> None:
    """A job that would take an hour: the interpreter still exits (a concurrent.futures worker is joined at
    exit, and the process would wait for it)."""
    code = ("import threading, time\nfrom pedirl_ros.nodes.planner import in_daemon_thread\n"
            "started = threading.Event()\n"
            "future = in_daemon_thread(lambda: (started.set(), time.sleep(3600)))\n"
            "started.wait(30)\nprint('building', future.running())\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.strip() == "building True", done.stderr
