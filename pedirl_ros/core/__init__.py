"""The numpy model core: worlds, planning, trajectory enumeration, showing, observing.

Never imports rclpy, mcap or matplotlib, so it runs on any laptop and in headless nodes.
"""

from pedirl_ros.core.errors import DemonstrationError, ModelError, PedirlError, WorldError
from pedirl_ros.core.model import ModelParams, TrajectoryModel, build_model
from pedirl_ros.core.observer import IncrementalObserver, batch_log_posterior
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.trajectories import TrajectorySet, enumerate_trajectories
from pedirl_ros.core.world import ACTIONS, World, load_world

__all__ = [
    "ACTIONS",
    "DemonstrationError",
    "IncrementalObserver",
    "ModelError",
    "ModelParams",
    "PedirlError",
    "TrajectoryModel",
    "TrajectorySet",
    "World",
    "WorldError",
    "batch_log_posterior",
    "build_model",
    "doing_log_policy",
    "enumerate_trajectories",
    "load_world",
    "value_iteration",
]
