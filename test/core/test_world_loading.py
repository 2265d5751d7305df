"""World files: conventions (coordinates, actions, rewards on entry) and where shipped worlds are found."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from support.worlds import walled

from pedirl_ros.core.errors import WorldError
from pedirl_ros.core.world import ACTIONS, load_world, shipped_world_dirs


def test_exp2_layout_and_conventions() -> None:
    w = load_world("exp2")
    assert (w.width, w.height) == (6, 5)
    assert w.cell(w.start) == (0, 2)
    assert [w.cell(s) for s in np.flatnonzero(w.absorbing)] == [(5, 2)]
    assert w.hypotheses == ("ooo", "oox", "oxo", "oxx", "xoo", "xox", "xxo", "xxx")
    # (0, 0) is the lower-left cell: the bottom row is ". c c c c ."
    assert w.feature_of_cell((0, 0)) == "white" and w.feature_of_cell((1, 0)) == "cyan"
    assert w.feature_of_cell((1, 4)) == "orange" and w.feature_of_cell((2, 3)) == "purple"
    # actions ^ v < >, moves off the grid unavailable
    corner = w.state((0, 0))
    assert ACTIONS == "^v<>"
    assert w.next_state[corner, ACTIONS.index("^")] == w.state((0, 1))
    assert w.next_state[corner, ACTIONS.index(">")] == w.state((1, 0))
    assert w.next_state[corner, ACTIONS.index("v")] == -1 and w.next_state[corner, ACTIONS.index("<")] == -1
    # reward on entering: cyan is -2 under oox, goal +10 everywhere
    assert w.reward[w.hypothesis_index("oox"), w.state((1, 0))] == -2
    assert w.reward[w.hypothesis_index("ooo"), w.state((1, 0))] == 0
    assert np.all(w.reward[:, w.state((5, 2))] == 10)
    assert w.discount == 0.99


def test_walls_are_unavailable_moves() -> None:
    w = walled()
    assert not w.has_cell((1, 1))
    below = w.state((1, 0))
    assert w.next_state[below, ACTIONS.index("^")] == -1
    assert w.action_between(w.state((0, 0)), w.state((1, 0))) == ACTIONS.index(">")
    assert w.action_between(w.state((0, 0)), w.state((2, 0))) is None


def test_shipped_worlds_found_from_an_installed_share_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    share = tmp_path / "share" / "pedirl_ros" / "config" / "worlds"
    share.mkdir(parents=True)
    shutil.copy(Path(__file__).parents[2] / "config" / "worlds" / "exp2.yaml", share / "installed_only.yaml")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert shipped_world_dirs()[0] == share
    assert load_world("installed_only").name == "exp2"


def test_unreachable_goal_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "boxed.yaml"
    path.write_text('grid: |\n  s X g\nlegend: {".": white, s: white, X: {wall: true},'
                    ' g: {feature: goal, absorbing: true}}\nstart: [0, 0]\nhypotheses: {a: {}}\n')
    with pytest.raises(WorldError, match="unreachable goal"):
        load_world(path)


def test_duplicate_hypothesis_names_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "dup.yaml"
    path.write_text('grid: "s g"\nlegend: {s: white, g: {feature: goal, absorbing: true}}\nstart: [0, 0]\n'
                    "hypotheses:\n  a: {}\n  a: {goal: 3}\n")
    with pytest.raises(WorldError, match=f"{os.path.basename(path)}.*duplicate key 'a' at line 6"):
        load_world(path)
