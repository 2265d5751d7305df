"""The resource budget (core/limits.py): the trajectory-set bound before enumerating, the budget while
enumerating, grid and file-size limits, short quotes, and inputs that are not regular files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from support.worlds import TINY, walled

from pedirl_ros.core.errors import DemonstrationError, ModelError, WorldError
from pedirl_ros.core.limits import LIMITS, estimate_trajectory_set, quote
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.textfile import read_text
from pedirl_ros.core.trajectories import best_completion, enumerate_trajectories
from pedirl_ros.core.world import load_world, world_from_dict


def run_cli(*argv: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pedirl_ros.cli.main", *argv], capture_output=True, text=True,
                          timeout=timeout)


def _estimate(world, temperature: float, l_max: int, p_min: float, include_cutoff: bool = False):
    log_pi = doing_log_policy(value_iteration(world), temperature)
    completion = best_completion(world, log_pi, l_max, include_cutoff)
    completion[:, :, world.absorbing] = 0.0
    est = estimate_trajectory_set(world.next_state, world.absorbing, world.start, log_pi, completion, l_max=l_max,
                                  p_min=p_min, include_cutoff=include_cutoff)
    return est, log_pi


@pytest.mark.parametrize(("name", "temperature", "l_max", "p_min", "cutoff"), [
    ("exp1", 2.0, 4, 1e-6, False), ("exp1", 2.0, 10, 1e-6, False), ("exp1", 0.5, 8, 0.0, False),
    ("exp2", 2.0, 9, 1e-6, False), ("exp2", 2.0, 13, 1e-6, False), ("exp2", 1.0, 11, 1e-4, True),
    ("exp2", 2.0, 10, 0.0, True), ("tiny", 2.0, 7, 1e-3, False), ("walled", 1.0, 9, 0.0, True),
])
def test_estimate_bounds_the_enumeration(name: str, temperature: float, l_max: int, p_min: float,
                                         cutoff: bool) -> None:
    world = {"tiny": lambda: world_from_dict(TINY), "walled": walled}.get(name, lambda: load_world(name))()
    est, log_pi = _estimate(world, temperature, l_max, p_min, cutoff)
    ts = enumerate_trajectories(world, log_pi, l_max=l_max, p_min=p_min, include_cutoff=cutoff)
    assert est.nodes >= len(ts.node_parent)
    assert est.trajectories >= ts.n_trajectories
    if p_min == 0.0 and not cutoff:  # without pruning by probability the count is exact
        assert est.trajectories == ts.n_trajectories


def test_hopeless_request_refused_before_enumerating() -> None:
    # the case: 22 s and 3.6 GB then MemoryError; now one line from the bound alone
    result = run_cli("plan", "--world", "exp2", "--reward", "oxo", "--lmax", "40", "--pmin", "0", "--planner", "exact")
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "budget of 512 MiB" in lines[0] and "would hold up to" in lines[0], result.stderr
    assert "Traceback" not in result.stderr


def test_budget_stops_the_enumeration_and_the_flag_raises_it() -> None:
    world = load_world("exp2")
    params = ModelParams(l_max=13, p_min=1e-6, max_model_mb=4)
    with pytest.raises(ModelError, match=r"reached the budget after [\d,]+ prefixes \(bound: .*\), over the "
                                         r"budget of 4 MiB"):
        build_model(world, params)
    model = build_model(world, ModelParams(l_max=13, p_min=1e-6, max_model_mb=64))
    assert model.trajectories.n_trajectories == 46056
    refused = run_cli("plan", "--world", "exp2", "--reward", "oxo", "--lmax", "13", "--max-model-mb", "4",
                      "--planner", "exact")
    assert refused.returncode == 2 and "budget of 4 MiB" in refused.stderr
    assert run_cli("plan", "--world", "exp2", "--reward", "oxo", "--lmax", "13", "--max-model-mb", "64").returncode == 0
    bad = run_cli("plan", "--world", "exp2", "--reward", "oxo", "--max-model-mb", "-1")
    assert bad.returncode == 2 and "max_model_mb" in bad.stderr


def test_l_max_limit_is_one_value(tmp_path: Path) -> None:
    for argv in (["plan", "--reward", "oxo", "--lmax", str(LIMITS.l_max + 1)],
                 ["sample", "--lmax", "41", "--out", str(tmp_path / "s.jsonl")],
                 ["fit", "x.csv", "--lmaxes", "41"]):
        result = run_cli(*argv)
        assert result.returncode == 2 and f"use at most {LIMITS.l_max}" in result.stderr, result.stderr
    with pytest.raises(ModelError, match="at most 40"):
        ModelParams(l_max=41)


def test_fit_over_budget_settings_are_notes_not_crashes(tmp_path: Path) -> None:
    demos = Path(__file__).parents[1] / "data" / "demos" / "exp1_goals.csv"
    result = run_cli("fit", str(demos), "--lmaxes", "40", "--pmins", "0", "--lambdas", "2", "--alphas", "1",
                     "--no-progress", "--jobs", "1")
    assert "Traceback" not in result.stderr and "MemoryError" not in result.stderr
    assert "budget" in result.stdout + result.stderr


def test_grid_cells_limit(tmp_path: Path) -> None:
    side = 2000  # the case: ran past 120 s
    path = tmp_path / "huge.yaml"
    row = "." * side
    path.write_text("grid: |\n" + "".join(f"  {row}\n" for _ in range(side)) + "legend:\n  '.': {feature: white}\n"
                    "start: [0, 0]\nhypotheses: {a: {}}\n")
    with pytest.raises(WorldError, match=r"2000 x 2000 = 4,000,000 cells, over the limit of 1,000,000"):
        load_world(path)
    result = run_cli("plan", "--world", str(path), "--reward", "a")
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1


def test_file_size_limits(tmp_path: Path) -> None:
    big = tmp_path / "big.yaml"
    with open(big, "wb") as f:
        f.truncate(LIMITS.world_file_bytes + 1)  # sparse: refused from its size, never read
    with pytest.raises(WorldError, match="over the limit of 16,777,216 bytes"):
        load_world(big)
    demos = tmp_path / "big.jsonl"
    with open(demos, "wb") as f:
        f.truncate(LIMITS.demonstrations_file_bytes + 1)
    with pytest.raises(DemonstrationError, match="over the limit"):
        read_text(demos, DemonstrationError, "demonstrations", max_bytes=LIMITS.demonstrations_file_bytes)


@pytest.mark.skipif(not hasattr(os, "mkfifo") or not os.path.exists("/dev/zero"), reason="needs FIFOs, /dev/zero")
def test_inputs_that_are_not_regular_files(tmp_path: Path) -> None:
    fifo = tmp_path / "world.yaml"
    os.mkfifo(fifo)
    link = tmp_path / "zero.jsonl"
    link.symlink_to("/dev/zero")
    demo_fifo = tmp_path / "demos.csv"
    os.mkfifo(demo_fifo)
    with pytest.raises(WorldError, match="not a regular file \\(a FIFO\\)"):
        load_world(fifo)
    with pytest.raises(WorldError, match="not a regular file \\(a character device\\)"):
        load_world("/dev/zero")
    for argv in (["metrics", str(demo_fifo)], ["metrics", str(link)], ["plan", "--world", str(fifo), "--reward", "a"],
                 ["fit", str(link), "--no-progress"]):
        result = run_cli(*argv, timeout=30)
        assert result.returncode == 2, (argv, result.stderr)
        assert "not a regular file" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_quote_is_short_and_safe() -> None:
    assert quote("abc") == "'abc'"
    long = quote("x" * 1_000_000)
    assert len(long) < 100 and long.endswith("(1,000,000 characters)")
    deep: list = []
    for _ in range(100_000):
        deep = [deep]
    assert quote(deep).startswith("[[[[") and len(quote(deep)) <= LIMITS.quote_chars + 3
    assert quote({"a": [1, 2], "b": "c"}) == "{'a': [1, 2], 'b': 'c'}"
    assert quote((1, "x")) == "(1, 'x')"
    sys.set_int_max_str_digits(4300)
    assert quote(10**5000) == "<int>"


def test_deep_nesting_everywhere(tmp_path: Path) -> None:
    """100,000-deep YAML and JSON: one line, never a RecursionError (generated: the files are 200 KB)."""
    world = tmp_path / "deep.yaml"
    world.write_text("grid: " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(WorldError, match="nested more than 64 levels deep"):
        load_world(world)
    flow_map = tmp_path / "deep_map.yaml"
    flow_map.write_text("grid: " + "{a: " * 100_000 + "1" + "}" * 100_000 + "\n")
    with pytest.raises(WorldError, match="nested more than 64 levels deep"):
        load_world(flow_map)
    block = tmp_path / "deep_block.yaml"
    block.write_text("".join(" " * i + "- \n" for i in range(0, 2000, 2)))
    with pytest.raises(WorldError, match="nested more than 64 levels deep"):
        load_world(block)
    demos = tmp_path / "deep.jsonl"
    demos.write_text('{"demo": "d", "steps": ' + "[" * 100_000 + "]" * 100_000 + "}\n")
    for argv in (["metrics", str(demos)], ["fit", str(demos), "--no-progress"]):
        result = run_cli(*argv)
        assert result.returncode == 2 and "nested 100,001 levels deep, over the limit of 64" in result.stderr
        assert len(result.stderr.splitlines()) == 1


@pytest.mark.parametrize(("value", "expect"), [
    ("1" * 5000, "an integer of 5,000 digits (at most 100)"),
    ("NaN", "NaN is not a number JSON allows"),
    ("-Infinity", "-Infinity is not a number JSON allows"),
    ("1e999", "the number '1e999' is out of range"),
])
def test_demonstration_numbers(tmp_path: Path, value: str, expect: str) -> None:
    demos = tmp_path / "bad.jsonl"
    demos.write_text('{"demo": "d", "world": "exp2", "hypothesis": "ooo", "condition": "do", "participant": "p",'
                     f' "steps": [[{value}, 2, ">"]]}}\n')
    result = run_cli("metrics", str(demos))
    assert result.returncode == 2 and expect in result.stderr, result.stderr
    assert len(result.stderr.splitlines()) == 1 and len(result.stderr) < 300
    csv = tmp_path / "bad.csv"
    csv.write_text("demo,world,hypothesis,condition,participant,step,x,y,action\n"
                   f"d,exp2,ooo,do,p,0,{'1' * 5000},2,>\n")
    result = run_cli("metrics", str(csv))
    assert result.returncode == 2 and len(result.stderr.splitlines()) == 1 and len(result.stderr) < 300


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_map_images_that_are_not_regular_files(tmp_path: Path) -> None:
    from pedirl_ros.core.maps import read_image

    fifo = tmp_path / "map.pgm"
    os.mkfifo(fifo)
    with pytest.raises(WorldError, match="not a regular file \\(a FIFO\\)"):
        read_image(fifo)
    link = tmp_path / "zero.png"
    link.symlink_to("/dev/zero")
    with pytest.raises(WorldError, match="not a regular file \\(a character device\\)"):
        read_image(link)
    big = tmp_path / "big.pgm"
    with open(big, "wb") as f:
        f.truncate(LIMITS.map_image_bytes + 1)
    with pytest.raises(WorldError, match="over the limit"):
        read_image(big)
