"""Benchmarks of the IRL commands: MLIRL per demonstration, `pedirl reproduce all`, `pedirl fit` on 464 demonstrations,
and the sensitivity of the Figure 2b ordering to the MLIRL settings.

Baselines, measured in the same run:
- MLIRL: the reference approach (differentiable value iteration: V and dV/dw iterated together until they
  settle, as BURLAP's DifferentiableVI does) with scipy's L-BFGS-B, on the same likelihood and bounds;
- fit: the same grid on one process (jobs=1) against both cores.

    .venv/bin/python benchmarks/bench_irl.py [--quick]
"""

from __future__ import annotations

import argparse
import itertools
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pedirl_ros.analysis.tables import format_table
from pedirl_ros.core.demonstrations import demonstration_from_states
from pedirl_ros.core.fitting import FitGrid, fit_models, simulate_policy
from pedirl_ros.core.mlirl import MLIRLOptions, _structure, feature_matrix, goal_features, mlirl, step_counts
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.world import load_world

ROOT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- the baseline MLIRL


def baseline_mlirl(world, counts, temperature, bound, restarts, rng, tol=1e-8, max_iter=5000):
    """Differentiable value iteration (mellowmax backup, V and dV/dw iterated jointly) + scipy L-BFGS-B."""
    from scipy.optimize import minimize

    st = _structure(world)
    discount = world.discount
    n_f = len(world.features)
    goals = list(goal_features(world))
    lo, hi = np.full(n_f, -bound), np.zeros(n_f)
    lo[goals] = hi[goals] = float(np.max(world.feature_reward[:, goals]))
    free = lo < hi
    phi = feature_matrix(world)[st.next_state] * st.available[:, :, None]
    n_avail = st.available.sum(axis=1)
    c = counts[st.rows]

    def objective(x):
        w = lo.copy()
        w[free] = x
        reward = phi @ w
        v = np.zeros(len(st.rows))
        dv = np.zeros((len(st.rows), n_f))
        for _ in range(max_iter):
            nxt = np.maximum(st.next_row, 0)
            inner = (st.next_row >= 0)
            q = np.where(st.available, reward + discount * np.where(inner, v[nxt], 0.0), -np.inf)
            dq = phi + discount * np.where(inner[:, :, None], dv[nxt], 0.0)
            z = q / temperature
            top = z.max(axis=1, keepdims=True)
            e = np.exp(z - top)
            pi = e / e.sum(axis=1, keepdims=True)
            v_new = temperature * (top[:, 0] + np.log(e.sum(axis=1)) - np.log(n_avail))
            dv_new = np.einsum("ra,rak->rk", np.where(st.available, pi, 0.0), np.where(st.available[:, :, None], dq, 0))
            done = np.max(np.abs(v_new - v)) < tol and np.max(np.abs(dv_new - dv)) < tol
            v, dv = v_new, dv_new
            if done:
                break
        log_pi = np.where(st.available, z - top - np.log(e.sum(axis=1, keepdims=True)), 0.0)
        ll = float(np.sum(c * log_pi))
        g = (c - c.sum(axis=1, keepdims=True) * pi) / temperature
        grad = np.einsum("ra,rak->k", np.where(st.available, g, 0.0), np.where(st.available[:, :, None], dq, 0))
        return -ll, -grad[free]

    best = None
    starts = [np.zeros(int(free.sum()))] + [rng.uniform(lo[free], hi[free]) for _ in range(restarts - 1)]
    for x0 in starts:
        res = minimize(objective, x0, jac=True, method="L-BFGS-B", bounds=list(zip(lo[free], hi[free], strict=True)))
        if best is None or res.fun < best.fun:
            best = res
    return -best.fun


def bench_mlirl(world):
    model = build_model(world, ModelParams(temperature=2.0, alpha=1.0, l_max=11, p_min=1e-6))
    ts = model.trajectories
    demos = []
    for h in range(world.n_hypotheses):
        for mode in ("doing", "showing"):
            j = int(model.top(h, mode, 1)[0])
            states = ts.states(j)
            actions = [world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)]
            demos.append((mode, world.hypotheses[h], states, actions))
    options = MLIRLOptions(temperature=2.0, weight_bound=10.0, restarts=3)
    mlirl(world, [(demos[0][2], demos[0][3])], options=options)  # warm imports
    ours, base, gaps = [], [], []
    for _mode, _h, states, actions in demos:
        t0 = time.perf_counter()
        fit = mlirl(world, [(states, actions)], options=options, rng=np.random.default_rng(0))
        ours.append(time.perf_counter() - t0)
        counts = step_counts(world, [(states, actions)])
        t0 = time.perf_counter()
        ll_base = baseline_mlirl(world, counts, 2.0, 10.0, 3, np.random.default_rng(0))
        base.append(time.perf_counter() - t0)
        gaps.append(fit.log_likelihood - ll_base)
    ours, base = np.array(ours), np.array(base)
    rows = [["pedirl (Newton fixed point, implicit gradient, projected BFGS)", f"{ours.mean():.3f}",
             f"{ours.max():.3f}", "1.0"],
            ["baseline (differentiable VI + scipy L-BFGS-B)", f"{base.mean():.3f}", f"{base.max():.3f}",
             f"{base.mean() / ours.mean():.1f}"]]
    print(f"\nMLIRL on one exp2 demonstration (top-1 doing and showing of each code, n={len(demos)}; "
          "lambda=2, bound 10, 3 restarts); target < 0.2 s")
    print(format_table(["method", "mean s", "max s", "x slower"], rows))
    print(f"log-likelihood ours - baseline: min {min(gaps):+.2e}, max {max(gaps):+.2e} (the same optimum to ~1e-5)")


def bench_reproduce():
    env = dict(os.environ, MPLBACKEND="Agg")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "pedirl_ros.cli.main", "reproduce", "all", "--output", tmp],
                              cwd=tmp, env=env, capture_output=True, text=True, check=False)
        seconds = time.perf_counter() - t0
    status = "ok" if proc.returncode == 0 else f"exit {proc.returncode}: {proc.stderr.strip()[:200]}"
    print("\n`pedirl reproduce all` (fresh process, includes imports); target < 60 s")
    print(format_table(["command", "seconds", "status"], [["pedirl reproduce all", f"{seconds:.1f}", status]]))


def paper_sized_demos(world, rng, per_condition=29):
    """464 demonstrations like the experiment's: 29 show + 29 do participants x 8 codes. Show: the model's
    showing distribution; do: the Boltzmann doing policy of Eq. 2 (lambda=1)."""
    model = build_model(world, ModelParams(temperature=2.0, alpha=1.0, l_max=11, p_min=1e-6))
    doing = np.exp(doing_log_policy(value_iteration(world), 1.0))
    demos = []
    for p in range(per_condition):
        for h, name in enumerate(world.hypotheses):
            j = int(model.sample(h, "showing", rng)[0])
            demos.append(demonstration_from_states(world, model.trajectories.states(j), demo=f"s{p}-{name}",
                                                   hypothesis=name, condition="show", participant=f"s{p}"))
            path = simulate_policy(world, doing, h, rng)
            while not world.absorbing[path[-1]]:  # a walk cut off at 200 steps: draw again
                path = simulate_policy(world, doing, h, rng)
            demos.append(demonstration_from_states(world, path, demo=f"d{p}-{name}", hypothesis=name,
                                                   condition="do", participant=f"d{p}"))
    return demos


def bench_fit(world, quick: bool):
    demos = paper_sized_demos(world, np.random.default_rng(0))
    grid = FitGrid()
    rows = []
    results = {}
    for jobs in ((2,) if quick else (1, 2)):
        t0 = time.perf_counter()
        results[jobs] = fit_models(world, demos, grid=grid, jobs=jobs)
        rows.append([f"jobs={jobs}", len(demos), f"{len(grid.temperatures)}x{len(grid.l_maxes)}x{len(grid.p_mins)}x"
                     f"{len(grid.alphas)}", f"{time.perf_counter() - t0:.1f}"])
    if 1 in results:
        rows[1].append(f"{float(rows[0][3]) / float(rows[1][3]):.2f}")
        rows[0].append("1.00")
    print("\n`pedirl fit` core on 464 demonstrations, grid lambda x l_max x p_min x alpha; target < 600 s on 2 cores")
    print(format_table(["run", "demos", "grid", "seconds", "speed-up"][: len(rows[0])], rows))
    r = results[2]
    print("normalised median fit per condition (show: model showing samples, do: Eq. 2 doing samples)")
    print(format_table(["condition", "doing model", "showing model"],
                       [[c, f"{d:.3f}", f"{s:.3f}"] for c, (d, s, _) in r.by_condition().items()]))


def bench_sensitivity(world):
    """Figure 2b: mean distance doing vs showing for MLIRL temperature x bound x backup."""
    from pedirl_ros.analysis.reproduce import run_exp2

    rows = []
    for backup, temperature, bound in itertools.product(("mellowmax", "boltzmann"), (0.5, 1.0, 2.0), (4.0, 10.0)):
        t0 = time.perf_counter()
        r = run_exp2(world.name, options=MLIRLOptions(temperature=temperature, weight_bound=bound, backup=backup))
        d, s = r.summary("doing")[0], r.summary("showing")[0]
        unconverged = sum(not x.fit.converged for c in r.codes for x in c.demos)
        rows.append([backup, f"{temperature:g}", f"{bound:g}", f"{d:.2f}", f"{s:.2f}", "yes" if s < d else "NO",
                     unconverged, f"{time.perf_counter() - t0:.1f}"])
    print("\nFigure 2b sensitivity (model lambda=2, alpha=1, l_max=11, p_min=1e-6; top-2 per code; goal fixed +10)")
    print(format_table(["backup", "MLIRL lambda", "bound", "doing", "showing", "showing < doing", "not converged",
                        "seconds"], rows))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="skip the serial fit and the sensitivity sweep")
    args = parser.parse_args()
    world = load_world("exp2")
    bench_mlirl(world)
    bench_reproduce()
    bench_fit(world, args.quick)
    if not args.quick:
        bench_sensitivity(world)
    return 0


if __name__ == "__main__":
    sys.exit(main())
