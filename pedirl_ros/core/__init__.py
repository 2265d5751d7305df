"""The numpy model core: worlds, planning, trajectory enumeration, showing, observing.

Never imports rclpy, mcap or matplotlib, so it runs on any laptop and in headless nodes. The names below
are loaded on first use (PEP 562), so that importing one light module of the core (core.errors, for a
command line's error handling) does not import numpy and the whole core.
"""

from pedirl_ros._exports import lazy_exports

_EXPORTS = {
    "DemonstrationError": "errors",
    "ModelError": "errors",
    "PedirlError": "errors",
    "WorldError": "errors",
    "ModelParams": "model",
    "TrajectoryModel": "model",
    "build_model": "model",
    "IncrementalObserver": "observer",
    "batch_log_posterior": "observer",
    "doing_log_policy": "planning",
    "value_iteration": "planning",
    "TrajectorySet": "trajectories",
    "enumerate_trajectories": "trajectories",
    "ACTIONS": "world",
    "World": "world",
    "load_world": "world",
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
