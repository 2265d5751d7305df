"""`pedirl import comdem-learners`: a synthetic table in the public file's columns -> learner judgments."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from pedirl_ros.analysis.comdem_learners import COLUMNS
from pedirl_ros.cli.main import main
from pedirl_ros.core.demonstrations import demonstration_from_states, write_demonstrations
from pedirl_ros.core.judgments import feature_safe, read_judgments
from pedirl_ros.core.world import load_world

WORLD = load_world("exp2")
COLORS = {"orange": "orange", "purple": "purple", "blue": "cyan"}


def _row(i: int, teacher: int, rf: str, t_inst: str, learner: int, l_inst: str, color: str, said: str,
         conf: int) -> dict:
    truth = "safe" if feature_safe(WORLD, rf, COLORS[color]) else "dangerous"
    correct = said == truth
    return {"": i, "teacher_inst": t_inst, "teacher_id": f"s_{teacher}", "learner_inst": l_inst,
            "workerid": f"L_{learner}", "rf": rf, "color": color, "safe_dangerous": said, "confidence": conf,
            "true_value": truth, "correct": correct, "correct_confidence": float(conf) if correct else "",
            "incorrect_confidence": "" if correct else float(conf),
            "n_safe_colors": sum(feature_safe(WORLD, rf, f) for f in COLORS.values()), "safe": said == "safe",
            "match_inst": f"{t_inst}-{l_inst}"}


def synthetic_rows() -> list[dict]:
    rows = []
    plan = [(3, "oxo", "showing", 0, "doing"), (3, "oxo", "showing", 1, "showing"), (4, "xxx", "doing", 2, "doing")]
    for teacher, rf, t_inst, learner, l_inst in plan:
        for k, color in enumerate(COLORS):
            rows.append(_row(len(rows), teacher, rf, t_inst, learner, l_inst, color,
                             "safe" if (learner + k) % 2 else "dangerous", 10 * (learner + k)))
    return rows


def _write_csv(path: Path, rows: list[dict]) -> Path:
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=["", *COLUMNS])
        writer.writeheader()
        writer.writerows(rows)
    return path


def _demos(tmp_path: Path) -> Path:
    straight = [WORLD.state((x, 2)) for x in range(6)]
    demos = [demonstration_from_states(WORLD, straight, demo="d-3-oxo", hypothesis="oxo", condition="show",
                                       participant="S3"),
             demonstration_from_states(WORLD, straight, demo="d-4-xxx", hypothesis="xxx", condition="do",
                                       participant="S4")]
    path = tmp_path / "demos.jsonl"
    write_demonstrations(path, demos, {"exp2": WORLD})
    return path


def test_import_default_ids(tmp_path, capsys):
    src = _write_csv(tmp_path / "trials.csv", synthetic_rows())
    out = tmp_path / "j.jsonl"
    assert main(["import", "comdem-learners", str(src), "--out", str(out)]) == 0
    assert "wrote 9 judgments by 3 learners of 2 demonstrations" in capsys.readouterr().out
    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert records[0] == {"participant": "L_0", "demo": "S3-oxo", "condition": "doing", "question": "feature",
                          "feature": "orange", "judgment": "dangerous", "confidence": 0}
    assert [r["feature"] for r in records[:3]] == ["orange", "purple", "cyan"]
    assert {r["demo"] for r in records} == {"S3-oxo", "S4-xxx"}


def test_import_against_demonstrations(tmp_path, capsys):
    src = _write_csv(tmp_path / "trials.csv", synthetic_rows())
    demos = _demos(tmp_path)
    out = tmp_path / "j.jsonl"
    assert main(["import", "comdem-learners", str(src), "--demonstrations", str(demos), "--out", str(out)]) == 0
    from pedirl_ros.core.demonstrations import read_demonstrations
    js = read_judgments(out, read_demonstrations(demos))
    assert [j.demo for j in js] == ["d-3-oxo"] * 6 + ["d-4-xxx"] * 3
    assert [j.condition for j in js[:4]] == ["doing", "doing", "doing", "showing"]


def test_import_pickle(tmp_path):
    pd = pytest.importorskip("pandas")
    rows = synthetic_rows()
    frame = pd.DataFrame([{k: v for k, v in r.items() if k} for r in rows])
    for column in ("correct_confidence", "incorrect_confidence"):
        frame[column] = pd.to_numeric(frame[column].replace("", float("nan")))
    frame.to_pickle(tmp_path / "trials.pd.pkl")
    _write_csv(tmp_path / "trials.csv", rows)
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    assert main(["import", "comdem-learners", str(tmp_path / "trials.pd.pkl"), "--out", str(a)]) == 0
    assert main(["import", "comdem-learners", str(tmp_path / "trials.csv"), "--out", str(b)]) == 0
    assert a.read_text() == b.read_text()


@pytest.mark.parametrize(("row", "change", "message"), [
    (4, {"true_value": "safe"}, "column 'true_value': 'safe', but purple is dangerous under 'oxo'"),
    (2, {"correct": "True"}, "column 'correct'"),
    (5, {"confidence": 130}, "column 'confidence': expected 0-100, got '130'"),
    (0, {"color": "green"}, "column 'color': expected one of orange, purple, blue, got 'green'"),
    (6, {"rf": "xqx"}, "column 'rf': unknown reward code 'xqx'"),
    (1, {"safe": "False"}, "column 'safe'"),
    (3, {"match_inst": "doing-doing"}, "column 'match_inst'"),
    (7, {"n_safe_colors": 2}, "column 'n_safe_colors'"),
])
def test_import_malformed_rows(tmp_path, capsys, row, change, message):
    rows = synthetic_rows()
    rows[row].update(change)
    src = _write_csv(tmp_path / "trials.csv", rows)
    out = tmp_path / "j.jsonl"
    assert main(["import", "comdem-learners", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"pedirl import: error: {src}:{row + 2}: ")
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_import_duplicates_and_unknown_teacher(tmp_path, capsys):
    rows = synthetic_rows()
    rows.append({**rows[0], "": 99})
    src = _write_csv(tmp_path / "trials.csv", rows)
    assert main(["import", "comdem-learners", str(src), "--out", str(tmp_path / "j.jsonl")]) == 2
    assert f"{src}:11: duplicate row: learner 'L_0' judged orange of 'S3-oxo' already at {src}:2" in \
        capsys.readouterr().err
    rows = synthetic_rows()
    rows[0]["teacher_id"] = "s_9"
    src = _write_csv(tmp_path / "trials.csv", rows)
    code = main(["import", "comdem-learners", str(src), "--demonstrations", str(_demos(tmp_path)),
                 "--out", str(tmp_path / "j.jsonl")])
    assert code == 2
    assert "no demonstration of 'oxo' by 's_9'" in capsys.readouterr().err


def test_import_bad_files(tmp_path, capsys):
    assert main(["import", "comdem-learners", str(tmp_path / "none.csv"), "--out", str(tmp_path / "j.jsonl")]) == 2
    assert "no such file" in capsys.readouterr().err
    (tmp_path / "cols.csv").write_text("a,b\n1,2\n")
    assert main(["import", "comdem-learners", str(tmp_path / "cols.csv"), "--out", str(tmp_path / "j.jsonl")]) == 2
    assert "missing column 'teacher_inst'" in capsys.readouterr().err
    (tmp_path / "x.txt").write_text("a,b\n1,2\n")
    assert main(["import", "comdem-learners", str(tmp_path / "x.txt"), "--out", str(tmp_path / "j.jsonl")]) == 2
    assert "unknown table format '.txt'" in capsys.readouterr().err


def test_import_refuses_an_ambiguous_demonstration(tmp_path, capsys):
    """Two demonstrations of one reward by one demonstrator: a learner row cannot say which it saw."""
    demos_path = _demos(tmp_path)
    lines = demos_path.read_text().splitlines()
    lines.append(lines[0].replace('"d-3-oxo"', '"d-3-oxo-2"'))
    demos_path.write_text("\n".join(lines) + "\n")
    src = _write_csv(tmp_path / "trials.csv", synthetic_rows())
    code = main(["import", "comdem-learners", str(src), "--demonstrations", str(demos_path),
                 "--out", str(tmp_path / "j.jsonl")])
    assert code == 2
    err = capsys.readouterr().err
    assert f"{src}:2: column 'teacher_id': 's_3' has 2 demonstrations of 'oxo'" in err and "d-3-oxo, d-3-oxo-2" in err
