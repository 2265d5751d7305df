"""Synthetic recordings that follow the topic contract, written with the recorder's BagWriter, no ROS.

For tests and the benchmark: episodes sampled from the model (showing in ``show/``, doing in ``do/``),
the poses of every visited cell, and after each step the literal observer's posterior computed in
batch (core.observer.batch_log_posterior: the independent form of what the observer node computes
incrementally). Ground truth is known, so an analysis of the file can be checked against it.
"""

from __future__ import annotations

import heapq
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pedirl_ros.bag import cdr
from pedirl_ros.bag.writer import BagWriter
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.observation import DEFAULT_ENTRY_MARGIN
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
    reward_batch: int = 3,
    refused_every: int = 0,
    observer_model: str = "literal",
) -> list[SyntheticEpisode]:
    """Write `n_episodes` (alternating over `conditions`) to `path`; returns the ground truth.

    close=False leaves the file as a killed writer would (chunks flushed, no summary, no footer).
    extra_topics adds a topic outside the contract. `hypotheses` restricts the rewards drawn.
    reward_batch: rewards sent at once per condition (queued by the planner); refused_every: every
    n-th reward names no hypothesis (the planner refuses it; 0 = never). observer_model "pragmatic":
    the beliefs are the pragmatic observer's (core.pragmatic, batch form over the prefix tree).
    Returned in condition order, then episode id.
    """
    params = ModelParams() if params is None else params
    model = build_model(world, params)
    log_prior = log_prior_from(None if params.prior is None else np.array(params.prior), world.n_hypotheses)
    frame = "map"
    t0 = 1_700_000_000_000_000_000
    names = list(world.hypotheses if hypotheses is None else hypotheses)
    pragmatic = None
    if observer_model == "pragmatic":
        from pedirl_ros.core.pragmatic import PragmaticObserver, pragmatic_posterior_path

        pragmatic = PragmaticObserver(model, log_prior)
    ts = model.trajectories
    truth: list[SyntheticEpisode] = []
    # Per condition, a list of (log time, leaf, CDR bytes); merged by time at the end, as a recorder
    # would see two planner/observer pairs running at once. Rewards come in batches of `reward_batch`
    # (the planner queues them) and each start event names the reward it serves ("request").
    streams: dict[str, list[tuple[int, str, bytes]]] = {}
    conds = [c for c, _m in conditions]
    per_cond = [list(range(k, n_episodes, len(conditions))) for k in range(len(conditions))]
    for (cond, mode), indices in zip(conditions, per_cond, strict=True):
        out = streams[cond] = []
        t = t0
        observer_cfg = {"world": world.name, "lambda": params.temperature,
                        "prior": [] if params.prior is None else list(params.prior),
                        "cell_size": cell_size, "entry_margin": DEFAULT_ENTRY_MARGIN, "model": observer_model}
        out.append((t, "hypotheses", cdr.encode_string(json.dumps(
            {"world": world.name, "hypotheses": list(world.hypotheses), "source": world.source}))))
        out.append((t, "status", cdr.encode_string(json.dumps({"node": f"/{cond}/observer",
                                                                     "config": observer_cfg}))))
        request = 0
        pending: list[tuple[int, str]] = []
        for n in range(len(indices)):
            if not pending:
                for _ in range(min(reward_batch, len(indices) - n)):
                    if refused_every and (request + 1) % refused_every == 0:
                        request += 1
                        t += 1000
                        out.append((t, "reward", cdr.encode_string("no-such-reward")))
                    request += 1
                    hyp = names[int(rng.integers(len(names)))]
                    pending.append((request, hyp))
                    t += 1000
                    out.append((t, "reward", cdr.encode_string(hyp)))
            number, hyp = pending.pop(0)
            j = int(model.sample(hyp, mode, rng)[0])
            states = ts.states(j)
            actions = ts.node_action[ts.path_nodes(j)[1:]].astype(np.int64)
            info = {"episode": n + 1, "world": world.name, "mode": mode, "request": number,
                    "n_steps": len(actions), "lambda": params.temperature}
            t += step_period_ns
            out.append((t, "episode", cdr.encode_string(json.dumps({"event": "start", **info}))))
            centres = [((world.cell(int(s))[0] + 0.5) * cell_size, (world.cell(int(s))[1] + 0.5) * cell_size)
                       for s in states]
            out.append((t, "trajectory", cdr.encode_pose_array(t, frame, centres)))
            prag = None if pragmatic is None else pragmatic_posterior_path(pragmatic, j)
            for k, (x, y) in enumerate(centres):
                t += step_period_ns
                out.append((t, "pose", cdr.encode_pose_stamped(t, frame, x, y)))
                if k == 0:
                    continue
                if prag is None:
                    post = np.exp(batch_log_posterior(model.log_pi, states[:k], actions[:k], log_prior))
                else:
                    post = prag[k]
                best = int(np.argmax(post))
                entropy = float(-np.sum(post[post > 0] * np.log(post[post > 0])))
                out.append((t + 50_000, "belief", cdr.encode_float64_multiarray(post.tolist())))
                out.append((t + 60_000, "estimate", cdr.encode_string(json.dumps(
                    {"episode": n + 1, "step": k, "cell": list(world.cell(int(states[k]))),
                     "hypothesis": world.hypotheses[best],
                     "probability": float(post[best]), "entropy": entropy}))))
            t += step_period_ns
            # as the planner does: the end event names the demonstrated hypothesis
            out.append((t, "episode", cdr.encode_string(json.dumps({"event": "end", **info, "hypothesis": hyp}))))
            truth.append(SyntheticEpisode(cond, n + 1, hyp, mode, tuple(int(s) for s in states)))
    if extra_topics:
        streams["_extra"] = [(t0 + k, "extra", cdr.encode_string("hello")) for k in range(3)]

    writer = BagWriter(path, chunk_size=chunk_size, overwrite=True)
    try:
        writer.add_metadata("pedirl", {
            "world": world.name, "lambda": repr(params.temperature), "alpha": repr(params.alpha),
            "l_max": str(params.l_max), "p_min": repr(params.p_min), "cell_size": repr(cell_size),
            "conditions": json.dumps(conds),
        })
        types = {"hypotheses": "std_msgs/msg/String", "reward": "std_msgs/msg/String",
                 "episode": "std_msgs/msg/String", "trajectory": "geometry_msgs/msg/PoseArray",
                 "pose": "geometry_msgs/msg/PoseStamped", "belief": "std_msgs/msg/Float64MultiArray",
                 "estimate": "std_msgs/msg/String", "status": "std_msgs/msg/String",
                 "extra": "std_msgs/msg/String"}
        channels: dict[tuple[str, str], int] = {}
        merged = heapq.merge(*([(t, c, leaf, data) for t, leaf, data in events] for c, events in streams.items()))
        for t, cond, leaf, data in merged:
            key = (cond, leaf)
            if key not in channels:
                topic = "/diagnostics_extra" if leaf == "extra" else f"/{cond}/{leaf}"
                channels[key] = writer.add_channel(topic, types[leaf])
            writer.write(channels[key], t, data)
    finally:
        if close:
            writer.close()
        else:
            writer.flush()
            writer._stream.close()  # as if the process died here: no summary, no footer
    truth.sort(key=lambda e: (e.condition != conds[0], e.episode_id))
    return truth


# --------------------------------------------------------------------------- hand-made recordings

CONTRACT_MESSAGE_TYPES = {
    "hypotheses": "std_msgs/msg/String", "reward": "std_msgs/msg/String", "episode": "std_msgs/msg/String",
    "trajectory": "geometry_msgs/msg/PoseArray", "pose": "geometry_msgs/msg/PoseStamped",
    "belief": "std_msgs/msg/Float64MultiArray", "estimate": "std_msgs/msg/String",
    "status": "std_msgs/msg/String",
}
"""Topic leaf -> type, for `episode_events`."""


def episode_events(
    condition: str,
    t0: int,
    *,
    world: World,
    hypothesis: str,
    cells: Sequence[tuple[int, int]],
    beliefs: Sequence[Sequence[float]],
    episode_id: int = 1,
    request: int = 1,
    mode: str = "showing",
    cell_size: float = 1.0,
    step_ns: int = 10_000_000,
    reward: bool = True,
    end: bool = True,
) -> list[tuple[int, str, str, bytes]]:
    """The contract messages of one episode, (log time, topic, type, CDR bytes), in time order.

    `beliefs[k]` is published after pose k + 1 (the posterior after step k + 1), with an estimate
    naming step k + 1; reward=False / end=False leave out the reward message / the end event.
    """
    out: list[tuple[int, str, str, bytes]] = []
    t = t0

    def put(leaf: str, data: bytes) -> None:
        out.append((t, f"/{condition}/{leaf}" if condition else f"/{leaf}", CONTRACT_MESSAGE_TYPES[leaf], data))

    if reward:
        put("reward", cdr.encode_string(hypothesis))
    t += step_ns
    info = {"episode": episode_id, "world": world.name, "mode": mode, "request": request,
            "n_steps": len(cells) - 1}
    put("episode", cdr.encode_string(json.dumps({"event": "start", **info})))
    for k, (x, y) in enumerate(cells):
        t += step_ns
        put("pose", cdr.encode_pose_stamped(t, "map", (x + 0.5) * cell_size, (y + 0.5) * cell_size))
        if 0 < k <= len(beliefs):
            t += 1000
            put("belief", cdr.encode_float64_multiarray([float(p) for p in beliefs[k - 1]]))
            put("estimate", cdr.encode_string(json.dumps({"episode": episode_id, "step": k})))
    if end:
        t += step_ns
        put("episode", cdr.encode_string(json.dumps({"event": "end", **info})))
    return out


def write_events(path: str | os.PathLike, events: Sequence[tuple[int, str, str, bytes]], *,
                 metadata: dict[str, str] | None = None, close: bool = True, chunk_size: int = 256 * 1024) -> None:
    """Write (log time, topic, type, CDR bytes) messages, sorted by time, with a 'pedirl' metadata record."""
    writer = BagWriter(path, chunk_size=chunk_size, overwrite=True)
    try:
        if metadata is not None:
            writer.add_metadata("pedirl", metadata)
        channels: dict[str, int] = {}
        for t, topic, ty, data in sorted(events, key=lambda e: e[0]):
            if topic not in channels:
                channels[topic] = writer.add_channel(topic, ty)
            writer.write(channels[topic], t, data)
    finally:
        if close:
            writer.close()
        else:
            writer.flush()
            writer._stream.close()
