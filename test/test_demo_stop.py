"""pedirl-demo's stop: a process that ignores SIGINT is asked for its threads' stacks, killed after the
stop timeout, and named as not stopped (no ROS: plain Python children)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from pedirl_ros import demo as demo_module

STUBBORN = ("import faulthandler, signal, time\n"
            "faulthandler.register(signal.SIGUSR1, all_threads=True)\n"
            "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
            "print('ready', flush=True)\n"
            "def stuck_in_here():\n"
            "    time.sleep(120)\n"
            "stuck_in_here()\n")


def _start(code: str, log: Path) -> subprocess.Popen:
    handle = log.open("w")
    popen = subprocess.Popen([sys.executable, "-c", code], stdout=handle, stderr=subprocess.STDOUT)
    handle.close()
    for _ in range(200):
        if "ready" in log.read_text():
            break
        time.sleep(0.02)
    return popen


def test_a_process_that_does_not_stop_is_dumped_killed_and_named(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(demo_module, "STOP_S", 0.5)
    stubborn_log, polite_log = tmp_path / "do_planner.log", tmp_path / "recorder.log"
    stubborn = _start(STUBBORN, stubborn_log)
    polite = _start("import time\nprint('ready', flush=True)\ntime.sleep(120)\n", polite_log)
    demo = demo_module.Demo.__new__(demo_module.Demo)  # only what stop() uses
    demo.processes = [("do/planner", stubborn), ("recorder", polite)]
    demo.unstopped = []
    try:
        codes = dict(demo.stop())
    finally:
        for p in (stubborn, polite):
            if p.poll() is None:
                p.kill()
    assert demo.unstopped == ["do/planner"]
    assert codes["do/planner"] == -9
    assert codes["recorder"] != 0 and "recorder" not in demo.unstopped  # SIGINT stopped it
    dump = stubborn_log.read_text()
    assert "stuck_in_here" in dump and "thread" in dump
