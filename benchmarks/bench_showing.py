"""Benchmark: trajectory enumeration + P_showing on exp2, array core vs a plain pure-Python baseline.

Each case runs in a fresh subprocess so that peak memory (ru_maxrss) belongs to that case alone; the
core is timed over `--repeat` runs after one untimed warm-up call, the best kept. The
baseline is a depth-first enumeration written here in plain Python (dicts and floats, pruning a prefix
only when its probability falls to p_min for every hypothesis), followed by the same Eqs. 3 and 5.

    .venv/bin/python benchmarks/bench_showing.py [--skip-baseline-above N] [--repeat R]
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time

CASES = [(1e-6, 11), (1e-6, 15), (1e-8, 15)]
TEMPERATURE = 2.0
ALPHA = 1.0


def run_fast(p_min: float, l_max: int, repeat: int = 3) -> dict:
    import numpy as np

    from pedirl_ros.core.planning import doing_log_policy, value_iteration
    from pedirl_ros.core.showing import log_observing, log_prior_from, log_showing
    from pedirl_ros.core.trajectories import enumerate_trajectories
    from pedirl_ros.core.world import load_world

    world = load_world("exp2")
    log_pi = doing_log_policy(value_iteration(world), TEMPERATURE)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    times = []
    for _ in range(repeat + 1):  # the first call warms numpy and the allocator up and is not counted
        t0 = time.perf_counter()
        ts = enumerate_trajectories(world, log_pi, l_max=l_max, p_min=p_min)
        show = log_showing(log_observing(ts.log_p_doing, log_prior_from(None, world.n_hypotheses)), ALPHA)
        times.append(time.perf_counter() - t0)
        assert np.all(np.isfinite(show))
        n_trajectories = ts.n_trajectories
        del ts, show
    return {"n": n_trajectories, "seconds": min(times[1:]), "rss0": rss0}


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
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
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
    return {"n": len(kept), "seconds": seconds, "rss0": rss0}


def child(kind: str, p_min: float, l_max: int, repeat: int) -> None:
    result = run_fast(p_min, l_max, repeat) if kind == "fast" else run_baseline(p_min, l_max)
    result["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    result["extra_mb"] = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - result.pop("rss0")) / 1024
    print(json.dumps(result))


def measure(kind: str, p_min: float, l_max: int, repeat: int) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", kind, str(p_min), str(l_max), str(repeat)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case of the fast path, best kept")
    parser.add_argument("--skip-baseline-above", type=int, default=10**9, metavar="N",
                        help="skip the baseline for cases with more than N trajectories")
    parser.add_argument("--child", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], float(args.child[1]), int(args.child[2]), int(args.child[3]))
        return
    header = f"{'p_min':>6} {'l_max':>5} {'trajectories':>12} | {'core s':>8} {'core peak MB':>12} | " \
             f"{'baseline s':>10} {'baseline peak MB':>16} | {'speed-up':>8}"
    print(f"exp2, lambda={TEMPERATURE:g}, alpha={ALPHA:g}: enumeration + P_showing "
          f"(core: best of {args.repeat} warm runs; baseline: pure-Python depth-first, 1 run)")
    print(header)
    print("-" * len(header))
    for p_min, l_max in CASES:
        fast = measure("fast", p_min, l_max, args.repeat)
        if fast["n"] > args.skip_baseline_above:
            base = None
        else:
            base = measure("baseline", p_min, l_max, 1)
            assert base["n"] == fast["n"], (base["n"], fast["n"])
        b_s = f"{base['seconds']:10.2f}" if base else f"{'skipped':>10}"
        b_m = f"{base['peak_mb']:16.0f}" if base else f"{'':>16}"
        ratio = f"{base['seconds'] / fast['seconds']:7.0f}x" if base else f"{'':>8}"
        print(f"{p_min:>6g} {l_max:>5} {fast['n']:>12,} | {fast['seconds']:8.3f} {fast['peak_mb']:12.0f} | "
              f"{b_s} {b_m} | {ratio}", flush=True)


if __name__ == "__main__":
    main()
