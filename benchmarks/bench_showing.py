"""Benchmark: trajectory enumeration + P_showing on exp2 against its floor and a plain pure-Python baseline.

Every measurement runs in a fresh subprocess, so that peak memory (ru_maxrss) belongs to that case alone.
In each child the core runs once untimed (warm-up) and then `--repeat` timed runs; the median is kept.
Children are run in paired rounds (core, floor, core on two threads, baseline) and the table reports the
median over rounds of each figure and of each ratio, so that a loaded machine moves both sides of a ratio.
`best s` is the core's fastest timed run over all rounds: on a virtual machine the first touch of fresh
memory can make a single run several times slower, and the median of a few rounds catches such runs.

- core: `enumerate_trajectories` + `log_showing_from_doing` (Algorithm 1 lines 6-9, observing fused in);
- floor: the same output bytes (the trajectory set's arrays and P_showing) allocated fresh and written in
  one streaming pass; its peak memory is the interpreter's plus those bytes. No implementation can beat it;
- two threads: the core asked for two threads (its default is one; the default must never lose to two);
- baseline: a depth-first enumeration in plain Python (dicts and floats, pruning a prefix only when its
  probability falls to p_min for every hypothesis), then the same Eqs. 3 and 5. Slow: `--baseline-up-to`.

    .venv/bin/python benchmarks/bench_showing.py [--rounds R] [--repeat N] [--baseline-up-to N]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time

CASES = [(1e-6, 11), (1e-6, 15), (1e-8, 15)]
TEMPERATURE = 2.0
BUDGET = 8 << 30
"""Memory budget passed to the enumeration (the default, core/limits.py, refuses (1e-8, 15) by its bound)."""
ALPHA = 1.0


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run_core(p_min: float, l_max: int, repeat: int, threads: int | None) -> dict:
    import numpy as np

    from pedirl_ros.core import trajectories
    from pedirl_ros.core.planning import doing_log_policy, value_iteration
    from pedirl_ros.core.showing import log_prior_from, log_showing_from_doing
    from pedirl_ros.core.world import load_world

    world = load_world("exp2")
    log_pi = doing_log_policy(value_iteration(world), TEMPERATURE)
    prior = log_prior_from(None, world.n_hypotheses)
    times = []
    for _ in range(repeat + 1):  # the first call warms numpy and the allocator up and is not counted
        t0 = time.perf_counter()
        ts = trajectories.enumerate_trajectories(world, log_pi, l_max=l_max, p_min=p_min, max_bytes=BUDGET,
                                                 threads=threads)
        show = log_showing_from_doing(ts.log_p_doing, prior, ALPHA)
        times.append(time.perf_counter() - t0)
        assert np.all(np.isfinite(show))
        n_trajectories = ts.n_trajectories
        out_bytes = show.nbytes + sum(getattr(ts, f).nbytes for f in (
            "node_parent", "node_action", "node_state", "node_depth", "leaf", "complete", "log_p_doing"))
        del ts, show
    return {"n": n_trajectories, "seconds": statistics.median(times[1:]), "best": min(times[1:]),
            "out_bytes": out_bytes}


def run_floor(out_bytes: int, repeat: int) -> dict:
    """Fresh arrays holding `out_bytes`, written once (the page faults included, as for the real outputs)."""
    import numpy as np

    rss0 = _rss_mb()
    times = []
    for _ in range(repeat + 1):
        t0 = time.perf_counter()
        out = np.empty(out_bytes // 8)
        out.fill(1.0)
        times.append(time.perf_counter() - t0)
        del out
    return {"seconds": statistics.median(times[1:]), "rss0_mb": rss0}


def run_baseline(p_min: float, l_max: int) -> dict:
    """Plain Python: policies as dicts, recursive depth-first search, lists of floats."""
    import numpy as np

    from pedirl_ros.core.planning import doing_log_policy, value_iteration
    from pedirl_ros.core.world import load_world

    world = load_world("exp2")
    log_pi = doing_log_policy(value_iteration(world), TEMPERATURE)
    n_h = world.n_hypotheses
    # plain-Python tables: moves[s] = [(a, next_state, [p_h ...]), ...]
    moves = [
        [(a, int(ns), [math.exp(float(log_pi[h, s, a])) for h in range(n_h)])
         for a, ns in enumerate(world.next_state[s]) if ns >= 0]
        for s in range(world.n_states)
    ]
    absorbing = [bool(x) for x in world.absorbing]
    t0 = time.perf_counter()
    kept: list[tuple[list[int], list[float]]] = []

    def dfs(state: int, path: list[int], probs: list[float]) -> None:
        if len(path) == l_max:
            return
        for a, ns, step in moves[state]:
            new = [p * q for p, q in zip(probs, step, strict=True)]
            if max(new) <= p_min:
                continue
            if absorbing[ns]:
                kept.append(([*path, a], new))
            else:
                dfs(ns, [*path, a], new)

    dfs(world.start, [], [1.0] * n_h)
    showing = []
    for h in range(n_h):
        scores = [(probs[h] / sum(probs)) ** ALPHA for _, probs in kept]
        total = sum(scores)
        showing.append([s / total for s in scores])
    seconds = time.perf_counter() - t0
    assert all(np.isfinite(showing[0]))
    return {"n": len(kept), "seconds": seconds}


def child(args: list[str]) -> None:
    kind = args[0]
    if kind in ("core", "core2"):
        result = run_core(float(args[1]), int(args[2]), int(args[3]), threads=2 if kind == "core2" else None)
    elif kind == "floor":
        result = run_floor(int(args[1]), int(args[2]))
    else:
        result = run_baseline(float(args[1]), int(args[2]))
    result["peak_mb"] = _rss_mb()
    print(json.dumps(result))


def measure(*args: object) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", *map(str, args)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=3, help="paired rounds per case (medians are reported)")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per child after a warm-up (median)")
    parser.add_argument("--baseline-up-to", type=int, default=100_000, metavar="N",
                        help="run the pure-Python baseline only for cases with at most N trajectories "
                             "(it takes minutes at two million)")
    parser.add_argument("--case", action="append", metavar="P_MIN,L_MAX",
                        help="run only this case (repeatable; default: " +
                             " ".join(f"{p:g},{lm}" for p, lm in CASES) + ")")
    parser.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child)
        return
    print(f"exp2, lambda={TEMPERATURE:g}, alpha={ALPHA:g}: enumeration + P_showing; medians over {args.rounds} "
          f"paired rounds of {args.repeat} warm runs; {time.strftime('%Y-%m-%d %H:%M %Z')}; load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    header = (f"{'p_min':>6} {'l_max':>5} {'trajectories':>12} | {'core s':>7} {'best s':>7} {'peak MB':>7} | "
              f"{'floor s':>7} {'floor MB':>8} | {'x floor s':>9} {'x floor MB':>10} | {'2-thread/core':>13} | "
              f"{'baseline s':>10} {'speed-up':>8}")
    print(header)
    print("-" * len(header))
    cases = [(float(c.split(",")[0]), int(c.split(",")[1])) for c in args.case] if args.case else CASES
    for p_min, l_max in cases:
        rows = []
        for _ in range(args.rounds):
            core = measure("core", p_min, l_max, args.repeat)
            floor = measure("floor", core["out_bytes"], args.repeat)
            two = measure("core2", p_min, l_max, args.repeat)
            base = measure("baseline", p_min, l_max) if core["n"] <= args.baseline_up_to else None
            if base is not None:
                assert base["n"] == core["n"], (base["n"], core["n"])
            rows.append((core, floor, two, base))
        med = statistics.median
        core_s = med(c["seconds"] for c, _f, _o, _b in rows)
        core_mb = med(c["peak_mb"] for c, _f, _o, _b in rows)
        floor_s = med(f["seconds"] for _c, f, _o, _b in rows)
        floor_mb = med(f["peak_mb"] for _c, f, _o, _b in rows)
        x_s = med(c["seconds"] / f["seconds"] for c, f, _o, _b in rows)
        x_mb = med(c["peak_mb"] / f["peak_mb"] for c, f, _o, _b in rows)
        two_ratio = med(o["seconds"] / c["seconds"] for c, _f, o, _b in rows)
        best_s = min(c["best"] for c, _f, _o, _b in rows)
        if rows[0][3] is not None:
            base_s = f"{med(b['seconds'] for _c, _f, _o, b in rows):10.2f}"
            speed = f"{med(b['seconds'] / c['seconds'] for c, _f, _o, b in rows):7.0f}x"
        else:
            base_s, speed = f"{'skipped':>10}", f"{'':>8}"
        print(f"{p_min:>6g} {l_max:>5} {rows[0][0]['n']:>12,} | {core_s:7.3f} {best_s:7.3f} {core_mb:7.0f} | "
              f"{floor_s:7.3f} {floor_mb:8.0f} | {x_s:8.2f}x {x_mb:9.2f}x | {two_ratio:12.2f}x | {base_s} {speed}",
              flush=True)


if __name__ == "__main__":
    main()
