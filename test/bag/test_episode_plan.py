"""Each episode's plan (the planner's `trajectory`, published just before its start event) and the cells its
`estimate`s name: the plan goes to the episode it was made for whichever of the two writers' messages the
recorder got first; an observer's own (robot-driven) episode takes none."""

from __future__ import annotations

import json

from pedirl_ros.bag.episodes import EpisodeBuilder

PLAN_1 = ((0.5, 0.5), (1.5, 0.5))
PLAN_2 = ((0.5, 0.5), (0.5, 1.5), (0.5, 2.5))


def _builder() -> EpisodeBuilder:
    b = EpisodeBuilder()
    b.hypotheses("show", json.dumps({"world": "exp2", "hypotheses": ["ooo", "xxx"]}))
    b.reward("show", 0, "ooo")
    b.reward("show", 1, "xxx")
    return b


def _event(event: str, n: int, **extra) -> str:
    return json.dumps({"event": event, "episode": n, "world": "exp2", "mode": "showing", "request": n,
                       "n_steps": n, **extra})


def _episode(b: EpisodeBuilder, t: int, n: int, plan, *, plan_first: bool, truth: str) -> list:
    """One planner episode at time t, its plan recorded before or after its start event."""
    out = []
    if plan_first:
        b.trajectory("show", t, plan)
    out += b.episode_event("show", t + 1, _event("start", n))
    if not plan_first:
        b.trajectory("show", t + 2, plan)
    for k, (x, y) in enumerate(plan):
        out += b.pose("show", t + 3 + k, x, y)
        if k:
            b.belief("show", t + 3 + k, (0.5, 0.5))
            b.estimate("show", t + 3 + k, json.dumps({"episode": n, "step": k, "cell": [int(x), int(y)]}))
    out += b.episode_event("show", t + 9, _event("end", n, hypothesis=truth))
    return out


def test_a_plan_belongs_to_its_episode_in_either_order() -> None:
    for first in (True, False):
        b = _builder()
        episodes = _episode(b, 10, 1, PLAN_1, plan_first=first, truth="ooo")
        episodes += _episode(b, 20, 2, PLAN_2, plan_first=first, truth="xxx")
        episodes += b.finish()
        assert [e.trajectory.tolist() for e in episodes] == [list(map(list, PLAN_1)), list(map(list, PLAN_2))]
        assert [e.planned_steps for e in episodes] == [1, 2]
        assert [e.estimate_cells for e in episodes] == [((1, 0),), ((0, 1), (0, 2))]
        assert not b.notes, b.notes


def test_a_robot_driven_episode_takes_no_plan_and_an_unclaimed_plan_is_replaced() -> None:
    b = _builder()
    episodes = b.episode_event("show", 1, json.dumps({"event": "start", "episode": 1, "source": "robot"}))
    b.trajectory("show", 2, PLAN_1)  # not the robot's: it waits for a planner's start
    b.trajectory("show", 3, PLAN_2)  # a newer plan before any start replaces it
    assert b.notes == ["show: a trajectory at t=3 replaced one no episode start followed"]
    episodes += b.episode_event("show", 4, _event("start", 1))
    episodes += b.finish()
    robot, planned = episodes
    assert robot.trajectory.shape == (0, 2) and robot.planned_steps is None
    assert planned.trajectory.tolist() == list(map(list, PLAN_2))
    assert not planned.trajectory.flags.writeable


def test_a_late_recorders_latched_plan_is_an_earlier_episodes_by_its_stamp() -> None:
    """A recorder that starts late gets the last plan (latched) of an episode whose start it missed: stamped
    before the next start event, it is not that episode's, even when that episode's own plan comes after it."""
    b = _builder()
    b.trajectory("show", 1, PLAN_1, stamp_ns=50)  # the latched plan of an episode before the recording
    episodes = b.episode_event("show", 2, _event("start", 2, stamp_ns=100))
    b.trajectory("show", 3, PLAN_2, stamp_ns=101)  # its own plan, recorded after its start event
    episodes += b.episode_event("show", 4, _event("end", 2, hypothesis="xxx"))
    episodes += b.finish()
    assert [e.trajectory.tolist() for e in episodes] == [list(map(list, PLAN_2))]
    assert any("stamped 50, before episode 2 began" in n for n in b.notes), b.notes
