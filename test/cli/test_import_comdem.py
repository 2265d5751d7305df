"""`pedirl import comdem`: the comdem-data-code DataFrame layout, written here from synthetic rows (the real
file is never copied into the tests), converted to our demonstrations format; hostile and malformed pickles
are refused with one line."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys

import pytest

from pedirl_ros.cli.main import main
from pedirl_ros.core.demonstrations import read_demonstrations
from pedirl_ros.core.world import load_world

pd = pytest.importorskip("pandas")

# Synthetic demonstrations in the repository's layout: ((x, y), action) steps, the last action enters the goal.
ROWS = [
    ("do", "S1", "ooo", [((0, 2), ">"), ((1, 2), ">"), ((2, 2), ">"), ((3, 2), ">"), ((4, 2), ">")]),
    ("show", "S2", "oxo", [((0, 2), ">"), ((1, 2), "v"), ((1, 1), "^"), ((1, 2), ">"), ((2, 2), ">"),
                           ((3, 2), ">"), ((4, 2), ">")]),
    ("show", "S2", "oxo", [((0, 2), ">"), ((1, 2), ">"), ((2, 2), ">"), ((3, 2), ">"), ((4, 2), ">")]),
]


def _frame(rows=ROWS):
    return pd.DataFrame(rows, columns=["cond", "participant", "rf", "traj"])


def _write(path, obj):
    with open(path, "wb") as f:
        pickle.dump(obj, f, protocol=4)
    return path


def test_import_converts_every_row(tmp_path, capsys):
    src = _write(tmp_path / "exp1-demon_trajs.pd.pkl", _frame())
    out = tmp_path / "human.jsonl"
    assert main(["import", "comdem", str(src), "--out", str(out)]) == 0
    assert "wrote 3 demonstrations (do 1, show 2; 2 participants)" in capsys.readouterr().out
    demos = read_demonstrations(out)
    world = load_world("exp2")
    assert [d.demo for d in demos] == ["S1-ooo", "S2-oxo", "S2-oxo-2"]
    assert [d.condition for d in demos] == ["do", "show", "show"]
    assert [d.action_string for d in demos] == [">>>>>", ">v^>>>>", ">>>>>"]
    assert world.cell(int(demos[1].states[-1])) == (5, 2) and world.absorbing[demos[1].states[-1]]
    assert [world.cell(int(s)) for s in demos[1].states[:3]] == [(0, 2), (1, 2), (1, 1)]


class _Evil:
    def __reduce__(self):
        return (os.system, ("touch EVIL_MARKER",))


@pytest.mark.parametrize("payload, message", [
    (_Evil(), "refusing to load"),
    ({"not": "a frame"}, "expected a pandas DataFrame"),
])
def test_hostile_or_foreign_pickles_are_refused(tmp_path, payload, message, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    src = _write(tmp_path / "bad.pkl", payload)
    assert main(["import", "comdem", str(src), "--out", str(tmp_path / "o.jsonl")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (tmp_path / "EVIL_MARKER").exists() and not (tmp_path / "o.jsonl").exists()


@pytest.mark.parametrize("rows, message", [
    ([("maybe", "S1", "ooo", ROWS[0][3])], "field 'cond'"),
    ([("do", "S1", "qqq", ROWS[0][3])], "unknown hypothesis 'qqq'"),
    ([("do", "S1", "ooo", [((0, 2), ">"), ((2, 2), ">")])], "row 0: field 'traj[1]'"),
    ([("do", "S1", "ooo", [((0, 2), ">"), ((1, 2), ">")])], "not in an absorbing cell"),
    ([("do", "S1", "ooo", [(0, 2, ">")])], "field 'traj[0]'"),
])
def test_bad_rows_name_row_and_field(tmp_path, rows, message, capsys):
    src = _write(tmp_path / "bad.pkl", _frame(rows))
    assert main(["import", "comdem", str(src), "--out", str(tmp_path / "o.jsonl")]) == 2
    assert message in capsys.readouterr().err


def test_truncated_and_missing_files(tmp_path, capsys):
    src = _write(tmp_path / "t.pkl", _frame())
    src.write_bytes(src.read_bytes()[:100])
    assert main(["import", "comdem", str(src), "--out", str(tmp_path / "o.jsonl")]) == 2
    assert main(["import", "comdem", str(tmp_path / "nope.pkl"), "--out", str(tmp_path / "o.jsonl")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all("error:" in line for line in err)


def test_the_cli_does_not_import_pandas_until_a_file_is_read():
    code = "import sys; from pedirl_ros.cli.main import build_parser; build_parser(); print('pandas' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"
