"""Behavioural measures (Sections 3.2, 4.2.2) on small hand-written paths with answers worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from pedirl_ros.core import measures
from pedirl_ros.core.world import world_from_dict


def cells_to_states(world, cells):
    return [world.state(c) for c in cells]


# exp2, bottom row first:   y=2: . o p c c y   (start (0, 2))
#                           y=1: . o p p c .
def test_straight_path(exp2):
    path = cells_to_states(exp2, [(0, 2), (1, 2), (2, 2), (3, 2), (4, 2), (5, 2)])
    # colored visits: orange 1, purple 1, cyan 2 -> p = (1/4, 1/4, 1/2)
    expected = -(2 * 0.25 * math.log(0.25) + 0.5 * math.log(0.5))
    assert measures.variety_entropy(exp2, path) == pytest.approx(expected, rel=1e-12)
    # visited non-goal cells: . o p c c; from the first colored: o p c c -> 4/4
    assert measures.colored_preference(exp2, path) == 1.0
    assert measures.revisits(path) == 0
    assert measures.direction_changes(exp2, path) == 0
    assert not measures.swerving(exp2, path)


def test_white_detour_and_loop(exp2):
    # start, up (white), down (back to start), right onto orange, right purple, left orange, right, ...
    cells = [(0, 2), (0, 3), (0, 2), (1, 2), (2, 2), (1, 2), (2, 2), (3, 2), (4, 2), (5, 2)]
    path = cells_to_states(exp2, cells)
    # colored visits: o (1,2) x2, p (2,2) x2, c x2 -> uniform over 3 types
    assert measures.variety_entropy(exp2, path) == pytest.approx(math.log(3), rel=1e-12)
    # after the first colored cell (index 3): o p o p c c -> all colored
    assert measures.colored_preference(exp2, path) == 1.0
    # 10 visited cells, distinct: (0,2) (0,3) (1,2) (2,2) (3,2) (4,2) (5,2) = 7
    assert measures.revisits(path) == 3
    # actions ^ v > > < > > > > : changes at ^v, v>, ><, <> = 4
    assert measures.direction_changes(exp2, path) == 4
    assert measures.swerving(exp2, path)


def test_white_after_colored_lowers_preference(exp2):
    # (0,2) -> (1,2) o -> (0,2) white -> (1,2) o -> (2,2) p: visited from first colored: o . o p -> 3/4
    path = cells_to_states(exp2, [(0, 2), (1, 2), (0, 2), (1, 2), (2, 2)])
    assert measures.colored_preference(exp2, path) == pytest.approx(0.75)
    # only orange (2) and purple (1): counts (2, 1)
    p = np.array([2, 1]) / 3
    assert measures.variety_entropy(exp2, path) == pytest.approx(float(-(p * np.log(p)).sum()))


def test_no_colored_tile(exp2):
    path = cells_to_states(exp2, [(0, 2), (0, 3), (0, 4)])
    assert measures.variety_entropy(exp2, path) == 0.0
    assert math.isnan(measures.colored_preference(exp2, path))
    # one change of direction is not swerving
    two_turns = cells_to_states(exp2, [(0, 2), (0, 3), (1, 3), (1, 4)])
    assert measures.direction_changes(exp2, two_turns) == 2
    one_turn = cells_to_states(exp2, [(0, 2), (0, 3), (1, 3), (2, 3)])
    assert not measures.swerving(exp2, one_turn)


def test_colored_features_are_the_uncertain_ones(exp2):
    names = [exp2.features[f] for f in measures.colored_features(exp2)]
    assert names == ["orange", "purple", "cyan"]


GOALS = world_from_dict({
    "name": "goals",
    "grid": "& . .\n. . .\n. . #\n. . .",
    "legend": {
        ".": {"feature": "white"},
        "&": {"feature": "amp", "absorbing": True, "label": "&"},
        "#": {"feature": "hash", "absorbing": True, "label": "#"},
    },
    "start": [0, 0],
    "rewards": {"white": 0, "amp": 0, "hash": 0},
    "hypotheses": {"&": {"amp": 10}, "#": {"hash": 10}},
})


def test_showing_entrance():
    # & at (0, 3); entering it from the left is impossible here (x = 0), so from below is "not showing"
    up = [GOALS.state(c) for c in [(0, 0), (0, 1), (0, 2), (0, 3)]]
    assert measures.showing_entrance(GOALS, up) is False
    # a custom coding: & entered from below counts
    assert measures.showing_entrance(GOALS, up, entrances={"&": "^"}) is True
    # # has no coded entrance
    to_hash = [GOALS.state(c) for c in [(0, 0), (1, 0), (2, 0), (2, 1)]]
    assert measures.showing_entrance(GOALS, to_hash) is None
    # not ending in a goal
    assert measures.showing_entrance(GOALS, up[:-1]) is None
    m = measures.path_measures(GOALS, to_hash)
    assert m.direction_changes == 1 and m.swerving is False and m.length == 3


def test_summary_matches_scipy_welch():
    rng = np.random.default_rng(3)
    records = []
    raw = {"show": {}, "do": {}}
    for cond, shift in (("show", 1.0), ("do", 0.0)):
        for p in range(6):
            who = f"{cond}{p}"
            vals = rng.normal(shift, 1.0, size=3)
            raw[cond][who] = vals.mean()
            for v in vals:
                records.append((cond, who, measures.PathMeasures(0.0, float(v), 0, None, False, 0, 1)))
    summaries, tests = measures.summarize(records, measures=["colored_preference"])
    by = {s.condition: s for s in summaries}
    show = np.array(list(raw["show"].values()))
    do = np.array(list(raw["do"].values()))
    assert by["show"].mean == pytest.approx(show.mean())
    assert by["show"].se == pytest.approx(show.std(ddof=1) / math.sqrt(6))
    assert by["do"].n_participants == 6 and by["do"].n_demonstrations == 18
    ref = stats.ttest_ind(do, show, equal_var=False)
    (test,) = tests
    assert (test.condition_a, test.condition_b) == ("do", "show")
    assert test.t == pytest.approx(ref.statistic)
    assert test.p == pytest.approx(ref.pvalue)


def test_mean_se_and_its_running_form_agree_with_scipy() -> None:
    rng = np.random.default_rng(3)
    for n in (2, 3, 17, 200):
        values = rng.normal(5.0, 2.0, size=n)
        mean, se = measures.mean_se(values)
        assert mean == pytest.approx(values.mean()) and se == pytest.approx(stats.sem(values))
        running = measures.RunningMeanSE()
        for v in values:
            running.add(float(v))
        assert running.mean_se() == pytest.approx((mean, se, n))
    assert all(math.isnan(x) for x in measures.mean_se([]))
    one = measures.mean_se([4.0])
    assert one[0] == 4.0 and math.isnan(one[1])
    assert measures.RunningMeanSE().mean_se()[2] == 0
