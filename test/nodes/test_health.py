"""Node health without ROS: the level and message rule, and the status JSON flattened into key-values."""

from __future__ import annotations

import logging

from pedirl_ros.nodes.common import ERROR, OK, RECENT_REFUSALS_S, WARN, Refusals, health, key_values


def test_health_is_ok_then_warn_while_refusals_are_recent_then_ok_again() -> None:
    refusals = Refusals(logging.getLogger("test"))
    assert health(refusals, []) == (OK, "ok")
    refusals.refuse("jump", "a jump")
    refusals.refuse("jump", "a jump")
    refusals.refuse("off_grid", "off")
    t = refusals.last_ns["jump"]
    level, message = health(refusals, [], now_ns=t)
    assert level == WARN and "jump (2)" in message and "off_grid (1)" in message
    later = max(refusals.last_ns.values()) + int((RECENT_REFUSALS_S + 1) * 1e9)
    assert health(refusals, [], now_ns=later) == (OK, "ok")
    assert refusals.counts == {"jump": 2, "off_grid": 1}  # the counts stay; only the level recovers


def test_worst_problem_decides_the_level_and_comes_first() -> None:
    level, message = health(None, [(WARN, "no publisher on 'pose'"), (ERROR, "hypotheses differ")])
    assert level == ERROR and message == "hypotheses differ; no publisher on 'pose'"


def test_key_values_flatten_nested_fields() -> None:
    pairs = dict(key_values({"node": "/show/observer", "matched": {"pose": 1, "episode": 0}, "episode": None,
                             "config": {"lambda": 2.0, "prior": []}, "names": ["a", "b"], "empty": {}}))
    assert pairs == {"node": "/show/observer", "matched.pose": "1", "matched.episode": "0", "episode": "",
                     "config.lambda": "2.0", "config.prior": "[]", "names": '["a", "b"]'}
