"""Benchmark: whole-process start-up of the `pedirl` command line against `python -c "import numpy"`.

Paired runs: in each round the baseline and every command run once, one after the other, in fresh
processes; the table reports medians over rounds, and the median of the per-round ratios, so that a loaded
machine moves both sides of each ratio alike.

- `python -c "import numpy"`: the floor of any command that computes with numpy;
- `python -c "pass"`: the floor of a command that does not (`--help`);
- `pedirl plan --world exp2 --reward oxo --lmax 11 --json`: a small model (Algorithm 1 on exp2) end to end;
- `pedirl --help`, `pedirl plan --help`: argument parsing only (no numpy is imported).

Every process runs with bytecode caching on (PYTHONDONTWRITEBYTECODE unset; a warm-up run writes the
caches), as in an installed package: otherwise the package's own sources are compiled on every start
while numpy's come precompiled.

    .venv/bin/python benchmarks/bench_startup.py [--rounds N]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path


def _pedirl() -> list[str]:
    script = Path(sys.executable).with_name("pedirl")
    if script.exists():
        return [str(script)]
    found = shutil.which("pedirl")
    return [found] if found else [sys.executable, "-m", "pedirl_ros.cli.main"]


_ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _run(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, CPU seconds: user + system) of one fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_ENV)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=15, help="paired rounds (medians are reported)")
    args = parser.parse_args()
    pedirl = _pedirl()
    cases = {
        "python -c 'import numpy'": [sys.executable, "-c", "import numpy"],
        "python -c 'pass'": [sys.executable, "-c", "pass"],
        "pedirl plan ... --lmax 11 --json": [*pedirl, "plan", "--world", "exp2", "--reward", "oxo", "--lmax", "11",
                                             "--json"],
        "pedirl --help": [*pedirl, "--help"],
        "pedirl plan --help": [*pedirl, "plan", "--help"],
    }
    baseline_of = {"pedirl plan ... --lmax 11 --json": "python -c 'import numpy'",
                   "pedirl --help": "python -c 'pass'", "pedirl plan --help": "python -c 'pass'"}
    for cmd in cases.values():  # warm the file cache once
        _run(cmd)
    walls: dict[str, list[float]] = {name: [] for name in cases}
    cpus: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.rounds):
        for name, cmd in cases.items():
            wall, cpu = _run(cmd)
            walls[name].append(wall)
            cpus[name].append(cpu)
    print(f"start-up, whole process: medians of {args.rounds} paired rounds; {time.strftime('%Y-%m-%d %H:%M %Z')}; "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    print("wall: elapsed time; CPU: user + system time of the process (less sensitive to other load)")
    header = (f"{'command':<34} {'wall s':>7} {'CPU s':>7}  {'baseline':<26} {'wall ratio':>10} {'CPU ratio':>10}")
    print(header)
    print("-" * len(header))

    def ratio(values: dict[str, list[float]], name: str, base: str) -> str:
        return f"{statistics.median(a / b for a, b in zip(values[name], values[base], strict=True)):9.2f}x"

    for name in cases:
        base = baseline_of.get(name)
        print(f"{name:<34} {statistics.median(walls[name]):7.3f} {statistics.median(cpus[name]):7.3f}  "
              f"{base or '':<26} {ratio(walls, name, base) if base else '':>10} "
              f"{ratio(cpus, name, base) if base else '':>10}")


if __name__ == "__main__":
    main()
