"""Shared set-up of the ROS benchmarks: a safe environment and child processes (no network, own domain)."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pedirl_ros.nodes.env import child_environment  # noqa: E402


def bench_environment() -> dict[str, str]:
    """LOCALHOST discovery, a random domain id in 201..230 (apart from tests and demo), logs in a temp folder;
    also applied to this process before rclpy.init."""
    domain = int(os.environ.get("PEDIRL_BENCH_DOMAIN_ID", random.randint(201, 230)))
    log_dir = Path(tempfile.mkdtemp(prefix="pedirl_bench_"))
    env = child_environment(domain, log_dir)
    for key in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "ROS_LOG_DIR", "AMENT_PREFIX_PATH"):
        os.environ[key] = env[key]
    return env


def start(env: dict[str, str], args: list[str], **kwargs) -> subprocess.Popen:
    return subprocess.Popen(args, env=env, start_new_session=True, **kwargs)


def stop(popen: subprocess.Popen, timeout: float = 30.0) -> int:
    if popen.poll() is None:
        popen.send_signal(signal.SIGINT)
        try:
            popen.wait(timeout)
        except subprocess.TimeoutExpired:
            popen.kill()
            popen.wait(10)
    return popen.returncode


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    index = min(len(ordered) - 1, max(0, round(q / 100 * (len(ordered) - 1))))
    return ordered[index]
