"""`pedirl study report`: participants started and completed per condition, read without changing anything."""

from __future__ import annotations

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.study.store import StudyStore
from pedirl_ros.study.studyfile import Study


def progress_table(study: Study, store: StudyStore) -> str:
    """One row per condition: told, trials per participant, started, completed, judgments."""
    counts: dict[str, int] = {}
    for p in store.participants.values():
        counts[p.condition] = counts.get(p.condition, 0) + p.answered
    rows = []
    for c in study.conditions:
        started, done = store.progress()[c.name]
        rows.append([c.name, c.told or "-", str(c.trials_per_participant), str(started), str(done),
                     str(counts.get(c.name, 0))])
    return format_table(["condition", "told", "trials each", "started", "completed", "trials answered"], rows)
