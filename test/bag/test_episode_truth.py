"""The truth of each episode in a recording: the planner's end event names it; older recordings fall back on
counting `reward` messages and say so; a recorder that missed the first rewards no longer shifts the truth."""

from __future__ import annotations

import json

from pedirl_ros.bag.episodes import EpisodeBuilder


def _start(n: int, request: int) -> str:
    return json.dumps({"event": "start", "episode": n, "world": "exp2", "mode": "showing", "request": request,
                       "n_steps": 1})


def _end(n: int, request: int, hypothesis: str | None) -> str:
    event = {"event": "end", "episode": n, "world": "exp2", "mode": "showing", "request": request, "n_steps": 1}
    return json.dumps(event | ({"hypothesis": hypothesis} if hypothesis else {}))


def _run(rewards_seen: list[str], truths: list[str], *, in_end: bool) -> tuple[list, list[str]]:
    b = EpisodeBuilder()
    b.hypotheses("show", json.dumps({"world": "exp2", "hypotheses": ["ooo", "oxo", "xxo", "all_ok"]}))
    episodes = []
    t = 0
    for name in rewards_seen:
        t += 1
        episodes += b.reward("show", t, name)
    for k, truth in enumerate(truths, start=1):
        t += 10
        episodes += b.episode_event("show", t, _start(k, k))
        episodes += b.pose("show", t + 1, 0.5, 2.5)
        episodes += b.pose("show", t + 2, 1.5, 2.5)
        episodes += b.episode_event("show", t + 3, _end(k, k, truth if in_end else None))
    episodes += b.finish()
    return episodes, b.notes


def test_end_event_truth_survives_missed_rewards() -> None:
    # the case: a short-lived publisher's first two rewards were not recorded
    truths = ["all_ok", "xxo", "oxo", "ooo"]
    episodes, notes = _run(truths[2:], truths, in_end=True)
    assert [e.hypothesis for e in episodes] == truths
    assert all(e.truth == "end event" for e in episodes)
    assert not any("never started" in n or "reward" in n for n in notes), notes


def test_older_recordings_count_rewards_and_say_so() -> None:
    truths = ["all_ok", "xxo", "oxo"]
    episodes, notes = _run(truths, truths, in_end=False)
    assert [e.hypothesis for e in episodes] == truths
    assert all(e.truth == "reward messages" for e in episodes)
    assert sum("the truth is taken from the `reward` messages" in n for n in notes) == 1
