"""The demonstrations file format: both endings, both encodings, round trips, and errors that name file, line, field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pedirl_ros.core.demonstrations import (
    WorldCache,
    demonstration_from_states,
    read_demonstrations,
    write_demonstrations,
)
from pedirl_ros.core.errors import DemonstrationError
from pedirl_ros.core.world import load_world

DATA = Path(__file__).parents[1] / "data" / "demos"


def _key(demos):
    return [(d.demo, d.hypothesis, d.condition, d.participant, d.states.tolist(), d.actions.tolist()) for d in demos]


def test_both_endings_and_encodings_agree():
    a = read_demonstrations(DATA / "goal_included.jsonl")
    b = read_demonstrations(DATA / "last_action.jsonl")
    c = read_demonstrations(DATA / "goal_included.csv")
    assert _key(a) == _key(b) == _key(c)
    world = load_world("exp2")
    first = a[0]
    assert first.action_string == ">>>>>"
    assert [world.cell(s) for s in first.states] == [(0, 2), (1, 2), (2, 2), (3, 2), (4, 2), (5, 2)]
    assert world.absorbing[first.states[-1]]
    assert a[1].action_string == ">v^>>>>"


@pytest.mark.parametrize("suffix", [".jsonl", ".csv"])
def test_round_trip(tmp_path, suffix):
    demos = read_demonstrations(DATA / "goal_included.jsonl")
    out = tmp_path / f"demos{suffix}"
    assert write_demonstrations(out, demos, WorldCache()) == len(demos)
    assert _key(read_demonstrations(out)) == _key(demos)


def test_demonstration_from_states_rejects_jumps():
    world = load_world("exp2")
    ok = demonstration_from_states(world, [world.state((0, 2)), world.state((1, 2))], demo="d", hypothesis="ooo",
                                   condition="do", participant="p")
    assert ok.action_string == ">"
    with pytest.raises(ValueError, match="not one move"):
        demonstration_from_states(world, [world.state((0, 2)), world.state((2, 2))], demo="d", hypothesis="ooo",
                                  condition="do", participant="p")


GOOD = '"world": "exp2", "hypothesis": "ooo", "condition": "do", "participant": "p1"'


@pytest.mark.parametrize(("line", "field", "words"), [
    ('{' + GOOD + ', "steps": [[0, 2, ">"], [2, 2, ">"], [3, 2]]}', "steps[1]", "does not follow"),
    ('{' + GOOD + ', "steps": [[0, 2, "x"], [1, 2]]}', "steps[0]", "expected one of"),
    ('{' + GOOD + ', "steps": [[0, 2, "<"]]}', "steps[0]", "not available"),
    ('{' + GOOD + ', "steps": [[0, 2, ">"], [1, 2]]}', "steps[1]", "not in an absorbing cell"),
    ('{' + GOOD + ', "steps": [[9, 9, ">"]]}', "steps[0]", "not a free cell"),
    ('{' + GOOD + ', "steps": [[0, 2], [1, 2, ">"]]}', "steps[0]", "missing action"),
    ('{' + GOOD + ', "steps": [[0, "a", ">"]]}', "steps[0].y", "expected an integer"),
    ('{' + GOOD + ', "steps": "0,2"}', "steps", "expected a list"),
    ('{' + GOOD + ', "steps": []}', "steps", "at least one step"),
    ('{"world": "exp2", "hypothesis": "zzz", "condition": "do", "participant": "p1", "steps": [[4, 2, ">"]]}',
     "hypothesis", "unknown hypothesis"),
    ('{"world": "nowhere", "hypothesis": "ooo", "condition": "do", "participant": "p1", "steps": [[4, 2, ">"]]}',
     "world", "unknown world"),
    ('{"world": "exp2", "hypothesis": "ooo", "participant": "p1", "steps": [[4, 2, ">"]]}', "condition",
     "missing required field"),
    ('{' + GOOD + ', "steps": [[4, 2, ">"]], "colour": 1}', "colour", "unknown field"),
    ('{' + GOOD + ', "steps": [[4, 2, ">"], [5, 2, "<"]]}', "steps[1]", "absorbing"),
])
def test_jsonl_errors_name_file_line_field(tmp_path, line, field, words):
    path = tmp_path / "bad.jsonl"
    path.write_text('{' + GOOD + ', "steps": [[4, 2, ">"]]}\n\n' + line + "\n")
    with pytest.raises(DemonstrationError) as info:
        read_demonstrations(path)
    message = str(info.value)
    assert message.startswith(f"{path}:3: field {field!r}:"), message
    assert words in message


def test_jsonl_invalid_json_and_duplicates(tmp_path):
    path = tmp_path / "bad.jsonl"
    path.write_text("{not json}\n")
    with pytest.raises(DemonstrationError, match=r"bad.jsonl:1: invalid JSON"):
        read_demonstrations(path)
    line = '{"demo": "a", ' + GOOD + ', "steps": [[4, 2, ">"]]}\n'
    path.write_text(line + line)
    with pytest.raises(DemonstrationError, match=r"bad.jsonl:2: field 'demo': duplicate"):
        read_demonstrations(path)


HEADER = "demo,world,hypothesis,condition,participant,step,x,y,action\n"


@pytest.mark.parametrize(("rows", "where", "words"), [
    ("a,exp2,ooo,do,p,0,0,2,>\na,exp2,ooo,do,p,1,2,2,\n", ":3: field 'x,y,action'", "does not follow"),
    ("a,exp2,ooo,do,p,0,0,2,>\na,exp2,ooo,do,p,2,1,2,>\n", ":3: field 'step'", "expected 1"),
    ("a,exp2,ooo,do,p,0,0,2,>\na,exp2,oxo,do,p,1,1,2,>\n", ":3: field 'hypothesis'", "differs"),
    ("a,exp2,ooo,do,p,0,4,2,>\nb,exp2,ooo,do,p,0,4,2,>\na,exp2,ooo,do,p,0,4,2,>\n", ":4: field 'demo'",
     "not consecutive"),
    ("a,exp2,ooo,do,p,0,4,two,>\n", ":2: field 'y'", "expected an integer"),
    ("a,exp2,ooo,do,p,0,4,2\n", ":2:", "expected 9 columns"),
])
def test_csv_errors_name_file_line_field(tmp_path, rows, where, words):
    path = tmp_path / "bad.csv"
    path.write_text(HEADER + rows)
    with pytest.raises(DemonstrationError) as info:
        read_demonstrations(path)
    message = str(info.value)
    assert message.startswith(f"{path}{where}"), message
    assert words in message


def test_csv_header_and_format_errors(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("demo,world\n")
    with pytest.raises(DemonstrationError, match="missing column 'hypothesis'"):
        read_demonstrations(path)
    path.write_text("")
    with pytest.raises(DemonstrationError, match="empty file"):
        read_demonstrations(path)
    with pytest.raises(DemonstrationError, match="unknown demonstrations format"):
        read_demonstrations(tmp_path / "demos.txt")
    with pytest.raises(DemonstrationError, match="no such file"):
        read_demonstrations(tmp_path / "missing.jsonl")


def test_allow_incomplete(tmp_path):
    path = tmp_path / "cut.jsonl"
    path.write_text('{' + GOOD + ', "steps": [[0, 2, ">"], [1, 2]]}\n')
    (d,) = read_demonstrations(path, allow_incomplete=True)
    assert d.n_steps == 1 and d.states.tolist() == [load_world("exp2").state(c) for c in [(0, 2), (1, 2)]]
    assert np.array_equal(d.actions, [3])
