"""Studies with people: show demonstrations in a browser and record what participants learn.

- `studyfile`: the study file (YAML) and the trials it defines, from a demonstrations file or a recording;
- `design`: condition assignment and counterbalanced trial orders;
- `store`: the durable data files (participants, judgments), resumed after a crash;
- `app`: the web application (Starlette; the only module here that imports the web framework);
- `report`: progress per condition.

Format: docs/study.md.
"""

from pedirl_ros._exports import lazy_exports

_EXPORTS = {
    "Study": "studyfile",
    "load_study": "studyfile",
    "StudyStore": "store",
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
