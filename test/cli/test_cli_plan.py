"""`pedirl plan` and `pedirl worlds`: output, JSON fields and one-line errors with exit code 2."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from itertools import pairwise
from pathlib import Path

import pytest

from pedirl_ros.cli.main import main


def run_cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pedirl_ros.cli.main", *argv], capture_output=True, text=True,
                          timeout=120)


def test_plan_json_fields(capsys: pytest.CaptureFixture) -> None:
    assert main(["plan", "--world", "exp2", "--reward", "oxo", "--mode", "showing", "--lmax", "9", "--top", "5",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["world"] == "exp2" and report["reward"] == "oxo" and report["mode"] == "showing"
    assert report["n_trajectories"] == 1028
    rows = report["trajectories"]
    assert [r["rank"] for r in rows] == [1, 2, 3, 4, 5]
    assert all(a["p"] >= b["p"] for a, b in pairwise(rows))
    for r in rows:
        assert len(r["actions"]) == r["length"] == len(r["cells"]) - 1
        assert r["cells"][0] == [0, 2] and r["cells"][-1] == [5, 2]
        assert set(r["actions"]) <= set("^v<>")
        assert math.isclose(r["p"], r["p_showing"])
        assert 0 < r["posterior_true"] <= 1


def test_plan_table_and_sampling(capsys: pytest.CaptureFixture) -> None:
    assert main(["plan", "--reward", "xxo", "--mode", "doing", "--top", "3"]) == 0
    out = capsys.readouterr().out
    assert "P_doing(j|R)" in out and ">>>>>" in out
    assert main(["plan", "--reward", "xxo", "--sample", "3", "--seed", "4", "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    assert main(["plan", "--reward", "xxo", "--sample", "3", "--seed", "4", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == first


def test_user_world_file_works_like_a_shipped_one(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "mine.yaml"
    path.write_text('grid: |\n  . . g\n  s . .\nlegend:\n  ".": white\n  s: white\n'
                    "  g: {feature: goal, absorbing: true}\nstart: [0, 0]\nrewards: {goal: 1}\n"
                    "hypotheses: {only: {}}\n")
    assert main(["plan", "--world", str(path), "--reward", "only", "--lmax", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["world"] == "mine"
    assert {r["actions"] for r in report["trajectories"]} == {">>^", ">^>", "^>>"}


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["plan", "--world", "nope", "--reward", "ooo"], "unknown world 'nope'"),
        (["plan", "--reward", "abc"], "unknown hypothesis 'abc'"),
        (["plan", "--reward", "ooo", "--lambda", "0"], "lambda"),
        (["plan", "--reward", "ooo", "--lambda", "-1"], "lambda"),
        (["plan", "--reward", "ooo", "--lmax", "0"], "l_max"),
        (["plan", "--reward", "ooo", "--pmin", "1"], "p_min"),
        (["plan", "--reward", "ooo", "--pmin", "-0.5"], "p_min"),
        (["plan", "--reward", "ooo", "--lmax", "3", "--planner", "exact"], "no trajectory"),
        (["plan", "--reward", "ooo", "--lambda", "x"], "invalid float value"),
        (["plan", "--world", "test/does-not-exist.yaml", "--reward", "ooo"], "no such world file"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv: list[str], needle: str) -> None:
    proc = run_cli(*argv)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert needle in lines[0]


def test_malformed_world_file_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "ragged.yaml"
    path.write_text('grid: |\n  . . g\n  s .\nlegend: {".": white, s: white, g: {feature: goal, absorbing: true}}\n'
                    "start: [0, 0]\nhypotheses: {a: {}}\n")
    proc = run_cli("plan", "--world", str(path), "--reward", "a")
    assert proc.returncode == 2
    assert str(path) in proc.stderr and "ragged" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_worlds_lists_the_shipped_worlds(capsys: pytest.CaptureFixture) -> None:
    assert main(["worlds"]) == 0
    out = capsys.readouterr().out
    assert "exp1" in out and "exp2" in out
