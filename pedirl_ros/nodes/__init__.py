"""Thin rclpy adapters over the core: planner, observer, recorder (topics documented in msg_docs/).

The node classes below are loaded on first use (importing this package does not import rclpy).
"""

from pedirl_ros._exports import lazy_exports

_EXPORTS = {
    "ObserverNode": "observer",
    "PlannerNode": "planner",
    "RecorderNode": "recorder",
    "SimNode": "sim",
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
