"""The ROS environment every pedirl process runs in: network-safe defaults, its own domain and log folder.

Without ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, Fast DDS multicasts on the machine's external interface;
every node and the demo therefore set it unless the user chose a range. No rclpy import here.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping

SAFE_DISCOVERY_RANGE = "LOCALHOST"


def apply_safe_defaults(environ: dict[str, str] | None = None) -> dict[str, str]:
    """Set the defaults in `environ` (default os.environ) before rclpy.init: discovery range LOCALHOST
    (unless set), AMENT_PREFIX_PATH falling back to sys.prefix (the venv holds the ROS wheels' share/)."""
    env = os.environ if environ is None else environ
    if not env.get("ROS_AUTOMATIC_DISCOVERY_RANGE"):
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = SAFE_DISCOVERY_RANGE
    if not env.get("AMENT_PREFIX_PATH"):
        env["AMENT_PREFIX_PATH"] = sys.prefix
    return env  # type: ignore[return-value]


def child_environment(
    domain_id: int, log_dir: str | os.PathLike, base: Mapping[str, str] | None = None
) -> dict[str, str]:
    """Environment for a child process: `base` (default os.environ) + safe defaults, the given domain
    id and ROS_LOG_DIR, unbuffered Python output (so progress and errors show up as they happen)."""
    if not 0 <= int(domain_id) <= 232:
        raise ValueError(f"ROS_DOMAIN_ID: expected 0..232, got {domain_id}")
    env = dict(os.environ if base is None else base)
    apply_safe_defaults(env)
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["ROS_LOG_DIR"] = os.fspath(log_dir)
    env["PYTHONUNBUFFERED"] = "1"
    return env
