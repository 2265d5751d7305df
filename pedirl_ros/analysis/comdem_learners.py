"""The public learner data of Ho et al. (markkho/comdem-data-code, `exp1L-trials.csv` / `.pd.pkl`) as judgments.

Our reading of the columns (one row per learner x colour; checked row by row on import):

- (unnamed first CSV column / pickle index): row number.
- `teacher_id`: the demonstrator, `s_N` = participant `SN` of the demonstrations file `exp1-demon_trajs`.
- `teacher_inst`: the demonstrator's instruction, `showing` or `doing` (that file's `cond` show/do).
- `rf`: the demonstrator's reward code over (orange, purple, blue), `x` dangerous: the exp2 hypothesis of
  the same name. (`teacher_id`, `rf`) is one demonstration.
- `workerid`: the learner, `L_N`; each learner saw one demonstration and judged its three colours.
- `learner_inst`: what the learner was told the demonstrator was doing, `showing` or `doing`.
- `color`: the colour judged: `orange`, `purple`, `blue` (the exp2 world calls blue `cyan`).
- `safe_dangerous`: the judgment; `confidence`: 0-100.
- derived, checked and not kept: `true_value` (the colour's truth under `rf`), `correct` (judgment ==
  truth), `correct_confidence` / `incorrect_confidence` (the confidence in the column of its
  correctness), `n_safe_colors` (safe colours of `rf`), `safe` (the *learner said* safe, not the truth),
  `match_inst` (`teacher_inst-learner_inst`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

from pedirl_ros.analysis.tables import read_table
from pedirl_ros.core.demonstrations import Demonstration
from pedirl_ros.core.errors import JudgmentError
from pedirl_ros.core.judgments import Judgment, condition_mode, feature_safe
from pedirl_ros.core.world import World

COLUMNS = ("teacher_inst", "teacher_id", "learner_inst", "workerid", "rf", "color", "safe_dangerous",
           "confidence", "true_value", "correct", "correct_confidence", "incorrect_confidence", "n_safe_colors",
           "safe", "match_inst")
COLOR_FEATURE = {"orange": "orange", "purple": "purple", "blue": "cyan"}


def demonstrator_key(participant: str) -> str:
    """A demonstrator id normalised for matching: `s_50`, `S50`, `s50` all give `s50`."""
    return re.sub(r"[^0-9a-z]", "", participant.lower())


def default_demo_id(teacher_id: str, rf: str) -> str:
    """The demonstration id used when no demonstrations file is given: `s_50`, `xoo` -> `S50-xoo`."""
    return f"S{demonstrator_key(teacher_id).lstrip('s')}-{rf}"


def _number(text: str, where: str, column: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise JudgmentError(f"{where}: column {column!r}: expected a number, got {text!r}") from None


def _bool(text: str, where: str, column: str) -> bool:
    if text not in ("True", "False", "true", "false", "1", "0"):
        raise JudgmentError(f"{where}: column {column!r}: expected True or False, got {text!r}")
    return text in ("True", "true", "1")


def _check(ok: bool, where: str, column: str, message: str) -> None:
    if not ok:
        raise JudgmentError(f"{where}: column {column!r}: {message}")


def convert_rows(
    rows: Sequence[tuple[str, dict[str, str]]],
    world: World,
    demonstrations: Sequence[Demonstration] | None = None,
) -> list[Judgment]:
    """Judgments from the rows of exp1L-trials (see the module docstring for the columns).

    With `demonstrations` each (teacher_id, rf) is looked up there by participant and hypothesis (and its
    condition checked against teacher_inst); without, the demonstration id is `default_demo_id`.
    """
    by_key: dict[tuple[str, str], Demonstration] = {}
    ambiguous: dict[tuple[str, str], list[str]] = {}
    for d in demonstrations or ():
        key = (demonstrator_key(d.participant), d.hypothesis)
        if key in by_key:
            ambiguous.setdefault(key, [by_key[key].demo]).append(d.demo)
        by_key.setdefault(key, d)
    out: list[Judgment] = []
    seen: dict[tuple[str, str, str, str], str] = {}
    for where, row in rows:
        teacher, rf, color = row["teacher_id"], row["rf"], row["color"]
        _check(rf in world.hypotheses, where, "rf", f"unknown reward code {rf!r}; expected one of "
               f"{', '.join(world.hypotheses)}")
        _check(color in COLOR_FEATURE, where, "color", f"expected one of {', '.join(COLOR_FEATURE)}, got {color!r}")
        feature = COLOR_FEATURE[color]
        _check(row["safe_dangerous"] in ("safe", "dangerous"), where, "safe_dangerous",
               f"expected safe or dangerous, got {row['safe_dangerous']!r}")
        for column in ("teacher_inst", "learner_inst"):
            _check(row[column] in ("showing", "doing"), where, column,
                   f"expected showing or doing, got {row[column]!r}")
        _check(bool(teacher) and bool(row["workerid"]), where, "teacher_id/workerid", "empty")
        confidence = _number(row["confidence"], where, "confidence")
        _check(0 <= confidence <= 100, where, "confidence", f"expected 0-100, got {row['confidence']!r}")
        truth = "safe" if feature_safe(world, rf, feature) else "dangerous"
        said_safe = row["safe_dangerous"] == "safe"
        correct = row["safe_dangerous"] == truth
        _check(row["true_value"] == truth, where, "true_value",
               f"{row['true_value']!r}, but {color} is {truth} under {rf!r} in world {world.name!r}")
        _check(_bool(row["correct"], where, "correct") == correct, where, "correct",
               f"{row['correct']!r} does not match the judgment {row['safe_dangerous']!r} and the truth {truth!r}")
        _check(_bool(row["safe"], where, "safe") == said_safe, where, "safe",
               f"{row['safe']!r} does not match the judgment {row['safe_dangerous']!r}")
        _check(row["match_inst"] == f"{row['teacher_inst']}-{row['learner_inst']}", where, "match_inst",
               f"{row['match_inst']!r} is not teacher_inst-learner_inst")
        right, wrong = ("correct_confidence", "incorrect_confidence") if correct else \
            ("incorrect_confidence", "correct_confidence")
        _check(row[wrong] == "" and _number(row[right], where, right) == confidence, where, right,
               f"expected the confidence {row['confidence']} here and nothing in {wrong!r}")
        n_safe = sum(feature_safe(world, rf, f) for f in COLOR_FEATURE.values())
        _check(_number(row["n_safe_colors"], where, "n_safe_colors") == n_safe, where, "n_safe_colors",
               f"{row['n_safe_colors']!r}, but {rf!r} has {n_safe} safe colours")
        if demonstrations is not None:
            key = (demonstrator_key(teacher), rf)
            _check(key not in ambiguous, where, "teacher_id", f"{teacher!r} has {len(ambiguous.get(key, []))} "
                   f"demonstrations of {rf!r} in the demonstrations file ({', '.join(ambiguous.get(key, []))}): "
                   "cannot tell which one the learner saw")
            demo = by_key.get(key)
            _check(demo is not None, where, "teacher_id", f"no demonstration of {rf!r} by {teacher!r} "
                   f"(participant {default_demo_id(teacher, rf).split('-')[0]!r}) in the demonstrations file")
            assert demo is not None
            label = condition_mode(demo.condition)
            _check(label == row["teacher_inst"], where, "teacher_inst",
                   f"{row['teacher_inst']!r}, but demonstration {demo.demo!r} has condition {demo.condition!r}")
            demo_id = demo.demo
        else:
            demo_id = default_demo_id(teacher, rf)
        j = Judgment(participant=row["workerid"], demo=demo_id, condition=row["learner_inst"], question="feature",
                     feature=feature, judgment=row["safe_dangerous"], confidence=confidence, source=where)
        if j.key in seen:
            raise JudgmentError(f"{where}: duplicate row: learner {j.participant!r} judged {color} of "
                                f"{demo_id!r} already at {seen[j.key]}")
        seen[j.key] = where
        out.append(j)
    return out


def import_learners(
    path: str | Path, world: World, demonstrations: Sequence[Demonstration] | None = None
) -> list[Judgment]:
    """Read exp1L-trials (.csv, or .pd.pkl with pandas) and convert it (`convert_rows`)."""
    path = Path(path)
    header, rows = read_table(path, JudgmentError, "learner trials")
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise JudgmentError(f"{path}: missing column {missing[0]!r}; expected the columns of exp1L-trials: "
                            f"{', '.join(COLUMNS)}")
    if not rows:
        raise JudgmentError(f"{path}: no rows")
    return convert_rows(rows, world, demonstrations)
