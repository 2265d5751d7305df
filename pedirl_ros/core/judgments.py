"""Learner judgments: what people (or model observers) inferred from a demonstration; the file format.

One judgment per line, JSON lines (documented in docs/judgments.md)::

    {"participant": "L_0", "demo": "S50-xoo", "condition": "showing", "question": "feature",
     "feature": "orange", "judgment": "dangerous", "confidence": 100}
    {"participant": "q7", "demo": "S3-oxo", "condition": "doing", "question": "reward",
     "judgment": "oxo", "confidence": 60, "trial": 4, "time_ms": 5120, "plays": 2}

`demo` refers to a demonstration of a demonstrations file (docs/demonstrations.md): the demonstrator's
hypothesis, condition (showing/doing) and world come from there. `condition` is the learner's own
condition (what the learner was told about the demonstrator). A "feature" judgment says whether one
feature (tile type) of the world is safe or dangerous; a "reward" judgment names the hypothesis the
learner thinks was shown. Every problem raises JudgmentError naming the file and the line.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from pedirl_ros.core.demonstrations import Demonstration, WorldCache
from pedirl_ros.core.errors import JudgmentError, WorldError
from pedirl_ros.core.measures import colored_features
from pedirl_ros.core.safeload import check_record, load_json
from pedirl_ros.core.textfile import read_text, write_text_atomic
from pedirl_ros.core.world import World

QUESTIONS = ("feature", "reward")
FEATURE_ANSWERS = ("safe", "dangerous")
JSON_FIELDS = ("participant", "demo", "condition", "question", "feature", "judgment", "confidence",
               "trial", "time_ms", "plays", "meta")
REQUIRED = ("participant", "demo", "condition", "judgment")
CONFIDENCE_RANGE = (0.0, 100.0)


@dataclass(frozen=True)
class Judgment:
    """One answer of one learner about one demonstration.

    Fields:
        participant: the learner.
        demo: id of the demonstration seen (a `demo` of the demonstrations file).
        condition: the learner's condition label (e.g. what the learner was told: showing / doing).
        question: "feature" (is `feature` safe or dangerous?) or "reward" (which hypothesis was shown?).
        judgment: "safe" / "dangerous" for a feature question; a hypothesis name for a reward question.
        feature: the feature asked about (feature questions), else None.
        confidence: 0..100, how sure the learner was (None when not asked).
        trial: order of this judgment in the learner's session (0-based), or None.
        time_ms: response time in milliseconds, or None.
        plays: how many times the learner played the demonstration before answering, or None.
        meta: any other per-trial data, kept and written back, never interpreted.
        source: "file:line" of the record, for messages.
    """

    participant: str
    demo: str
    condition: str
    question: str
    judgment: str
    feature: str | None = None
    confidence: float | None = None
    trial: int | None = None
    time_ms: float | None = None
    plays: int | None = None
    meta: dict | None = None
    source: str = ""

    def __post_init__(self) -> None:
        if self.question not in QUESTIONS:
            raise ValueError(f"question: expected one of {QUESTIONS}, got {self.question!r}")
        if (self.question == "feature") != (self.feature is not None):
            raise ValueError(f"feature: a {self.question} question {'needs' if self.feature is None else 'has no'} "
                             "feature")

    @property
    def key(self) -> tuple[str, str, str, str]:
        """(participant, demo, question, feature or ""): at most one judgment per key in a file."""
        return self.participant, self.demo, self.question, self.feature or ""

    @property
    def judged_safe(self) -> bool:
        """For a feature question: the learner said "safe"."""
        return self.judgment == "safe"


CONDITION_MODES = {"showing": "showing", "show": "showing", "doing": "doing", "do": "doing"}
"""Condition labels read as a mode (demonstrator's or what a learner was told), case-insensitive."""


def condition_mode(label: str) -> str | None:
    """"showing" or "doing" for a label that names one (show, showing, do, doing), else None."""
    return CONDITION_MODES.get(label.strip().lower())


def judgeable_features(world: World) -> tuple[str, ...]:
    """Features a learner can be asked about: non-absorbing tile types whose reward differs by hypothesis."""
    return tuple(world.features[f] for f in colored_features(world))


def feature_safe(world: World, hypothesis: str, feature: str) -> bool:
    """Whether `feature` is safe under `hypothesis`: safe = entering it costs nothing (reward >= 0)."""
    return bool(world.feature_reward[world.hypothesis_index(hypothesis), world.features.index(feature)] >= 0)


def _err(where: str, field: str, message: str) -> JudgmentError:
    return JudgmentError(f"{where}: field {field!r}: {message}")


def _text(value: object, where: str, field: str) -> str:
    if isinstance(value, bool) or not isinstance(value, (str, int)) or str(value).strip() == "":
        raise _err(where, field, f"expected a non-empty string, got {value!r}")
    return str(value).strip()


def _optional_number(record: Mapping, field: str, where: str, low: float, high: float) -> float | None:
    value = record.get(field)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _err(where, field, f"expected a number, got {value!r}")
    if not low <= value <= high:
        raise _err(where, field, f"expected a number in [{low:g}, {high:g}], got {value!r}")
    return float(value)


def _optional_count(record: Mapping, field: str, where: str) -> int | None:
    value = record.get(field)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise _err(where, field, f"expected an integer >= 0, got {value!r}")
    return value


def parse_judgment(record: object, where: str) -> Judgment:
    """One judgment from a decoded JSON object; checks the fields on their own (not against demonstrations)."""
    record = check_record(record, where, JSON_FIELDS, REQUIRED, JudgmentError)
    question = record.get("question", "feature")
    if question not in QUESTIONS:
        raise _err(where, "question", f"expected one of {', '.join(QUESTIONS)}, got {question!r}")
    judgment = _text(record["judgment"], where, "judgment")
    feature = record.get("feature")
    if question == "feature":
        if feature is None:
            raise _err(where, "feature", "missing (a feature question names the feature judged)")
        feature = _text(feature, where, "feature")
        if judgment not in FEATURE_ANSWERS:
            raise _err(where, "judgment", f"expected {' or '.join(FEATURE_ANSWERS)} for a feature question, "
                       f"got {judgment!r}")
    elif feature is not None:
        raise _err(where, "feature", "a reward question has no feature (leave it out)")
    meta = record.get("meta")
    if meta is not None and not isinstance(meta, dict):
        raise _err(where, "meta", f"expected an object, got {type(meta).__name__}")
    return Judgment(
        participant=_text(record["participant"], where, "participant"),
        demo=_text(record["demo"], where, "demo"),
        condition=_text(record["condition"], where, "condition"),
        question=question,
        judgment=judgment,
        feature=feature,
        confidence=_optional_number(record, "confidence", where, *CONFIDENCE_RANGE),
        trial=_optional_count(record, "trial", where),
        time_ms=_optional_number(record, "time_ms", where, 0.0, math.inf),
        plays=_optional_count(record, "plays", where),
        meta=meta,
        source=where,
    )


def check_against(
    judgments: Sequence[Judgment], demonstrations: Sequence[Demonstration], worlds: WorldCache | None = None
) -> None:
    """Check each judgment's demonstration, feature and answer against the demonstrations it refers to."""
    worlds = worlds or WorldCache()
    by_id = {d.demo: d for d in demonstrations}
    world_of: dict[str, World] = {}
    features_of: dict[str, tuple[str, ...]] = {}
    for j in judgments:
        demo = by_id.get(j.demo)
        if demo is None:
            raise _err(j.source, "demo", f"unknown demonstration {j.demo!r} (not in the demonstrations file, "
                       f"which has {len(by_id)})")
        if demo.world not in world_of:
            try:
                world_of[demo.world] = worlds.get(demo.world)
            except WorldError as exc:
                raise _err(j.source, "demo", f"world of demonstration {j.demo!r}: {exc}") from None
            features_of[demo.world] = judgeable_features(world_of[demo.world])
        world = world_of[demo.world]
        if j.question == "feature":
            valid = features_of[demo.world]
            if j.feature not in valid:
                raise _err(j.source, "feature", f"unknown feature {j.feature!r} for world {world.name!r}; "
                           f"valid: {', '.join(valid)}")
        elif j.judgment not in world.hypotheses:
            raise _err(j.source, "judgment", f"unknown hypothesis {j.judgment!r} for world {world.name!r}; "
                       f"valid: {', '.join(world.hypotheses)}")


def read_judgments(
    path: str | os.PathLike,
    demonstrations: Sequence[Demonstration] | None = None,
    *,
    worlds: WorldCache | None = None,
    on_torn_tail: Callable[[str], None] | None = None,
) -> list[Judgment]:
    """Read a JSON-lines judgments file (blank lines and lines starting with # are skipped).

    With `demonstrations`, every judgment is also checked against the demonstration it refers to
    (`check_against`). A duplicate (participant, demo, question, feature) is an error.
    on_torn_tail: when given, a last line without a newline that is not valid JSON (a write still in
    progress, or cut by a crash, in a file a study server appends to) is skipped and reported to it as one
    message instead of being an error. Every other bad line is an error.
    """
    path = Path(path)
    text = read_text(path, JudgmentError, "judgments", encoding="utf-8-sig")
    lines = text.splitlines()
    torn_candidate = len(lines) if lines and not text.endswith(("\n", "\r")) else 0
    out: list[Judgment] = []
    seen: dict[tuple[str, str, str, str], str] = {}
    for lineno, line in enumerate(lines, start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        where = f"{path}:{lineno}"
        try:
            record = load_json(line, where, JudgmentError)
        except JudgmentError:
            if on_torn_tail is None or lineno != torn_candidate:
                raise
            on_torn_tail(f"{where}: skipped a torn last line ({len(line.encode())} bytes, no newline at its end: "
                         "a write in progress or cut by a crash)")
            continue
        j = parse_judgment(record, where)
        if j.key in seen:
            what = f"feature {j.feature!r}" if j.feature else "the reward question"
            raise JudgmentError(f"{where}: duplicate judgment: participant {j.participant!r}, demonstration "
                                f"{j.demo!r}, {what} already answered at {seen[j.key]}")
        seen[j.key] = where
        out.append(j)
    if not out:
        raise JudgmentError(f"{path}: no judgments in the file")
    if demonstrations is not None:
        check_against(out, demonstrations, worlds)
    return out


def judgment_record(j: Judgment) -> dict:
    """The JSON object of one judgment (fields left out when None), as `write_judgments` writes it."""
    record: dict = {"participant": j.participant, "demo": j.demo, "condition": j.condition,
                    "question": j.question}
    if j.feature is not None:
        record["feature"] = j.feature
    record["judgment"] = j.judgment
    for name in ("confidence", "trial", "time_ms", "plays", "meta"):
        value = getattr(j, name)
        if value is not None:
            record[name] = int(value) if isinstance(value, float) and value.is_integer() else value
    return record


def write_judgments(path: str | os.PathLike, judgments: Iterable[Judgment]) -> int:
    """Write judgments as JSON lines; returns the count."""
    p = Path(path)
    lines = [json.dumps(judgment_record(j), separators=(", ", ": ")) for j in judgments]
    write_text_atomic(p, "".join(line + "\n" for line in lines), make_folders=True)
    return len(lines)
