"""Benchmark: map worlds at scale. The office map at 0.5 m cells and generated maps of 25^2, 50^2, 100^2 and
200^2 cells with walls (benchmarks/make_maps.py grid) and 16 hypotheses; 100^2 also with 4 and 8.

Per world, in a fresh subprocess (so that its peak memory is its own):
- value iteration for all hypotheses (`core.planning.value_iteration`, which backs up only states whose
  successors changed), median of --repeat runs, beside the plain baseline in the same process: synchronous
  value iteration over every state until nothing moves (the textbook loop, vectorised numpy);
- one belief-planner showing demonstration for the first non-trivial hypothesis (`BeliefPlanner.plan`,
  l_max chosen from the gain): seconds (median of --repeat), peak RSS of the process (planner built and
  one demonstration made), the literal observer's final P(true) after it and after the most probable doing
  demonstration (`doing_path`, the baseline: what the robot would do without showing);
- the observer per step: the node's whole pipeline (`ObservationPipeline.feed`, position -> cell ->
  posterior) over the showing demonstration's poses, and the plain posterior update alone (one log-space
  add + normalise per step) as its floor.

Then `pedirl plan --planner exact|belief|auto` as a user runs it (whole process, median of --repeat) on exp2
(l_max 11) and on the office map, beside `python -c "import numpy"` from the same run.

    .venv/bin/python benchmarks/bench_scale.py [--sizes 25 50 100 200] [--repeat 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def plain_value_iteration(world, discount: float):
    """Textbook synchronous value iteration over every state (the baseline)."""
    import numpy as np

    available = world.next_state >= 0
    nxt = np.where(available, world.next_state, 0)
    value = np.zeros(world.reward.shape)
    for _ in range(1_000_000):
        cont = np.where(world.absorbing, 0.0, value)
        q = np.where(available[None], world.reward[:, nxt] + discount * cont[:, nxt], -np.inf)
        best = q.max(axis=2)
        new = np.where(np.isfinite(best), best, 0.0)
        new[:, world.absorbing] = 0.0
        if np.max(np.abs(new - value)) <= 1e-10:
            return new
        value = new
    return value


def case(world_path: str, repeat: int, baseline_vi: bool) -> dict:
    import numpy as np

    from pedirl_ros.core.belief_planner import BeliefPlanner, doing_path
    from pedirl_ros.core.model import ModelParams
    from pedirl_ros.core.observation import ObservationPipeline, ObserverConfig, ObserverModel, Sample
    from pedirl_ros.core.planning import value_iteration
    from pedirl_ros.core.world import load_world

    world = load_world(world_path)
    rss_loaded = _rss_mb()
    vi, vi_plain = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        value_iteration(world)
        vi.append(time.perf_counter() - t)
        if baseline_vi:
            t = time.perf_counter()
            plain_value_iteration(world, world.discount)
            vi_plain.append(time.perf_counter() - t)
    h = 1 if world.n_hypotheses > 1 else 0
    show_times = []
    for _ in range(repeat):
        t = time.perf_counter()
        planner = BeliefPlanner(world, ModelParams())
        demo = planner.plan(h, "showing")
        show_times.append(time.perf_counter() - t)
    rss_peak = _rss_mb()
    doing = doing_path(world, planner.log_pi, h, planner.doing_l_max, planner.log_prior)
    # the observer: the node's pipeline over the demonstration's poses (cell centres), and the bare update
    frame = world.frame
    model = ObserverModel(world, ObserverConfig(cell_size=frame.cell_size, origin=(frame.origin_x, frame.origin_y,
                                                                                   frame.yaw)))
    pipeline = ObservationPipeline(model)
    samples = [Sample(*frame.cell_center(world.cell(int(s))), k) for k, s in enumerate(demo.states)]
    t = time.perf_counter()
    for sample in samples:
        pipeline.feed(sample)
    per_step = (time.perf_counter() - t) / max(1, len(demo.actions))
    assert pipeline.n_steps == len(demo.actions), "the pipeline must take every step of the demonstration"
    log_pi = planner.log_pi
    log_post = np.log(np.full(world.n_hypotheses, 1.0 / world.n_hypotheses))
    t = time.perf_counter()
    for s, a in zip(demo.states[:-1], demo.actions, strict=True):
        log_post = log_post + log_pi[:, s, a]
        top = log_post.max()
        log_post = log_post - (top + np.log(np.exp(log_post - top).sum()))
    floor_step = (time.perf_counter() - t) / max(1, len(demo.actions))
    return {
        "world": world.name, "cells": world.width * world.height, "free": world.n_states,
        "hypotheses": world.n_hypotheses, "shortest": int(world.distance_to_absorbing()[world.start]),
        "vi_s": float(np.median(vi)), "vi_plain_s": float(np.median(vi_plain)) if vi_plain else None,
        "show_s": float(np.median(show_times)), "show_steps": len(demo.actions), "l_max": demo.l_max,
        "rss_loaded_mb": rss_loaded, "rss_peak_mb": rss_peak,
        "p_true_show": float(demo.p_true[-1]), "p_true_doing": float(doing.p_true[-1]),
        "doing_steps": len(doing.actions),
        "observer_ms_per_step": per_step * 1e3, "update_floor_ms_per_step": floor_step * 1e3,
    }


def office_half_metre(folder: Path) -> Path:
    """config/worlds/office.yaml at 0.5 m cells (map path made absolute)."""
    text = (ROOT / "config" / "worlds" / "office.yaml").read_text()
    text = text.replace("map: ../maps/office_map.yaml", f"map: {ROOT / 'config' / 'maps' / 'office_map.yaml'}")
    text = text.replace("cell_size: 1.0", "cell_size: 0.5").replace("name: office", "name: office_0.5m")
    path = folder / "office_half.yaml"
    path.write_text(text)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="*", default=[25, 50, 100, 200])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--plain-vi-max", type=int, default=100, help="largest size with the plain VI baseline")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--case", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.case:
        print(json.dumps(case(args.case[0], int(args.case[1]), args.case[2] == "1")))
        return 0
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from make_maps import grid_world

    folder = Path(tempfile.mkdtemp(prefix="bench_scale_"))
    worlds = [(office_half_metre(folder), True)]
    for n in args.sizes:
        worlds.append((grid_world(n, folder / f"g{n}"), n <= args.plain_vi_max))
    if 100 in args.sizes:
        for k in (4, 8):
            worlds.append((grid_world(100, folder / f"g100h{k}", n_hypotheses=k), False))
    print(f"# {time.strftime('%Y-%m-%d %H:%M')}  load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} "
          f"{os.getloadavg()[2]:.2f} on {os.cpu_count()} cores; repeat {args.repeat}", flush=True)
    rows = []
    for path, plain in worlds:
        out = subprocess.run([sys.executable, __file__, "--case", str(path), str(args.repeat), "1" if plain else "0"],
                             capture_output=True, text=True, check=False)
        if out.returncode != 0:
            print(f"{path}: failed: {out.stderr.strip().splitlines()[-1:]}", flush=True)
            continue
        row = json.loads(out.stdout)
        rows.append(row)
        plain_text = f"{row['vi_plain_s']:.3f}" if row["vi_plain_s"] is not None else "-"
        print(f"{row['world']:>14} {row['cells']:>6} cells {row['free']:>6} free {row['hypotheses']:>2} hyp | "
              f"VI {row['vi_s']:.3f} s (plain {plain_text} s) | show {row['show_s']:.3f} s, {row['show_steps']} "
              f"steps (shortest {row['shortest']}), peak RSS {row['rss_peak_mb']:.0f} MB, P(true) show "
              f"{row['p_true_show']:.3f} vs doing {row['p_true_doing']:.3f} | observer "
              f"{row['observer_ms_per_step']:.3f} ms/step (update alone {row['update_floor_ms_per_step']:.4f})",
              flush=True)
    cli_rows = plan_cli_rows(args.repeat)
    if args.json:
        print(json.dumps({"worlds": rows, "plan_cli": cli_rows}, indent=2))
    return 0


def plan_cli_rows(repeat: int) -> list[dict]:
    """Whole-process seconds of `pedirl plan` per planner, beside importing numpy alone."""
    import statistics

    pedirl = str(Path(sys.executable).with_name("pedirl"))
    commands = [("python -c 'import numpy'", [sys.executable, "-c", "import numpy"])]
    for world, extra in (("exp2", ["--reward", "oxo", "--lmax", "11"]), ("office", ["--reward", "oox"])):
        for planner in ("exact", "belief", "auto"):
            if world == "office" and planner == "exact":
                continue  # refused: the shortest path (28) is longer than l_max
            commands.append((f"pedirl plan --world {world} --planner {planner}",
                             [pedirl, "plan", "--world", world, *extra, "--planner", planner, "--json"]))
    rows = []
    for label, cmd in commands:
        times = []
        for _ in range(repeat):
            t = time.perf_counter()
            out = subprocess.run(cmd, capture_output=True, text=True, check=False)
            times.append(time.perf_counter() - t)
        chosen = json.loads(out.stdout).get("planner") if out.returncode == 0 and out.stdout.startswith("{") else None
        rows.append({"command": label, "seconds": statistics.median(times), "planner": chosen})
        print(f"{label:>42}: {statistics.median(times):.3f} s" + (f" (planner {chosen})" if chosen else ""),
              flush=True)
    return rows


if __name__ == "__main__":
    sys.exit(main())
