"""The observer's EpisodeSequencer (pedirl_ros/nodes/sequencer.py): `episode` events and poses arrive on two
topics in any interleaving, and come out in the planner's order. No ROS needed: plain objects stand in for
messages, a fake clock for time.
"""

from __future__ import annotations

import random

import pytest

from pedirl_ros.nodes.sequencer import EpisodeSequencer


class Clock:
    def __init__(self) -> None:
        self.now = 0

    def __call__(self) -> int:
        return self.now


def planner_stream(lengths: list[int]) -> list[tuple[str, object]]:
    """What a planner publishes: start (n_steps), n_steps + 1 poses, end; per episode."""
    out: list[tuple[str, object]] = []
    for k, n in enumerate(lengths, start=1):
        out.append(("event", {"event": "start", "episode": k, "n_steps": n}))
        out += [("pose", (k, i)) for i in range(n + 1)]
        out.append(("event", {"event": "end", "episode": k, "n_steps": n}))
    return out


def run(arrivals: list[tuple[str, object]], clock: Clock | None = None) -> tuple[list, EpisodeSequencer]:
    handled: list = []
    seq = EpisodeSequencer(lambda msg, event: handled.append(("event", event)),
                           lambda msg: handled.append(("pose", msg)), clock=clock or Clock())
    for kind, item in arrivals:
        if kind == "event":
            seq.event(None, item)
        else:
            seq.pose(item)
    return handled, seq


def interleave(stream: list[tuple[str, object]], rng: random.Random) -> list[tuple[str, object]]:
    """Any merge of the two topics that keeps each topic's own order (what DDS guarantees), after the first
    start event: counting begins with the first start seen (the node takes `episode` before `pose` when both
    are ready, and the planner sends its first pose one step period after the start)."""
    events = [x for x in stream if x[0] == "event"]
    poses = [x for x in stream if x[0] == "pose"]
    out = [events.pop(0)]
    while events or poses:
        source = events if (events and (not poses or rng.random() < 0.3)) else poses
        out.append(source.pop(0))
    return out


@pytest.mark.parametrize("seed", range(40))
def test_any_interleaving_comes_out_in_planner_order(seed: int) -> None:
    rng = random.Random(seed)
    stream = planner_stream([rng.randint(1, 12) for _ in range(rng.randint(1, 8))])
    handled, seq = run(interleave(stream, rng))
    assert handled == stream
    assert seq.held == 0 and seq.resynced == 0


def test_in_order_arrival_is_never_held() -> None:
    stream = planner_stream([3, 5])
    handled, seq = run(stream)
    assert handled == stream and seq.reordered == 0


def test_without_n_steps_nothing_is_counted() -> None:
    """Hand-written events (no n_steps) and stray poses are handled at once, as they come."""
    arrivals = [("pose", "a"), ("event", {"event": "start"}), ("pose", "b"), ("event", {"event": "end"}),
                ("pose", "c"), ("event", {"event": "start", "n_steps": "9"}), ("pose", "d")]
    handled, seq = run(arrivals)
    assert handled == arrivals and seq.reordered == 0


def test_a_lost_pose_releases_the_held_events_after_hold_time() -> None:
    clock = Clock()
    stream = planner_stream([3, 2])
    lost = stream.index(("pose", (1, 2)))
    start2 = stream.index(("event", {"event": "start", "episode": 2, "n_steps": 2}))
    first, later = stream[:lost] + stream[lost + 1: start2 + 1], stream[start2 + 1:]
    handled, seq = run(first, clock)
    # Episode 1 waits for its missing pose: its end and episode 2's start are held.
    assert handled == [*stream[:lost], ("pose", (1, 3))]
    clock.now += seq._hold_ns - 1
    seq.release_overdue()
    seq.release_overdue()
    assert seq.held == 2
    clock.now += 1
    seq.release_overdue()
    assert handled == first and seq.held == 0 and seq.resynced == 1
    for kind, item in later:  # episode 2 is counted again
        seq.event(None, item) if kind == "event" else seq.pose(item)
    assert handled == first + later and seq.held == 0


def test_a_lost_start_releases_the_held_poses() -> None:
    clock = Clock()
    stream = planner_stream([2, 2])
    start2 = stream.index(("event", {"event": "start", "episode": 2, "n_steps": 2}))
    arrivals = stream[:start2] + stream[start2 + 1:]
    # Before episode 2's end arrives, its poses wait (hold_ns at most) for a start that never comes ...
    handled, seq = run(arrivals[:-1], clock)
    assert handled == stream[:start2]
    clock.now += seq._hold_ns
    seq.release_overdue()  # something arrived since the last look: not yet
    assert handled == stream[:start2]
    seq.release_overdue()
    assert handled == arrivals[:-1] and seq.remaining is None
    # ... and episode 2's end, arriving while they wait, shows at once that the start was lost.
    handled, seq = run(arrivals, Clock())
    assert handled == arrivals and seq.held == 0 and seq.resynced == 1


def test_a_lost_middle_pose_is_resynchronised_at_the_final_pose() -> None:
    """Without evidence the count would shift every later episode by one; the episode's final pose (on an
    absorbing cell) ends its count, so the next episode is counted right again."""
    lengths = [3, 2, 4]
    stream = planner_stream(lengths)
    arrivals = [x for x in stream if x != ("pose", (1, 1))]
    handled: list = []
    seq = EpisodeSequencer(lambda msg, event: handled.append(("event", event)),
                           lambda msg: handled.append(("pose", msg)),
                           is_final=lambda msg: msg[1] == lengths[msg[0] - 1], clock=Clock())
    rng = random.Random(3)
    for kind, item in interleave(arrivals, rng):
        seq.event(None, item) if kind == "event" else seq.pose(item)
    assert handled == arrivals and seq.held == 0 and seq.resynced == 1


def test_a_backlog_is_not_a_loss() -> None:
    """Held past hold_ns, but poses keep arriving between two looks: nothing is released early."""
    clock = Clock()
    stream = planner_stream([4, 4])
    end1 = stream.index(("event", {"event": "end", "episode": 1, "n_steps": 4}))
    events_first = [x for x in stream[: end1 + 2] if x[0] == "event"]
    poses_1 = [x for x in stream[: end1] if x[0] == "pose"]
    handled, seq = run(events_first + poses_1[:2], clock)
    for item in poses_1[2:]:
        clock.now += 10 * seq._hold_ns
        seq.release_overdue()
        seq.pose(item[1])
    seq.release_overdue()
    assert seq.resynced == 0
    assert handled[: len(poses_1) + 1] == stream[: len(poses_1) + 1]


def held_late_start(alive: list[bool]) -> tuple[list, EpisodeSequencer, Clock, list]:
    """Episode 2's poses arrive before its start (hold_ns 10, alive_hold_ns 100); returns what was handled,
    the sequencer, its clock and the planner's stream."""
    stream = planner_stream([2, 2])
    start2 = stream.index(("event", {"event": "start", "episode": 2, "n_steps": 2}))
    clock = Clock()
    handled: list = []
    seq = EpisodeSequencer(lambda msg, event: handled.append(("event", event)),
                           lambda msg: handled.append(("pose", msg)), clock=clock,
                           hold_ns=10, alive_hold_ns=100, source_alive=lambda: alive[0])
    for kind, item in stream[:start2] + stream[start2 + 1:start2 + 4]:
        seq.event(None, item) if kind == "event" else seq.pose(item)
    assert handled == stream[:start2] and seq.held == 3
    seq.release_overdue()  # arrivals since the last look
    return handled, seq, clock, stream


def test_a_live_planner_is_waited_for_longer_and_a_gone_one_is_not() -> None:
    """A start delayed by a lossy network while its planner still publishes arrives late, not never: the
    held poses wait `alive_hold_ns`; once the planner is gone they are released after `hold_ns` as before."""
    handled, seq, clock, stream = held_late_start([True])
    start2 = stream.index(("event", {"event": "start", "episode": 2, "n_steps": 2}))
    clock.now += 50
    seq.release_overdue()
    assert seq.held == 3 and seq.resynced == 0  # past hold_ns, but the planner is alive
    seq.event(None, stream[start2][1])  # the repaired start arrives: everything in the planner's order
    assert handled == stream[:start2 + 4] and seq.held == 0 and seq.resynced == 0

    _, seq, clock, _ = held_late_start([False])
    clock.now += 10
    seq.release_overdue()
    assert seq.held == 0 and seq.resynced == 1  # planner gone: the start is lost, poses go as they came

    _, seq, clock, _ = held_late_start([True])  # a live planner whose start never reaches this reader
    clock.now += 99
    seq.release_overdue()
    assert seq.held == 3
    clock.now += 1
    seq.release_overdue()
    assert seq.held == 0 and seq.resynced == 1  # bounded by alive_hold_ns
