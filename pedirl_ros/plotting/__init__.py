"""Figures with matplotlib (the only package that imports it); loaded on first use."""

from pedirl_ros._exports import lazy_exports

_EXPORTS = {
    "plot_episode": "episode",
    "draw_path": "gridworld",
    "draw_world": "gridworld",
    "learners_figure": "learners",
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
