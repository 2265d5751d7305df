"""An observer's output recorded late (a reliable topic repaired by retransmission, an observer that fell
behind): the beliefs and estimates that name an episode go to it, even when they come after the next
episodes started, and episodes are handed out in order, with a bound on what is held back."""

from __future__ import annotations

import json

from pedirl_ros.bag.episodes import HOLD_EPISODES, EpisodeBuilder

STEPS = 2


def _event(kind: str, n: int) -> str:
    return json.dumps({"event": kind, "episode": n, "world": "exp2", "mode": "doing", "request": n,
                       "n_steps": STEPS, **({"hypothesis": "ooo"} if kind == "end" else {})})


def _estimate(n: int, step: int, *, ended: bool | None = None, source: str = "planner") -> str:
    payload = {"episode": n, "source": source, "step": step, "cell": [step, 2]}
    if ended is not None:
        payload["ended"] = ended
    return json.dumps(payload)


def _observe(b: EpisodeBuilder, t: int, n: int, *, ended_flag: bool = True, source: str = "planner") -> int:
    """The observer's output for episode n: per step a belief (its first value names the episode and
    step) then an estimate."""
    for step in range(1, STEPS + 1):
        t += 1
        b.belief("do", t, (n + step / 10, 0.0))
        t += 1
        b.estimate("do", t, _estimate(n, step, ended=(step == STEPS) if ended_flag else None, source=source))
    return t


def _play(late: set[int], n_episodes: int = 4, **observe) -> list:
    """Episodes 1..n_episodes of the planner; the observer's output of those in `late` comes after the last
    episode ended (all of it, in order), the others' in time."""
    b = EpisodeBuilder()
    b.hypotheses("do", json.dumps({"world": "exp2", "hypotheses": ["ooo", "xxx"]}))
    out, t = [], 0
    for n in range(1, n_episodes + 1):
        t += 10
        out += b.episode_event("do", t, _event("start", n))
        if n not in late:
            t = _observe(b, t, n, **observe)
        t += 1
        out += b.episode_event("do", t, _event("end", n))
    for n in sorted(late):
        t = _observe(b, t, n, **observe)
    return out + b.finish()


def _beliefs(episode) -> list[float]:
    return [round(float(v), 3) for v in episode.belief[:, 0]] if episode.belief.size else []


def test_late_output_goes_to_the_episode_it_names() -> None:
    episodes = _play(late={2, 3})
    assert [e.episode_id for e in episodes] == ["1", "2", "3", "4"]
    for e in episodes:
        n = int(e.episode_id)
        assert _beliefs(e) == [n + 0.1, n + 0.2], e.episode_id
        assert e.belief_steps.tolist() == [1, 2]
        assert e.estimate_cells == ((1, 2), (2, 2))


def test_in_time_output_is_unchanged() -> None:
    episodes = _play(late=set())
    assert [_beliefs(e) for e in episodes] == [[n + 0.1, n + 0.2] for n in range(1, 5)]


def test_what_is_held_back_is_bounded() -> None:
    # The observer's output of the first episode comes only after HOLD_EPISODES + 2 more have closed: the
    # first is handed out without it (as it was) once more than HOLD_EPISODES wait, and its late output
    # then goes to the episode open at the time, as it would without the holding.
    n_episodes = HOLD_EPISODES + 3
    episodes = _play(late={1}, n_episodes=n_episodes)
    assert [e.episode_id for e in episodes] == [str(n) for n in range(1, n_episodes + 1)]
    assert len(episodes[0].belief) == 0
    assert _beliefs(episodes[-1]) == [n_episodes + 0.1, n_episodes + 0.2, 1.1, 1.2]


def test_without_the_ended_flag_or_from_a_robot_nothing_is_moved() -> None:
    # Older observers published no `ended`: an episode is then held until it has as many estimates as its
    # n_steps (or HOLD_EPISODES more have closed, or the recording ends), and late output still finds it.
    # A robot-driven episode's estimates are never moved: its ids are the observer's own.
    episodes = _play(late={2}, ended_flag=False)
    assert [_beliefs(e) for e in episodes] == [[n + 0.1, n + 0.2] for n in range(1, 5)]
    robot = _play(late={2}, source="robot")
    assert _beliefs(robot[1]) == []
    assert _beliefs(robot[3]) == [4.1, 4.2, 2.1, 2.2]


def test_late_output_of_a_robots_previous_episode_goes_to_it() -> None:
    # A robot's episode stays open for positions stamped before the next start that are recorded after it;
    # observer output naming it in that time goes to it as well.
    b = EpisodeBuilder()
    b.hypotheses("do", json.dumps({"world": "exp2", "hypotheses": ["ooo", "xxx"]}))

    def start(n: int, t: int) -> list:
        return b.episode_event("do", t, json.dumps(json.loads(_event("start", n)) | {"stamp_ns": t}))

    out = start(1, 10)
    out += b.pose("do", 11, 1.5, 2.5, stamp_ns=11, continuous=True)
    out += b.episode_event("do", 12, _event("end", 1))
    out += start(2, 20)
    _observe(b, 20, 1)  # recorded after episode 2 began
    out += b.pose("do", 30, 1.5, 2.5, stamp_ns=30, continuous=True)
    _observe(b, 30, 2)
    out += b.episode_event("do", 40, _event("end", 2))
    episodes = out + b.finish()
    assert [e.episode_id for e in episodes] == ["1", "2"]
    assert [_beliefs(e) for e in episodes] == [[1.1, 1.2], [2.1, 2.2]]
