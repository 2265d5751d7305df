"""The `pedirl` command line: one module per subcommand; never imports rclpy."""

from pedirl_ros._exports import lazy_exports

_EXPORTS = {"main": "main"}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
