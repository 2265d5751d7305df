"""`pedirl learners` at the size of the public learner data: 464 demonstrations, 5,568 judgments, both models.

Synthetic data of that shape (the public data is never needed here): 464 demonstrations sampled from the
model (showing and doing, every hypothesis of exp2, l_max 11) with 40 of them replaced by longer paths
(off the pragmatic observer's set), 4 learners per demonstration, 3 colour judgments each. Timed, in one
run: the whole `pedirl learners` command in a fresh process (start-up, reading both files, scoring both
models, the summaries, --graded), and the scoring alone in process against a baseline that rebuilds the
pragmatic observer's model (Algorithm 1) for every demonstration instead of once per parameter set.

    .venv/bin/python benchmarks/bench_learners.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pedirl_ros.analysis import learners as analysis
from pedirl_ros.core.demonstrations import WorldCache, demonstration_from_states, write_demonstrations
from pedirl_ros.core.judgments import Judgment, judgeable_features, write_judgments
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.pragmatic import PragmaticObserver
from pedirl_ros.core.world import load_world

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ModelParams(temperature=2.0, alpha=1.0, p_min=1e-6, l_max=11)


def synthetic(tmp: Path) -> tuple[Path, Path, list, list]:
    world = load_world("exp2")
    model = build_model(world, PARAMS)
    rng = np.random.default_rng(0)
    demos = []
    for k in range(464):
        h = world.hypotheses[k % 8]
        mode = ("showing", "doing")[(k // 8) % 2]
        states = model.trajectories.states(int(model.sample(h, mode, rng)[0]))
        if k % 12 == 0:  # a long path: loops on the white column, then straight on
            s = world.state
            states = [s((0, 2))] + [s((0, 3)), s((0, 2))] * 4 + [s((x, 2)) for x in range(1, 6)]
        demos.append(demonstration_from_states(world, states, demo=f"d{k}", hypothesis=h,
                                               condition={"showing": "show", "doing": "do"}[mode], participant=f"T{k}"))
    judgments = []
    for d in demos:
        for n, told in enumerate(("showing", "showing", "doing", "doing")):
            for f in judgeable_features(world):
                judgments.append(Judgment(participant=f"{d.demo}-{n}", demo=d.demo, condition=told, question="feature",
                                          feature=f, judgment=("safe", "dangerous")[int(rng.integers(2))],
                                          confidence=float(rng.integers(0, 101))))
    dpath, jpath = tmp / "demos.jsonl", tmp / "judgments.jsonl"
    write_demonstrations(dpath, demos, {"exp2": world})
    write_judgments(jpath, judgments)
    return dpath, jpath, demos, judgments


def baseline_posteriors(demos: list) -> dict[str, np.ndarray]:
    """The same posteriors with Algorithm 1 rebuilt for every demonstration (no cache)."""
    worlds = WorldCache()
    out: dict[str, list] = {"literal": [], "pragmatic": []}
    for d in demos:
        model = build_model(worlds.get(d.world), PARAMS)
        observer = PragmaticObserver(model)
        out["literal"].append(np.exp(batch_log_posterior(model.log_pi, d.states[:-1], d.actions, model.log_prior)))
        for s, a in zip(d.states[:-1], d.actions, strict=True):
            observer.update(int(s), int(a))
        out["pragmatic"].append(observer.posterior)
    return {m: np.array(v) for m, v in out.items()}


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(tmp_dir)
        dpath, jpath, demos, judgments = synthetic(tmp)
        env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "MPLBACKEND": "Agg"}
        cli = [sys.executable, "-m", "pedirl_ros.cli.main", "learners", str(dpath), str(jpath), "--graded"]
        walls = []
        for _ in range(3):
            t0 = time.perf_counter()
            subprocess.run(cli, check=True, capture_output=True, env=env, cwd=ROOT)
            walls.append(time.perf_counter() - t0)
        worlds = WorldCache()
        analysis._MODEL_CACHE.clear()
        t0 = time.perf_counter()
        post, scored = analysis.score_judgments(demos, judgments, PARAMS, worlds)
        analysis.log_likelihoods(scored)
        cached = time.perf_counter() - t0
        t0 = time.perf_counter()
        base = baseline_posteriors(demos)
        uncached = time.perf_counter() - t0
        for m in analysis.MODELS:
            np.testing.assert_allclose(base[m], post.posterior[m], rtol=1e-9, atol=1e-12)
    load = os.getloadavg()
    print(f"{len(judgments)} judgments, {len(demos)} demonstrations ({int(post.off_tree.sum())} off the pragmatic "
          f"set), both models, lambda 2, alpha 1, l_max 11, p_min 1e-6; load average {load[0]:.2f} on "
          f"{os.cpu_count()} cores")
    print(f"pedirl learners --graded, whole command in a fresh process: best {min(walls):.2f} s, "
          f"runs {', '.join(f'{w:.2f}' for w in walls)} s")
    print(f"scoring in process, model built once (cached): {cached:.3f} s")
    print(f"baseline, Algorithm 1 rebuilt per demonstration:  {uncached:.3f} s  ({uncached / cached:.0f}x)")
    print(f"target: all judgments under both models in < 10 s: {'met' if max(walls) < 10 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
