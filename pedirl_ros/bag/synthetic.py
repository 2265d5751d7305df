"""Synthetic recordings that follow the topic contract, written with the recorder's BagWriter, no ROS.

For tests and the benchmark: episodes sampled from the model (showing in ``show/``, doing in ``do/``),
the poses of every visited cell, and after each step the literal observer's posterior computed in
batch (core.observer.batch_log_posterior: the independent form of what the observer node computes
incrementally). Ground truth is known, so an analysis of the file can be checked against it.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pedirl_ros.bag import cdr
from pedirl_ros.bag.writer import BagWriter
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.world import World

CONDITIONS = (("show", "showing"), ("do", "doing"))


@dataclass(frozen=True)
class SyntheticEpisode:
    """Ground truth of one written episode."""

    condition: str
    episode_id: int
    hypothesis: str
    mode: str
    states: tuple[int, ...]


def write_synthetic(
    path: str | os.PathLike,
    world: World,
    n_episodes: int,
    rng: np.random.Generator,
    *,
    params: ModelParams | None = None,
    cell_size: float = 1.0,
    step_period_ns: int = 10_000_000,
    conditions: Sequence[tuple[str, str]] = CONDITIONS,
    close: bool = True,
    chunk_size: int = 256 * 1024,
    extra_topics: bool = False,
    hypotheses: Sequence[str] | None = None,
) -> list[SyntheticEpisode]:
    """Write `n_episodes` (alternating over `conditions`) to `path`; returns the ground truth.

    close=False leaves the file as a killed writer would (chunks flushed, no summary, no footer).
    extra_topics adds a topic outside the contract. `hypotheses` restricts the rewards drawn.
    """
    params = ModelParams() if params is None else params
    model = build_model(world, params)
    log_prior = log_prior_from(None if params.prior is None else np.array(params.prior), world.n_hypotheses)
    frame = "map"
    t = 1_700_000_000_000_000_000
    truth: list[SyntheticEpisode] = []
    writer = BagWriter(path, chunk_size=chunk_size, overwrite=True)
    try:
        writer.add_metadata("pedirl", {
            "world": world.name, "lambda": repr(params.temperature), "alpha": repr(params.alpha),
            "l_max": str(params.l_max), "p_min": repr(params.p_min), "cell_size": repr(cell_size),
            "prior": json.dumps(list(params.prior)) if params.prior is not None else "",
        })
        ch: dict[tuple[str, str], int] = {}
        for cond, _mode in conditions:
            for leaf, ty in (("hypotheses", "std_msgs/msg/String"), ("reward", "std_msgs/msg/String"),
                             ("episode", "std_msgs/msg/String"), ("trajectory", "geometry_msgs/msg/PoseArray"),
                             ("pose", "geometry_msgs/msg/PoseStamped"),
                             ("belief", "std_msgs/msg/Float64MultiArray"), ("estimate", "std_msgs/msg/String")):
                ch[cond, leaf] = writer.add_channel(f"/{cond}/{leaf}", ty)
            writer.write(ch[cond, "hypotheses"], t, cdr.encode_string(
                json.dumps({"world": world.name, "hypotheses": list(world.hypotheses)})))
        extra = writer.add_channel("/diagnostics_extra", "std_msgs/msg/String") if extra_topics else None
        names = list(world.hypotheses if hypotheses is None else hypotheses)
        ts = model.trajectories
        for i in range(n_episodes):
            cond, mode = conditions[i % len(conditions)]
            hyp = names[int(rng.integers(len(names)))]
            j = int(model.sample(hyp, mode, rng)[0])
            states = ts.states(j)
            actions = ts.node_action[ts.path_nodes(j)[1:]].astype(np.int64)
            t += step_period_ns
            writer.write(ch[cond, "reward"], t, cdr.encode_string(hyp))
            t += 1000
            writer.write(ch[cond, "episode"], t, cdr.encode_string(json.dumps(
                {"event": "start", "episode": i, "world": world.name, "mode": mode})))
            centres = [((world.cell(int(s))[0] + 0.5) * cell_size, (world.cell(int(s))[1] + 0.5) * cell_size)
                       for s in states]
            writer.write(ch[cond, "trajectory"], t, cdr.encode_pose_array(t, frame, centres))
            for k, (x, y) in enumerate(centres):
                t += step_period_ns
                writer.write(ch[cond, "pose"], t, cdr.encode_pose_stamped(t, frame, x, y))
                if k == 0:
                    continue
                post = np.exp(batch_log_posterior(model.log_pi, states[:k], actions[:k], log_prior))
                t += 50_000
                writer.write(ch[cond, "belief"], t, cdr.encode_float64_multiarray(post.tolist()))
                best = int(np.argmax(post))
                entropy = float(-np.sum(post[post > 0] * np.log(post[post > 0])))
                writer.write(ch[cond, "estimate"], t, cdr.encode_string(json.dumps(
                    {"episode": i, "step": k, "hypothesis": world.hypotheses[best],
                     "probability": float(post[best]), "entropy": entropy})))
            if extra is not None:
                writer.write(extra, t, cdr.encode_string("hello"))
            t += 1000
            writer.write(ch[cond, "episode"], t, cdr.encode_string(json.dumps(
                {"event": "end", "episode": i, "world": world.name, "mode": mode, "steps": len(actions)})))
            truth.append(SyntheticEpisode(cond, i, hyp, mode, tuple(int(s) for s in states)))
    finally:
        if close:
            writer.close()
        else:
            writer.flush()
            writer._stream.close()  # as if the process died here: no summary, no footer
    return truth
