"""The demo's read-back (no ROS): the package's reader on a recording with a known truth gives the table, the
verdict and the robot check that the truth does."""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from pedirl_ros import demo
from pedirl_ros.bag.synthetic import write_synthetic
from pedirl_ros.core.legibility import steps_to_threshold
from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import log_prior_from


def _cells(table: str) -> dict[str, list[str]]:
    """Row name -> its cells (empty ones too), split at the columns of the dashes line."""
    lines = table.splitlines()
    spans, at = [], 0
    for dashes in lines[1].split("  "):
        spans.append((at, at + len(dashes)))
        at += len(dashes) + 2
    rows = [[line[a:b].strip() for a, b in spans] for line in lines[2:]]
    return {row[0]: row for row in rows}


def test_table_verdict_and_robot_check_from_a_recording(exp2, tmp_path) -> None:
    path = tmp_path / "demo.mcap"
    truth = write_synthetic(path, exp2, 8, np.random.default_rng(3))  # default lambda 2, in show/ and do/
    episodes = demo.read_episodes(path, exp2)
    assert [(e.condition, int(e.episode_id)) for e in episodes] == [(t.condition, t.episode_id) for t in truth]
    log_pi = doing_log_policy(value_iteration(exp2), 2.0)
    log_prior = log_prior_from(None, exp2.n_hypotheses)
    table = _cells(demo.summary_table(exp2, episodes))
    finals: dict[str, list[tuple[float, bool]]] = {"show": [], "do": []}
    last = {(t.condition, t.hypothesis): t for t in truth}  # the table shows a hypothesis' last episode
    for (cond, h), t in last.items():
        column = 1 if cond == "show" else 4
        states = np.array(t.states)
        actions = np.array([exp2.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
        post = np.array([np.exp(batch_log_posterior(log_pi, states[:k], actions[:k], log_prior))
                         for k in range(1, len(states))])
        p_true = post[:, exp2.hypothesis_index(h)]
        first = steps_to_threshold(p_true, demo.THRESHOLD)
        assert table[h][column:column + 3] == [str(len(actions)), f"{p_true[-1]:.3f}",
                                               "never" if first is None else str(first)]
    for t in truth:
        states = np.array(t.states)
        actions = np.array([exp2.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
        post = np.exp(batch_log_posterior(log_pi, states[:-1], actions, log_prior))
        finals[t.condition].append((post[exp2.hypothesis_index(t.hypothesis)], int(np.argmax(post)) ==
                                    exp2.hypothesis_index(t.hypothesis)))
    for h in exp2.hypotheses:
        for cond, column in (("show", 1), ("do", 4)):
            if (cond, h) not in last:
                assert table[h][column] == "missing"
    args = argparse.Namespace(temperature=2.0, alpha=1.0, l_max=11)
    expected = [f"{mode} mean final P(true) {np.mean([p for p, _ in finals[ns]]):.3f}, best guess right "
                f"{sum(r for _, r in finals[ns])}/{len(finals[ns])}" for ns, mode in demo.CONDITIONS]
    assert demo.verdict(exp2, episodes, args) == (f"verdict: {'; '.join(expected)} (literal observer; lambda 2, "
                                                  "alpha 1, l_max 11)")
    # the observer on the planned cells gives the recorded beliefs; under another lambda every one differs
    assert demo.robot_check(exp2, episodes, 2.0) == []
    lines = demo.robot_check(exp2, episodes, 0.5)
    assert len(lines) == len(episodes)
    assert all(line.endswith("the same cells, a different belief (observer parameters differ?)") for line in lines)

