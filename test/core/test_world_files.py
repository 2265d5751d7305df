"""The malformed world-file corpus (test/data/worlds_bad/): each file gives ONE clear error line that
names the file and the field or line, from the library (WorldError) and from `pedirl plan` (exit 2).

Every YAML file of the corpus starts with a comment `# expect: TEXT`, the part of the message that names
the field or line; files that cannot carry a comment (empty, binary, ...) have it in NO_COMMENT below.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pedirl_ros.cli.main import main as pedirl_main
from pedirl_ros.core.errors import WorldError
from pedirl_ros.core.world import load_world, shipped_worlds, world_from_dict

CORPUS = Path(__file__).parents[1] / "data" / "worlds_bad"
NO_COMMENT = {
    "empty.yaml": "empty world file",
    "comments_only.yaml": "empty world file",
    "binary.yaml": "not a text",
    "latin1.yaml": "not a text",
    "nul_bytes.yaml": "NUL bytes",
}
BAD_FILES = sorted(CORPUS.glob("*.yaml"))

# The world every commented corpus file was made from, with one defect each.
BASE = {
    "grid": ". . #\n. o g\n",
    "legend": {
        ".": {"feature": "white"},
        "o": {"feature": "orange", "color": "#f28e2b"},
        "g": {"feature": "goal", "absorbing": True, "label": "G"},
        "#": {"wall": True},
    },
    "start": [0, 0],
    "rewards": {"white": 0, "orange": 0, "goal": 10},
    "hypotheses": {"safe": {}, "danger": {"orange": -2}},
}


def expected_text(path: Path) -> str:
    if path.name in NO_COMMENT:
        return NO_COMMENT[path.name]
    for line in path.read_text(encoding="utf-8").splitlines()[:3]:
        if line.startswith("# expect: "):
            return line.removeprefix("# expect: ")
    raise AssertionError(f"{path.name}: corpus file without an '# expect: ' comment")


def test_corpus_is_there_and_covers_every_kind_of_damage() -> None:
    names = {p.stem for p in BAD_FILES}
    # Each kind of damage a user's world file can have, with at least one file.
    for kind in ("missing_start", "ragged_rows", "unknown_symbol", "unreachable_goal", "duplicate_hypothesis",
                 "reward_wrong_type", "start_wrong_type", "empty", "binary"):
        assert kind in names
    assert len(BAD_FILES) >= 30


def test_the_base_world_is_valid() -> None:
    world = world_from_dict(BASE, source="base")
    assert world.hypotheses == ("safe", "danger")
    assert world.n_states == 5


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.stem)
def test_load_world_gives_one_clear_error(path: Path) -> None:
    with pytest.raises(WorldError) as info:
        load_world(path)
    message = str(info.value)
    assert "\n" not in message
    assert len(message) < 200 + len(str(path)), "a bad value is quoted as a short prefix"
    assert str(path) in message, "the error must name the file"
    assert expected_text(path) in message
    assert "Traceback" not in message


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.stem)
def test_pedirl_plan_exits_2_with_one_line(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = pedirl_main(["plan", "--world", str(path), "--reward", "safe"])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("pedirl plan: error: ")
    assert path.name in lines[0]
    assert expected_text(path) in lines[0]


SUBPROCESS_CASES = ["binary.yaml", "legend_list_key.yaml", "unreachable_goal.yaml", "empty.yaml", "alias_bomb.yaml"]


@pytest.mark.parametrize("name", SUBPROCESS_CASES)
def test_pedirl_plan_subprocess_no_traceback(name: str) -> None:
    """The real console entry point, in its own process: exit 2, one line on stderr, nothing on stdout."""
    path = CORPUS / name
    proc = subprocess.run(
        [sys.executable, "-m", "pedirl_ros.cli.main", "plan", "--world", str(path), "--reward", "safe"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.splitlines()) == 1
    assert name in proc.stderr


def test_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(WorldError, match="no such world file"):
        load_world(tmp_path / "nope.yaml")
    with pytest.raises(WorldError, match="is a directory"):
        load_world(tmp_path)


def test_every_shipped_world_still_loads() -> None:
    """The stricter checks (unknown fields, quoted names) must not refuse a world we ship."""
    names = shipped_worlds()
    assert "exp2" in names
    for name in names:
        world = load_world(name)
        assert world.n_hypotheses >= 1
