"""The simulated robot's motion (pedirl-sim): a unicycle with speed and turn-rate limits following waypoints.

Pure Python, no ROS: the sim node drives it from a timer, tests and the decoding measurement drive it
directly (`drive`).
"""

from __future__ import annotations

import math

import numpy as np


def wrap(angle: float) -> float:
    """The angle in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


class Unicycle:
    """The robot's state and its waypoint controller (no ROS)."""

    def __init__(self, max_speed: float, max_turn_rate: float, waypoint_radius: float) -> None:
        self.max_speed = max_speed
        self.max_turn_rate = max_turn_rate
        self.radius = waypoint_radius
        self.x = self.y = self.yaw = 0.0
        self.v = self.omega = 0.0
        self.waypoints: list[tuple[float, float]] = []
        self.target = 0

    def place(self, x: float, y: float, yaw: float, waypoints: list[tuple[float, float]]) -> None:
        self.x, self.y, self.yaw = x, y, yaw
        self.v = self.omega = 0.0
        self.waypoints = waypoints
        self.target = 0

    @property
    def done(self) -> bool:
        return self.target >= len(self.waypoints)

    def step(self, dt: float) -> None:
        """Advance by dt seconds."""
        self.v = self.omega = 0.0
        while not self.done:
            tx, ty = self.waypoints[self.target]
            dist = math.hypot(tx - self.x, ty - self.y)
            last = self.target == len(self.waypoints) - 1
            if dist < (0.02 if last else self.radius):
                self.target += 1
                continue
            err = wrap(math.atan2(ty - self.y, tx - self.x) - self.yaw)
            self.omega = max(-self.max_turn_rate, min(self.max_turn_rate, 4.0 * err))
            self.v = self.max_speed * max(0.0, math.cos(err)) ** 2
            if last:
                self.v = min(self.v, 2.0 * dist)
            break
        self.yaw = wrap(self.yaw + self.omega * dt)
        self.x += self.v * math.cos(self.yaw) * dt
        self.y += self.v * math.sin(self.yaw) * dt


def drive(points: list[tuple[float, float]], yaw: float, *, max_speed: float, max_turn_rate: float,
          waypoint_radius: float, rate: float, noise: float, rng: np.random.Generator, start_delay: float = 0.5,
          settle: float = 1.0, max_time: float = 600.0) -> list[tuple[float, float]]:
    """The noisy positions, one per 1/rate s, of a robot placed at points[0] (heading `yaw`) that waits
    `start_delay` s, drives through the other points, and stays `settle` s at the last."""
    robot = Unicycle(max_speed, max_turn_rate, waypoint_radius)
    robot.place(points[0][0], points[0][1], yaw, list(points[1:]))
    dt = 1.0 / rate
    out = []
    ticks = 0
    wait = round(start_delay * rate)
    after = round(settle * rate)
    while ticks * dt < max_time:
        ticks += 1
        if wait > 0:
            wait -= 1
        else:
            robot.step(dt)
            if robot.done:
                after -= 1
                if after < 0:
                    break
        nx, ny = rng.normal(0.0, noise, 2) if noise > 0 else (0.0, 0.0)
        out.append((robot.x + float(nx), robot.y + float(ny)))
    return out
