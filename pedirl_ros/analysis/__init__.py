"""Analyses over the core and the recordings: library functions returning rows, records and figure data
(no printing, no matplotlib); the command line, the demo and the study parse, call them and print.

- `replay`: one recorded episode re-observed offline and scored; `analyze`: `pedirl analyze`'s pipeline;
- `evaluate`: the observer x demonstrator table; `reproduce`: the paper's Experiments 1 and 2;
- `learners`, `comdem_learners`: learner judgments; `learners_report`: `pedirl learners` as one call;
- `bag_info`, `fit`, `plan`: what `pedirl bag info`, `fit` and `plan` compute and show;
- `foxglove`: layouts; `tables`: reading and writing tables.

The names below are loaded on first use.
"""

from pedirl_ros._exports import lazy_exports

_EXPORTS = {
    "AnalyzeOptions": "analyze",
    "analyze_recordings": "analyze",
    "analyze_episode": "replay",
    "evaluate_belief": "evaluate",
    "evaluate_model": "evaluate",
    "import_learners": "comdem_learners",
    "write_recording_layout": "foxglove",
    "read_table": "tables",
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
