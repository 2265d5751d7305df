"""Analyses over the core: library functions returning rows and figure data (no printing, no matplotlib).

The names below are loaded on first use.
"""

from pedirl_ros._exports import lazy_exports

_EXPORTS = {
    "AnalyzeOptions": "analyze",
    "analyze_recordings": "analyze",
    "evaluate_belief": "evaluate",
    "evaluate_model": "evaluate",
    "import_learners": "comdem_learners",
    "write_recording_layout": "foxglove",
    "read_table": "tables",
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
