"""Start-up is lazy: `--help` of pedirl and of every subcommand loads neither numpy nor other commands.

A behaviour test (which modules a process imported), not a timing test: each case runs in a fresh
interpreter so that nothing imported by the test session hides an eager import.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from pedirl_ros.cli.imports import IMPORTERS
from pedirl_ros.cli.main import SUBCOMMANDS

HEAVY = ("numpy", "scipy", "matplotlib", "mcap", "rclpy", "yaml")

_PROBE = """
import contextlib, io, json, sys
from pedirl_ros.cli.main import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        main(sys.argv[1:])
    except SystemExit as exc:
        code = exc.code
loaded = sorted(m for m in sys.modules if m.split(".")[0] in HEAVY_NAMES or m.startswith("pedirl_ros.cli."))
print(json.dumps({"code": code, "help": out.getvalue()[:200], "modules": loaded}))
""".replace("HEAVY_NAMES", repr(HEAVY))


def _probe(*argv: str) -> dict:
    done = subprocess.run([sys.executable, "-c", _PROBE, *argv], capture_output=True, text=True, timeout=60, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _heavy(modules: list[str]) -> list[str]:
    return [m for m in modules if m.split(".")[0] in HEAVY]


def test_top_level_help_imports_no_subcommand() -> None:
    result = _probe("--help")
    assert result["code"] == 0 and "usage: pedirl" in result["help"]
    assert _heavy(result["modules"]) == []
    assert [m for m in result["modules"] if m != "pedirl_ros.cli.main"] == []


@pytest.mark.parametrize("command", sorted(SUBCOMMANDS))
def test_subcommand_help_imports_only_its_own_module_and_no_numpy(command: str) -> None:
    result = _probe(command, "--help")
    assert result["code"] == 0 and f"usage: pedirl {command}" in result["help"]
    assert _heavy(result["modules"]) == [], f"pedirl {command} --help imported {_heavy(result['modules'])}"
    own = f"pedirl_ros.cli.{SUBCOMMANDS[command][0]}"
    others = {f"pedirl_ros.cli.{module}" for name, (module, _help) in SUBCOMMANDS.items() if name != command}
    assert own in result["modules"]
    assert not others & set(result["modules"])


@pytest.mark.parametrize("source", sorted(IMPORTERS))
def test_importer_help_imports_no_numpy(source: str) -> None:
    result = _probe("import", source, "--help")
    assert result["code"] == 0
    assert _heavy(result["modules"]) == []


def test_unknown_subcommand_is_one_line_exit_2() -> None:
    done = subprocess.run([sys.executable, "-m", "pedirl_ros.cli.main", "no-such-verb"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2
    assert "invalid choice" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.parametrize(("given", "expected"), [(None, "0"), ("1", "1")])
def test_huge_pages_off_by_default_and_a_users_setting_kept(given: str | None, expected: str) -> None:
    import os

    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    if given is not None:
        env["NUMPY_MADVISE_HUGEPAGE"] = given
    code = ("import contextlib, io, os\nfrom pedirl_ros.cli.main import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n    main(['worlds'])\n"
            "print(os.environ['NUMPY_MADVISE_HUGEPAGE'])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env, check=True)
    assert done.stdout.strip().splitlines()[-1] == expected


def test_planning_a_shipped_world_imports_only_what_it_uses() -> None:
    """`pedirl plan --json` on a shipped world: no PyYAML (the stored parse), no numpy.random (nothing is
    sampled), no belief planner (exact is chosen), no table formatter (JSON), no scipy, no shutil, no
    P(a | s, R) of Section 4.2.1 (core.state_action: the fits use it)."""
    code = ("import contextlib, io, json, sys\nfrom pedirl_ros.cli.main import main\nout = io.StringIO()\n"
            "with contextlib.redirect_stdout(out):\n"
            "    main(['plan', '--world', 'exp2', '--reward', 'oxo', '--lmax', '9', '--json'])\n"
            "print(json.dumps([json.loads(out.getvalue())['planner'], sorted(sys.modules)]))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    planner, modules = json.loads(done.stdout.strip().splitlines()[-1])
    assert planner == "exact"
    unwanted = {"yaml", "numpy.random", "scipy", "shutil", "pedirl_ros.core.belief_planner",
                "pedirl_ros.analysis.tables", "concurrent.futures", "pedirl_ros.core.state_action"}
    assert not unwanted & set(modules), sorted(unwanted & set(modules))
    assert "numpy" in modules and "pedirl_ros.core.model" in modules
