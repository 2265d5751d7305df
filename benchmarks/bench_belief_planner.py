"""Benchmark: the belief-space showing planner against exact enumeration.

1. grid30 (30 x 30, 16 hypotheses): the belief planner's time per showing demonstration and peak memory,
   against the exact planner (Algorithm 1: enumeration + Eqs. 3 and 5) on the same world at increasing
   l_max until one run takes more than 60 s or runs out of memory. On grid30 the paper's p_min = 1e-6
   keeps no trajectory at all and the shortest path is 92 actions, so the exact runs use p_min = 0 and
   keep the prefixes cut off at l_max (`include_cutoff`): the only way it runs at all. The belief planner
   is timed twice: at the same l_max with cut-off paths (same task), and with l_max chosen from the gain and
   complete demonstrations (the real task).
2. exp2, l_max 9 and 11: both planners' time, and the literal observer's mean final P(R*) from their
   demonstrations (the exact planner's most probable showing and doing demonstrations).
3. grid30: mean final P(R*) from the belief planner's showing vs the most probable doing demonstration.

Every case runs in a fresh subprocess, so its peak memory is its own: `peak MB` is tracemalloc's peak
of the planning call (numpy buffers included), `rss MB` the process's maximum resident set.

    .venv/bin/python benchmarks/bench_belief_planner.py [--budget 60] [--max-lmax 20] [--mem-gb 6]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time


def _case_exact(world_name: str, l_max: int, p_min: float, cutoff: bool) -> dict:
    import tracemalloc

    from pedirl_ros.core.model import ModelParams, build_model
    from pedirl_ros.core.world import load_world

    world = load_world(world_name)
    tracemalloc.start()
    t0 = time.perf_counter()
    model = build_model(world, ModelParams(l_max=l_max, p_min=p_min, include_cutoff=cutoff))
    seconds = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    return {"seconds": seconds, "peak": peak, "n": model.trajectories.n_trajectories}


def _case_belief(world_name: str, l_max: int | None, cutoff: bool, hypotheses: list[int]) -> dict:
    import tracemalloc

    import numpy as np

    from pedirl_ros.core.belief_planner import BeliefParams, BeliefPlanner
    from pedirl_ros.core.model import ModelParams
    from pedirl_ros.core.world import load_world

    world = load_world(world_name)
    tracemalloc.start()
    t0 = time.perf_counter()
    planner = BeliefPlanner(world, ModelParams(), BeliefParams(l_max=l_max, include_cutoff=cutoff))
    setup = time.perf_counter() - t0
    times, show_post, doing_post, lengths = [], [], [], []
    for h in hypotheses:
        t0 = time.perf_counter()
        demo = planner.plan(h, "showing")
        times.append(time.perf_counter() - t0)
        show_post.append(float(np.exp(demo.log_posterior[-1, h])))
        lengths.append(len(demo.actions))
        if not cutoff:
            doing_post.append(float(np.exp(planner.plan(h, "doing").log_posterior[-1, h])))
    peak = tracemalloc.get_traced_memory()[1]
    return {"setup": setup, "seconds": float(np.mean(times)), "max_seconds": float(np.max(times)), "peak": peak,
            "show": float(np.mean(show_post)), "doing": float(np.mean(doing_post)) if doing_post else None,
            "length": float(np.mean(lengths)), "l_max": planner.l_max}


def _case_exp2(l_max: int) -> dict:
    import numpy as np

    from pedirl_ros.core.belief_planner import BeliefParams, BeliefPlanner
    from pedirl_ros.core.model import ModelParams, build_model
    from pedirl_ros.core.world import load_world

    world = load_world("exp2")
    params = ModelParams(l_max=l_max)
    t0 = time.perf_counter()
    model = build_model(world, params)
    exact_s = time.perf_counter() - t0
    n = world.n_hypotheses
    exact = [float(np.exp(model.log_p_observing[h, model.top(h, "showing", 1)[0]])) for h in range(n)]
    doing = [float(np.exp(model.log_p_observing[h, model.top(h, "doing", 1)[0]])) for h in range(n)]
    t0 = time.perf_counter()
    planner = BeliefPlanner(world, params, BeliefParams(l_max=l_max, p_min=params.p_min))
    belief = [float(np.exp(planner.plan(h).log_posterior[-1, h])) for h in range(n)]
    belief_s = (time.perf_counter() - t0) / n
    return {"exact_s": exact_s, "belief_s": belief_s, "exact": float(np.mean(exact)),
            "belief": float(np.mean(belief)), "doing": float(np.mean(doing)), "n": model.trajectories.n_trajectories}


def _child(spec: dict) -> None:
    mem = spec.pop("mem_bytes")
    resource.setrlimit(resource.RLIMIT_AS, (mem, mem))
    kind = spec.pop("kind")
    try:
        out = {"exact": _case_exact, "belief": _case_belief, "exp2": _case_exp2}[kind](**spec)
    except MemoryError:
        out = {"error": "out of memory"}
    out["rss"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps(out))


def run_case(spec: dict, timeout: float, mem_gb: float) -> dict:
    spec = dict(spec, mem_bytes=int(mem_gb * 2**30))
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, __file__, "--child", json.dumps(spec)], capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"> {timeout:g} s (killed)", "wall": time.perf_counter() - t0}
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["?"])[-1]
        return {"error": f"failed: {last[:60]}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(str(c).rjust(w) for c, w in zip(header, widths, strict=True)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(str(c).rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(lines)


def _mb(x: float) -> str:
    return f"{x / 2**20:.1f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--budget", type=float, default=60.0, help="seconds allowed per exact run (default 60)")
    parser.add_argument("--min-lmax", type=int, default=6)
    parser.add_argument("--max-lmax", type=int, default=20)
    parser.add_argument("--mem-gb", type=float, default=6.0, help="address-space limit per case (default 6 GB)")
    parser.add_argument("--hypotheses", type=int, default=16, help="grid30 hypotheses to plan for (default all)")
    args = parser.parse_args()
    if args.child:
        _child(json.loads(args.child))
        return 0

    hyps = list(range(args.hypotheses))
    print(f"## grid30: exact enumeration (p_min = 0, cut-off prefixes kept) by l_max, budget {args.budget:g} s")
    rows, largest = [], None
    for l_max in range(args.min_lmax, args.max_lmax + 1):
        r = run_case({"kind": "exact", "world_name": "grid30", "l_max": l_max, "p_min": 0.0, "cutoff": True},
                     args.budget * 1.5, args.mem_gb)
        if "error" in r:
            rows.append([l_max, "-", r["error"], "-", "-"])
            break
        rows.append([l_max, r["n"], f"{r['seconds']:.2f}", _mb(r["peak"]), _mb(r["rss"])])
        if r["seconds"] > args.budget:
            break
        largest = (l_max, r)
    print(_table(["l_max", "trajectories", "seconds", "peak MB", "rss MB"], rows))
    print()
    if largest is None:
        print("the exact planner finished no l_max within the budget")
        return 1
    l_max, exact = largest
    same = run_case({"kind": "belief", "world_name": "grid30", "l_max": l_max, "cutoff": True,
                     "hypotheses": hyps}, 600, args.mem_gb)
    full = run_case({"kind": "belief", "world_name": "grid30", "l_max": None, "cutoff": False,
                     "hypotheses": hyps}, 900, args.mem_gb)
    print(f"## grid30: per showing demonstration, exact at its largest l_max within {args.budget:g} s vs belief")
    rows = [
        [f"exact, l_max {l_max} (cut off)", f"{exact['seconds']:.3f}", _mb(exact["peak"]), _mb(exact["rss"]),
         "1.0", "1.0"],
        [f"belief, l_max {l_max} (cut off)", f"{same['seconds']:.3f}", _mb(same["peak"]), _mb(same["rss"]),
         f"{exact['seconds'] / same['seconds']:.0f}", f"{exact['peak'] / same['peak']:.0f}"],
        [f"belief, l_max {full['l_max']} (complete)", f"{full['seconds']:.3f}", _mb(full["peak"]),
         _mb(full["rss"]), f"{exact['seconds'] / full['seconds']:.1f}", f"{exact['peak'] / full['peak']:.1f}"],
    ]
    print(_table(["planner", "s / demo", "peak MB", "rss MB", "time ratio exact/this", "memory ratio"], rows))
    print(f"(exact: one model build serves every hypothesis; belief: mean over {len(hyps)} hypotheses, "
          f"slowest {full['max_seconds']:.3f} s; set-up {full['setup']:.3f} s once per world)")
    print()
    print("## literal observer's mean final P(R*): belief showing vs most probable doing demonstration")
    rows = [["grid30", f"l_max {full['l_max']}", f"{full['show']:.4f}", "-", f"{full['doing']:.4f}",
             f"mean length {full['length']:.1f}"]]
    for lm in (9, 11):
        r = run_case({"kind": "exp2", "l_max": lm}, 600, args.mem_gb)
        rows.append(["exp2", f"l_max {lm}", f"{r['belief']:.4f}", f"{r['exact']:.4f}", f"{r['doing']:.4f}",
                     f"exact {r['exact_s']:.3f} s, belief {r['belief_s']:.3f} s/demo"])
    print(_table(["world", "length", "belief showing", "exact showing", "doing", "notes"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
