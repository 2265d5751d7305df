"""Small hand-written worlds for the core's tests."""

from __future__ import annotations

from pedirl_ros.core.world import World, world_from_dict

TINY = {
    "name": "tiny",
    "grid": "a . g\n. b .\n. a .",
    "legend": {
        ".": {"feature": "white"},
        "a": {"feature": "red"},
        "b": {"feature": "blue"},
        "g": {"feature": "goal", "absorbing": True},
    },
    "start": [0, 0],
    "rewards": {"goal": 5},
    "hypotheses": {"oo": {}, "ox": {"blue": -2}, "xo": {"red": -2}, "xx": {"red": -2, "blue": -2}},
    "discount": 0.95,
}

WALLED = {
    "name": "walled",
    "grid": "g . .\n. # .\n. . h",
    "legend": {
        ".": {"feature": "white"},
        "#": {"wall": True},
        "g": {"feature": "left", "absorbing": True},
        "h": {"feature": "right", "absorbing": True},
    },
    "start": [0, 0],
    "hypotheses": {"L": {"left": 10}, "R": {"right": 10}},
}


def tiny() -> World:
    return world_from_dict(TINY, source="tiny")


def walled() -> World:
    return world_from_dict(WALLED, source="walled")
