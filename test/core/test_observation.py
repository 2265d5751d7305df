"""The observation pipeline (core.observation): continuous motion decodes to the discrete steps."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support.motion import random_walk, random_world, render
from support.worlds import tiny, walled

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.observation import (
    QUIET,
    CellTracker,
    ObservationPipeline,
    ObserverConfig,
    ObserverModel,
    Sample,
    decode_positions,
    literal_posterior_batch,
    literal_posterior_rows,
    track_in_cells,
)
from pedirl_ros.core.world import GridFrame


def cells_of(world, states) -> list[tuple[int, int]]:
    return [world.cell(int(s)) for s in states]


def feed_all(tracker: CellTracker, points, score=None):
    steps, refusals = [], []
    for x, y, *rest in points:
        out = tracker.feed(Sample(x, y, rest[0] if rest else None), score)
        steps += list(out.steps)
        if out.refusal:
            refusals.append(out.refusal[0])
    return steps, refusals


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), width=st.integers(3, 7), height=st.integers(3, 7),
       walls=st.floats(0.0, 0.25), n_steps=st.integers(1, 15), rate=st.floats(5.0, 100.0),
       spacing=st.floats(0.03, 0.15), radius=st.floats(0.0, 0.45), noise=st.floats(0.0, 0.15),
       drop=st.floats(0.0, 0.2), cell_size=st.floats(0.2, 3.0), yaw=st.floats(-math.pi, math.pi),
       ox=st.floats(-50, 50), oy=st.floats(-50, 50))
def test_continuous_motion_decodes_to_the_discrete_steps(seed, width, height, walls, n_steps, rate, spacing,
                                                        radius, noise, drop, cell_size, yaw, ox, oy):
    rng = np.random.default_rng(seed)
    world = random_world(rng, width, height, walls)
    path = random_walk(world, rng, n_steps)
    placement = GridFrame(cell_size, ox, oy, yaw)
    points = render(path, placement, spacing=spacing, radius=radius, noise=noise, drop=drop, rng=rng, rate=rate)
    tracker = CellTracker(world, placement)
    steps, refusals = feed_all(tracker, points)
    decoded = [world.cell(steps[0].state)] + [world.cell(s.next_state) for s in steps] if steps else [path[0]]
    assert decoded == path
    assert refusals == []


class _GeneralPathTracker(CellTracker):
    """The tracker with its dwelling shortcut disabled: every position through the general rules."""

    def feed(self, sample, score=None):
        self._cell = (-(10**6), -(10**6))  # matches no position: the shortcut never applies
        return super().feed(sample, score)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), margin=st.sampled_from([0.0, 0.125, 0.2, 0.25, 0.375]),
       exact=st.booleans(), cell_size=st.floats(0.2, 3.0), yaw=st.floats(-math.pi, math.pi))
def test_the_dwelling_shortcut_decides_as_the_general_rules(seed, margin, exact, cell_size, yaw):
    """Positions on a 1/8-cell lattice (exactly on cell edges and on the margin when `exact`, the grid placed
    as is), in walls, off the grid, NaN, inf, stamps going back, another frame: every outcome and the
    tracker's state after it are those of the general rules; and asking `dwelling` first, feeding only when it
    says no (the observer node's way with a robot's stream), gives the same outcomes and states too."""
    rng = np.random.default_rng(seed)
    world = random_world(rng, 5, 4, 0.2)
    placement = GridFrame() if exact else GridFrame(cell_size, 1.5, -2.0, yaw)
    fast, general, asked = (cls(world, placement, margin=margin, frame_id="map")
                            for cls in (CellTracker, _GeneralPathTracker, CellTracker))
    u, v, stamp = 2.5, 1.5, 0
    for k in range(400):
        u = float(np.clip(u + rng.integers(-2, 3) / 8, -1.0, 6.0))
        v = float(np.clip(v + rng.integers(-2, 3) / 8, -1.0, 5.0))
        stamp += int(rng.integers(-1, 4))
        x, y = (u, v) if exact else placement.grid_to_point(u, v)
        if k % 97 == 96:
            x = math.nan
        if k % 89 == 88:
            y = -math.inf
        sample = Sample(x, y, stamp, "odom" if k % 53 == 52 else "map")
        if k % 150 == 149:
            for tracker in (fast, general, asked):
                tracker.reset()
        got, want = fast.feed(sample), general.feed(sample)
        assert got == want, (k, u, v)
        assert (fast.state, fast.last_stamp, fast.ended, fast._trail) == (
            general.state, general.last_stamp, general.ended, general._trail)
        if asked.dwelling(sample.x, sample.y, sample.stamp_ns, sample.frame_id):
            assert want is QUIET, (k, u, v)
        else:
            assert asked.feed(sample) == want, (k, u, v)
        assert (asked.state, asked.last_stamp, asked.ended, asked._trail) == (
            general.state, general.last_stamp, general.ended, general._trail)


def test_dwelling_is_true_only_inside_the_anchored_cell_past_the_margin():
    """By hand: not anchored, no; inside the cell by the margin, yes (the stamp kept, a band trail forgotten);
    on the margin's inner edge yes, just outside it no; NaN, inf, another frame, an earlier stamp: no, and
    nothing changed."""
    world = tiny()
    tracker = CellTracker(world, GridFrame(), margin=0.2, frame_id="map")
    cell = world.cell(world.start)
    cx, cy = cell[0] + 0.5, cell[1] + 0.5
    assert not tracker.dwelling(cx, cy, 1, "map")  # not anchored yet
    assert tracker.feed(Sample(cx, cy, 1, "map")).anchored == world.start
    tracker._trail[(cell[0] + 1, cell[1])] += 1  # as after a position in the band
    assert tracker.dwelling(cx + 0.1, cy - 0.1, 2, "map") and tracker.last_stamp == 2 and not tracker._trail
    assert tracker.dwelling(cell[0] + 0.2, cy, 3, "map")  # exactly the margin inside
    before = (tracker.state, tracker.last_stamp, dict(tracker._trail))
    for x, y, stamp, frame in ((cell[0] + 0.19, cy, 4, "map"), (cell[0] + 0.81, cy, 4, "map"),
                               (math.nan, cy, 4, "map"), (cx, math.inf, 4, "map"), (cx, cy, 4, "odom"),
                               (cx, cy, 2, "map")):
        assert not tracker.dwelling(x, y, stamp, frame), (x, y, stamp, frame)
        assert (tracker.state, tracker.last_stamp, dict(tracker._trail)) == before


def test_corner_cut_is_filled_through_the_cell_the_robot_crossed():
    world = tiny()  # 3x3, goal at (2, 2)
    tracker = CellTracker(world, GridFrame())
    # (0, 0) -> (1, 1) diagonally, passing through the lower-right part: cell (1, 0) side.
    points = [(0.5, 0.5), (0.85, 0.5), (1.05, 0.9), (1.15, 0.95), (1.5, 1.5)]
    steps, refusals = feed_all(tracker, points)
    assert refusals == []
    assert [world.cell(s.next_state) for s in steps] == [(1, 0), (1, 1)]
    assert all(s.filled for s in steps)
    tracker.reset()
    points = [(0.5, 0.5), (0.5, 0.85), (0.9, 1.05), (0.95, 1.15), (1.5, 1.5)]
    steps, _ = feed_all(tracker, points)
    assert [world.cell(s.next_state) for s in steps] == [(0, 1), (1, 1)]


def test_corner_cut_without_positions_between_takes_the_more_probable_fill():
    world = tiny()
    model = ObserverModel(world, ObserverConfig(temperature=0.5))
    pipeline = ObservationPipeline(model)
    pipeline.start()
    pipeline.feed(Sample(0.5, 0.5))
    update = pipeline.feed(Sample(1.5, 1.5))  # nothing seen in between
    chosen = [(s.state, s.action) for s in update.outcome.steps]
    alternatives = []
    for via in ((1, 0), (0, 1)):
        cells = [(0, 0), via, (1, 1)]
        sts = [world.state(c) for c in cells]
        alternatives.append([(sts[k], world.action_between(sts[k], sts[k + 1])) for k in range(2)])
    scores = [model.predictive_log_prob(model.log_prior, alt) for alt in alternatives]
    assert scores[0] != scores[1]
    assert chosen == alternatives[int(np.argmax(scores))]


def test_skipped_cell_is_filled():
    world = tiny()
    tracker = CellTracker(world, GridFrame())
    steps, refusals = feed_all(tracker, [(0.5, 0.5), (0.5, 2.5)])  # (0, 0) -> (0, 2), (0, 1) lost
    assert refusals == []
    assert [world.cell(s.next_state) for s in steps] == [(0, 1), (0, 2)]


def test_unexplained_jump_reanchors_and_is_counted():
    world = walled()  # 3x3, wall at (1, 1), goals at (0, 2) and (2, 0)
    tracker = CellTracker(world, GridFrame(), max_fill=2)
    _steps, refusals = feed_all(tracker, [(0.5, 0.5), (1.5, 0.5), (1.5, 2.5)])  # (1, 0) -> (1, 2): wall between
    assert refusals == ["jump"]
    assert world.cell(tracker.state) == (1, 2)
    steps2, refusals2 = feed_all(tracker, [(2.5, 2.5)])  # the episode goes on from the new anchor
    assert refusals2 == [] and [world.cell(s.next_state) for s in steps2] == [(2, 2)]


def test_dwelling_and_noise_in_the_band_are_silent():
    world = tiny()
    tracker = CellTracker(world, GridFrame())
    rng = np.random.default_rng(1)
    points = [(0.5 + d, 0.5 + e) for d, e in rng.uniform(-0.45, 0.45, (200, 2))]
    points += [(0.98, 0.5), (1.02, 0.5), (0.97, 0.5), (1.15, 0.5)]  # hovering on the edge, within the margin
    steps, refusals = feed_all(tracker, points)
    assert steps == [] and refusals == []
    steps, _ = feed_all(tracker, [(1.25, 0.5)])  # 0.25 inside (1, 0): entered
    assert [world.cell(s.next_state) for s in steps] == [(1, 0)]


def test_bad_positions_are_refused_and_the_next_good_one_is_used():
    world = walled()
    tracker = CellTracker(world, GridFrame(), frame_id="map")
    cases = [
        (Sample(math.nan, 0.5, 1, "map"), "not_finite"),
        (Sample(math.inf, 0.5, 1, "map"), "not_finite"),
        (Sample(0.5, 0.5, 1, "odom"), "wrong_frame"),
        (Sample(-3.0, 0.5, 1, "map"), "off_grid"),
        (Sample(1.5, 1.5, 1, "map"), "wall"),
        (Sample(0.5, 0.5, 1, "map", "bad_covariance", "covariance has NaN"), "bad_covariance"),
    ]
    for sample, reason in cases:
        assert tracker.feed(sample).refusal[0] == reason
    assert tracker.feed(Sample(0.5, 0.5, 10, "map")).anchored is not None
    assert tracker.feed(Sample(1.5, 0.5, 5, "map")).refusal[0] == "out_of_order"
    assert len(tracker.feed(Sample(1.5, 0.5, 11, "map")).steps) == 1


def test_after_absorbing_the_episode_is_over_until_start():
    world = walled()
    tracker = CellTracker(world, GridFrame())
    steps, refusals = feed_all(tracker, [(0.5, 0.5), (0.5, 1.5), (0.5, 2.5), (0.5, 2.5), (0.5, 1.5)])
    assert len(steps) == 2 and tracker.ended
    assert refusals == ["after_absorbing"]
    tracker.reset(start_cell=(2, 2))
    assert tracker.feed(Sample(0.5, 1.5)).anchored is None  # not the start cell: waits
    assert tracker.feed(Sample(2.5, 2.5)).anchored == world.state((2, 2))


def test_placement_round_trip_and_occupancy_grid_convention():
    p = GridFrame(0.5, 10.0, -2.0, math.pi / 2)
    # OccupancyGrid: cell (i, j) centre at origin + R(yaw) * ((i + 0.5) * res, (j + 0.5) * res).
    x, y = p.cell_center((2, 1))
    assert (x, y) == pytest.approx((10.0 - 0.75, -2.0 + 1.25))
    assert p.point_to_grid(x, y) == pytest.approx((2.5, 1.5))
    assert p.heading(1, 0) == pytest.approx(math.pi / 2)
    with pytest.raises(ModelError):
        ObserverConfig(cell_size=0.0)
    with pytest.raises(ModelError):
        ObserverConfig(entry_margin=0.5)


def test_replay_of_positions_equals_the_discrete_observer():
    world = tiny()
    model = ObserverModel(world, ObserverConfig())
    states = [world.state(c) for c in [(0, 0), (1, 0), (1, 1), (1, 2), (2, 2)]]
    actions = [world.action_between(a, b) for a, b in itertools.pairwise(states)]
    expected = model.posterior_path(np.array(states), np.array(actions))
    rng = np.random.default_rng(3)
    points = render([world.cell(s) for s in states], GridFrame(), spacing=0.1, radius=0.3, noise=0.1,
                    drop=0.1, rng=rng)
    decoded = decode_positions(ObservationPipeline(model), [Sample(x, y, t) for x, y, t in points])
    assert decoded.states.tolist() == states
    np.testing.assert_array_equal(decoded.posterior, expected)


def test_robot_positions_recorded_after_the_next_start_still_belong_to_their_episode():
    from pedirl_ros.bag.episodes import EpisodeBuilder

    b = EpisodeBuilder()
    b.reward("r", 1, "oo")
    b.reward("r", 2, "ox")
    assert b.pose("r", 3, 0.5, 0.5, stamp_ns=5, continuous=True) == []  # before any episode: skipped
    b.episode_event("r", 10, '{"event": "start", "episode": 1, "request": 1, "stamp_ns": 10}')
    b.pose("r", 11, 0.5, 0.5, stamp_ns=11, continuous=True)
    b.episode_event("r", 20, '{"event": "start", "episode": 2, "request": 2, "stamp_ns": 20}')
    assert b.pose("r", 21, 1.5, 0.5, stamp_ns=19, continuous=True) == []  # late, stamped before start 2
    done = b.pose("r", 22, 0.5, 0.5, stamp_ns=21, continuous=True)
    assert [e.episode_id for e in done] == ["1"] and done[0].positions.tolist() == [[0.5, 0.5], [1.5, 0.5]]
    (last,) = b.finish()
    assert last.episode_id == "2" and last.hypothesis == "ox" and last.positions.tolist() == [[0.5, 0.5]]


def test_analyze_a_robot_driven_recording_reproduces_the_online_beliefs(tmp_path):
    """No planner: the observer's status names its topic (odom), its observed_episode starts each episode,
    the odometry goes on between episodes; analyze must rebuild both episodes and their beliefs exactly."""
    import csv
    import json

    from pedirl_ros.bag import cdr
    from pedirl_ros.bag.writer import BagWriter
    from pedirl_ros.cli.main import main as pedirl
    from pedirl_ros.core.world import load_world

    world = load_world("exp2")
    grid = GridFrame(0.5, 1.0, 2.0, 0.2)
    config = ObserverConfig(cell_size=0.5, origin=(1.0, 2.0, 0.2), frame_id="map")
    paths = [[(0, 2), (1, 2), (1, 3), (2, 3), (3, 3), (4, 3), (4, 2), (5, 2)],
             [(0, 2), (0, 1), (1, 1), (1, 0), (2, 0), (3, 0), (4, 0), (4, 1), (5, 1), (5, 2)]]
    rng = np.random.default_rng(5)
    bag = tmp_path / "robot.mcap"
    t = 1_000_000_000
    with BagWriter(str(bag)) as w:
        status = w.add_channel("/r/status", "std_msgs/msg/String")
        odom = w.add_channel("/r/odom", "nav_msgs/msg/Odometry")
        started = w.add_channel("/r/observed_episode", "std_msgs/msg/String")
        belief = w.add_channel("/r/belief", "std_msgs/msg/Float64MultiArray")
        estimate = w.add_channel("/r/estimate", "std_msgs/msg/String")
        hyps = w.add_channel("/r/hypotheses", "std_msgs/msg/String")
        w.write(hyps, t, cdr.encode_string(json.dumps({"world": "exp2", "hypotheses": list(world.hypotheses)})))
        w.write(status, t, cdr.encode_string(json.dumps({"node": "/r/observer", "config": {
            "world": "exp2", "lambda": 2.0, "cell_size": 0.5, "grid_origin": [1.0, 2.0, 0.2], "frame_id": "map",
            "entry_margin": 0.2, "pose_type": "odometry", "pose_topic": "/r/odom", "model": "literal"}})))
        pipeline = ObservationPipeline(ObserverModel(world, config))  # what the node did online
        for k, cells in enumerate(paths, start=1):
            points = render(cells, grid, spacing=0.05, radius=0.3, noise=0.1, drop=0.1, rng=rng, dwell=10)
            pipeline.start()
            w.write(started, t, cdr.encode_string(json.dumps({"event": "start", "episode": k, "source": "robot"})))
            for x, y, _ in points:
                t += 20_000_000
                w.write(odom, t, cdr.encode_odometry(t, "map", x, y))
                update = pipeline.feed(Sample(x, y, t, "map"))
                for step, log_post in zip(update.outcome.steps, update.log_posteriors, strict=True):
                    w.write(belief, t + 1, cdr.encode_float64_multiarray(list(np.exp(log_post))))
                    w.write(estimate, t + 2, cdr.encode_string(json.dumps(
                        {"episode": k, "step": pipeline.steps.index(step) + 1, "source": "robot"})))
            assert [world.cell(s) for s in pipeline.states] == cells
    out = tmp_path / "analysis"
    assert pedirl(["analyze", str(bag), "-o", str(out), "--no-figures"]) == 0
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert [int(r["steps"]) for r in rows] == [len(p) - 1 for p in paths]
    assert all(float(r["belief_max_diff"]) == 0.0 and int(r["n_beliefs"]) == int(r["steps"]) for r in rows)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n_steps=st.integers(0, 15), drop=st.floats(0.0, 0.6),
       noise=st.floats(0.0, 0.3), temperature=st.floats(0.05, 5.0), jumps=st.booleans())
def test_offline_decoding_gives_the_nodes_step_by_step_beliefs_to_the_bit(seed, n_steps, drop, noise, temperature,
                                                                         jumps):
    """decode_positions computes the literal posteriors of a whole episode at once; the node feeds
    positions one at a time and updates after each step. Fills (with tie-breaks), refusals and jumps
    included, both give the same states, notes and beliefs, bit for bit, and leave the same observer."""
    rng = np.random.default_rng(seed)
    world = random_world(rng, 6, 5, 0.15)
    path = random_walk(world, rng, n_steps)
    points = render(path, GridFrame(), spacing=0.15, radius=0.3, noise=noise, drop=drop, rng=rng)
    samples = [Sample(x, y, t) for x, y, t in points]
    if jumps and len(samples) > 2:  # an unexplained move and a position off the grid
        samples.insert(len(samples) // 2, Sample(world.width + 5.0, 0.5))
        k = int(rng.integers(len(samples)))
        free = world.cell(int(rng.integers(world.n_states)))
        samples.insert(k, Sample(free[0] + 0.5, free[1] + 0.5))
    model = ObserverModel(world, ObserverConfig(temperature=temperature))

    node = ObservationPipeline(model)
    node.start()
    rows = [node.observer.posterior]
    for sample in samples:
        rows += [np.exp(lp) for lp in node.feed(sample).log_posteriors]
    node_joint = node.observer._log_joint.copy()

    offline = ObservationPipeline(model)
    decoded = decode_positions(offline, samples)
    assert decoded.states.tolist() == node.states
    assert decoded.actions.tolist() == [s.action for s in node.steps]
    assert np.array_equal(decoded.posterior, np.array(rows))
    assert np.array_equal(offline.observer._log_joint, node_joint)
    assert offline.observer.n_steps == len(node.steps)


def _centres(placement, cells, t0=0):
    return [Sample(*placement.grid_to_point(c[0] + 0.5, c[1] + 0.5), t0 + 1000 * i) for i, c in enumerate(cells)]


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n_episodes=st.integers(1, 14), temperature=st.floats(0.05, 5.0),
       cell_size=st.floats(0.2, 3.0), yaw=st.floats(-math.pi, math.pi), ox=st.floats(-50, 50), oy=st.floats(-50, 50))
def test_many_episodes_at_once_give_the_nodes_steps_and_beliefs_to_the_bit(seed, n_episodes, temperature, cell_size,
                                                                         yaw, ox, oy):
    """track_in_cells + literal_posterior_batch (what `pedirl analyze` runs on most episodes) against the node's
    pipeline fed one position at a time: every episode they take has the node's states, actions and beliefs,
    bit for bit, and the node refused and filled nothing in it; walks through cell centres are all taken;
    the others (a stamp that goes back, a move out of an absorbing cell, a skipped cell, noise into the
    hysteresis band, a position off the grid, a start cell not reached first) are left to the exact
    pipeline."""
    rng = np.random.default_rng(seed)
    world = random_world(rng, 6, 5, 0.15)
    placement = GridFrame(cell_size, ox, oy, yaw)
    model = ObserverModel(world, ObserverConfig(temperature=temperature, cell_size=cell_size, origin=(ox, oy, yaw)))
    episodes = []  # (samples, start cell, expected to be taken)
    for k in range(n_episodes):
        path = random_walk(world, rng, int(rng.integers(0, 12)))
        kind = k % 7
        samples = _centres(placement, path)
        start = None if k % 2 else path[0]
        if kind == 1:  # the last position again, stamped before the first
            samples.append(Sample(samples[-1].x, samples[-1].y, 0))
            samples[0] = Sample(samples[0].x, samples[0].y, 10)
        elif kind == 2:  # on out of an absorbing cell
            goal = next((s for s in range(world.n_states) if world.absorbing[s]), None)
            out = [] if goal is None else [ns for ns in world.next_state[goal] if ns >= 0 and ns != goal]
            if out:
                samples = _centres(placement, [world.cell(goal), world.cell(int(out[0]))])
                start = None
        elif kind == 3 and len(path) > 2:  # a cell skipped: a gap fill
            samples = _centres(placement, path[:1] + path[2:])
        elif kind == 4:
            points = render(path, placement, spacing=0.2, radius=0.3, noise=0.1, drop=0.3, rng=rng)
            samples = [Sample(x, y, t) for x, y, t in points]
        elif kind == 5:  # off the grid
            samples.insert(len(samples) // 2, Sample(*placement.grid_to_point(world.width + 3.0, 0.5)))
        elif kind == 6 and len(set(path)) > 1:  # the start cell is not where the positions begin
            start = next(c for c in path if c != path[0])
        episodes.append((samples, start, kind == 0 or (kind == 3 and len(path) <= 2)))
    tracked = track_in_cells(model, [np.array([(s.x, s.y) for s in e], dtype=float).reshape(-1, 2)
                                     for e, _, _ in episodes],
                             [np.array([-1 if s.stamp_ns is None else s.stamp_ns for s in e], dtype=np.int64)
                              for e, _, _ in episodes],
                             [start for _, start, _ in episodes])
    taken = [(k, t) for k, t in enumerate(tracked) if t is not None]
    posteriors = literal_posterior_batch(model, [t.step_states for _, t in taken], [t.actions for _, t in taken])
    for (k, t), posterior in zip(taken, posteriors, strict=True):
        samples, start, _ = episodes[k]
        node = ObservationPipeline(model)
        node.start(start)
        rows, refused = [node.observer.posterior], []
        for sample in samples:
            update = node.feed(sample)
            rows += [np.exp(lp) for lp in update.log_posteriors]
            refused += [update.outcome.refusal] if update.outcome.refusal else []
        assert refused == [] and not any(step.filled for step in node.steps)
        assert t.states.tolist() == node.states
        assert t.step_states.tolist() == [s.state for s in node.steps]
        assert t.actions.tolist() == [s.action for s in node.steps]
        assert np.array_equal(posterior, np.array(rows))
    assert all(tracked[k] is not None for k, (_, _, clean) in enumerate(episodes) if clean)
    assert tracked[0] is not None


@pytest.mark.parametrize("budget", [1, 40, 1 << 21])
def test_posteriors_of_many_episodes_in_groups_within_the_memory_budget(monkeypatch, budget) -> None:
    """literal_posterior_batch pads each group of episodes to its longest; with any budget for a group (one
    episode per group, a few, all) every episode's rows are literal_posterior_rows' to the bit."""
    import pedirl_ros.core.observation as observation

    monkeypatch.setattr(observation, "_BATCH_VALUES", budget)
    rng = np.random.default_rng(7)
    world = random_world(rng, 6, 5, 0.15)
    model = ObserverModel(world, ObserverConfig(temperature=0.7))
    walks = []
    for n in (0, 3, 40, 1, 0, 12, 200, 5):
        cells = random_walk(world, rng, n)
        states = np.array([world.state(c) for c in cells], dtype=np.int64)
        actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)],
                           dtype=np.int64)
        walks.append((states[:-1] if len(actions) else states[:0], actions))
    got = literal_posterior_batch(model, [s for s, _ in walks], [a for _, a in walks])
    assert len(got) == len(walks)
    for (states, actions), rows in zip(walks, got, strict=True):
        assert rows.shape == (len(actions) + 1, world.n_hypotheses)
        assert np.array_equal(rows, literal_posterior_rows(model, states, actions))
