"""The learner-judgments format: reading, writing, and one error line naming file and line per malformed row."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pedirl_ros.core.demonstrations import read_demonstrations
from pedirl_ros.core.errors import JudgmentError
from pedirl_ros.core.judgments import (
    Judgment,
    feature_safe,
    judgeable_features,
    read_judgments,
    write_judgments,
)
from pedirl_ros.core.world import load_world

DEMOS = Path(__file__).parents[1] / "data" / "demos" / "goal_included.jsonl"

GOOD = [
    {"participant": "L1", "demo": "p1-ooo", "condition": "showing", "question": "feature", "feature": "orange",
     "judgment": "safe", "confidence": 90},
    {"participant": "L1", "demo": "p1-ooo", "condition": "showing", "feature": "purple", "judgment": "dangerous",
     "confidence": 0, "trial": 1, "time_ms": 812.5, "plays": 2, "meta": {"browser": "x"}},
    {"participant": 7, "demo": "p2-ooo", "condition": "doing", "question": "reward", "judgment": "oxo",
     "confidence": 100},
    {"participant": "L2", "demo": "p2-ooo", "condition": "doing", "feature": "cyan", "judgment": "safe"},
]


def _write(tmp_path: Path, records: list, name: str = "j.jsonl") -> Path:
    path = tmp_path / name
    lines = ["# a comment", ""] + [r if isinstance(r, str) else json.dumps(r) for r in records]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_read_good_file_and_round_trip(tmp_path):
    demos = read_demonstrations(DEMOS)
    path = _write(tmp_path, GOOD)
    js = read_judgments(path, demos)
    assert [j.question for j in js] == ["feature", "feature", "reward", "feature"]
    assert js[0].source == f"{path}:3"
    assert js[1].confidence == 0.0 and js[1].trial == 1 and js[1].time_ms == 812.5 and js[1].plays == 2
    assert js[1].meta == {"browser": "x"}
    assert js[2].participant == "7" and js[2].feature is None and js[2].judgment == "oxo"
    assert js[3].confidence is None
    out = tmp_path / "out.jsonl"
    assert write_judgments(out, js) == 4
    again = read_judgments(out, demos)
    assert [(j.key, j.judgment, j.confidence, j.trial, j.time_ms, j.plays, j.meta) for j in again] == \
        [(j.key, j.judgment, j.confidence, j.trial, j.time_ms, j.plays, j.meta) for j in js]


def test_feature_safety_follows_the_world():
    world = load_world("exp2")
    assert judgeable_features(world) == ("orange", "purple", "cyan")
    assert feature_safe(world, "oxo", "orange") and not feature_safe(world, "oxo", "purple")
    assert feature_safe(world, "ooo", "cyan") and not feature_safe(world, "xxx", "cyan")


def test_judgment_record_checks_itself():
    with pytest.raises(ValueError, match="needs"):
        Judgment(participant="a", demo="d", condition="c", question="feature", judgment="safe")
    with pytest.raises(ValueError, match="question"):
        Judgment(participant="a", demo="d", condition="c", question="colour", judgment="safe")


BAD = [
    ({"demo": "nope"}, "field 'demo': unknown demonstration 'nope'"),
    ({"feature": "blue"}, "field 'feature': unknown feature 'blue' for world 'exp2'; valid: orange, purple, cyan"),
    ({"feature": "goal"}, "unknown feature 'goal'"),
    ({"confidence": 101}, "field 'confidence': expected a number in [0, 100], got 101"),
    ({"confidence": -1}, "field 'confidence': expected a number in [0, 100], got -1"),
    ({"confidence": "high"}, "field 'confidence': expected a number, got 'high'"),
    ({"judgment": "maybe"}, "field 'judgment': expected safe or dangerous"),
    ({"question": "reward", "feature": None, "judgment": "qqq"}, "field 'judgment': unknown hypothesis 'qqq'"),
    ({"question": "reward"}, "field 'feature': a reward question has no feature"),
    ({"question": "which"}, "field 'question': expected one of feature, reward"),
    ({"feature": None}, "field 'feature': missing"),
    ({"colour": "x"}, "field 'colour': unknown field"),
    ({"participant": None}, "field 'participant': expected a non-empty string"),
    ({"plays": -1}, "field 'plays': expected an integer >= 0"),
    ({"trial": 1.5}, "field 'trial': expected an integer >= 0"),
    ({"time_ms": -3}, "field 'time_ms': expected a number in [0, inf]"),
    ({"meta": [1]}, "field 'meta': expected an object"),
]


@pytest.mark.parametrize(("change", "message"), BAD)
def test_malformed_row_names_file_and_line(tmp_path, change, message):
    bad = {**GOOD[0], **change}
    bad = {k: v for k, v in bad.items() if v is not None or k == "participant"}
    path = _write(tmp_path, [GOOD[2], GOOD[3], bad])
    with pytest.raises(JudgmentError) as info:
        read_judgments(path, read_demonstrations(DEMOS))
    text = str(info.value)
    assert text.startswith(f"{path}:5: "), text
    assert message in text
    assert "\n" not in text


def test_missing_required_field(tmp_path):
    bad = {k: v for k, v in GOOD[0].items() if k != "condition"}
    path = _write(tmp_path, [bad])
    with pytest.raises(JudgmentError, match=r":3: field 'condition': missing required field"):
        read_judgments(path)


def test_duplicate_rows(tmp_path):
    same_key = {**GOOD[0], "judgment": "dangerous", "confidence": 10}
    path = _write(tmp_path, [GOOD[0], GOOD[1], same_key])
    with pytest.raises(JudgmentError) as info:
        read_judgments(path)
    assert str(info.value) == (f"{path}:5: duplicate judgment: participant 'L1', demonstration 'p1-ooo', "
                               f"feature 'orange' already answered at {path}:3")
    reward_twice = _write(tmp_path, [GOOD[2], GOOD[2]], "r.jsonl")
    with pytest.raises(JudgmentError, match=r"r.jsonl:4: duplicate judgment: .*the reward question"):
        read_judgments(reward_twice)


@pytest.mark.parametrize(("content", "message"), [
    ("{not json\n", ":1: invalid JSON"),
    ("[1, 2]\n", ":1: expected a JSON object per line, got list"),
    ("# only a comment\n", "no judgments in the file"),
    (b"\x00\x01\x02", "not a text"),
])
def test_unreadable_files(tmp_path, content, message):
    path = tmp_path / "j.jsonl"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    with pytest.raises(JudgmentError, match=message):
        read_judgments(path)
    with pytest.raises(JudgmentError, match="no such file"):
        read_judgments(tmp_path / "missing.jsonl")


def test_torn_last_line(tmp_path):
    """A last line cut mid-write (no newline) is skipped and reported when the caller asks; else an error."""
    path = tmp_path / "j.jsonl"
    path.write_text(json.dumps(GOOD[0]) + "\n" + '{"partic')
    notes: list[str] = []
    js = read_judgments(path, on_torn_tail=notes.append)
    assert len(js) == 1 and len(notes) == 1
    assert notes[0].startswith(f"{path}:2: skipped a torn last line (8 bytes")
    with pytest.raises(JudgmentError, match=r":2: invalid JSON"):
        read_judgments(path)
    path.write_text(json.dumps(GOOD[0]) + "\n" + '{"partic\n')  # complete line: a malformed file, not a torn write
    with pytest.raises(JudgmentError, match=r":2: invalid JSON"):
        read_judgments(path, on_torn_tail=notes.append)
    path.write_text('{"partic\n' + json.dumps(GOOD[0]))  # only the last line can be torn
    with pytest.raises(JudgmentError, match=r":1: invalid JSON"):
        read_judgments(path, on_torn_tail=notes.append)
