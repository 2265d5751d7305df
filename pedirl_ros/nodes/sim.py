"""`pedirl-sim` (`ros2 run pedirl_ros sim`): a simulated robot that drives the planner's `plan`.

A unicycle (x, y, yaw) with a speed limit `max_speed` (m/s) and a turn-rate limit `max_turn_rate` (rad/s)
follows the poses of each nav_msgs/Path on `plan`: it heads for the next pose, slows down as the heading
error grows, and switches to the pose after it once within `waypoint_radius` metres, so it rounds
corners as a real controller does and its positions are not at cell centres. A new plan places the robot
at the plan's first pose (a simulator's reset), where it waits `start_delay` seconds before it drives.

It publishes nav_msgs/Odometry on `odom` every 1/`rate` s (default 30 Hz) with Gaussian position noise
(`noise`, standard deviation in metres, default 0.03) over best-effort QoS (`odom_qos`), as robot drivers
do; the twist is the commanded one. Before the first plan it publishes nothing. The motion integrates a
fixed step of 1/`rate` s per tick, so a run is the same on a loaded machine (only later).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from pedirl_ros import __version__
from pedirl_ros.core.unicycle import Unicycle
from pedirl_ros.nodes import conversions
from pedirl_ros.nodes.common import HealthReporter, NodeConfigError, Refusals, declare, run_node
from pedirl_ros.nodes.qos import LATCHED

ODOM_QOS = {
    "best_effort": QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.BEST_EFFORT),
    "reliable": QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE),
}


def yaw_of(q) -> float:
    """Yaw of a quaternion."""
    return math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))


class SimNode(Node):
    """Follows `plan`, publishes noisy Odometry on `odom`."""

    def __init__(self) -> None:
        super().__init__("sim")
        max_speed = declare(self, "max_speed", 1.0, "speed limit (m/s)", read_only=True, float_range=(1e-3, 100.0))
        turn = declare(self, "max_turn_rate", 3.0, "turn-rate limit (rad/s)", read_only=True,
                       float_range=(1e-2, 100.0))
        radius = declare(self, "waypoint_radius", 0.2, "metres from a pose at which the robot heads for the next",
                         read_only=True, float_range=(1e-3, 100.0))
        self.rate = declare(self, "rate", 30.0, "Odometry messages per second", read_only=True,
                            float_range=(0.5, 1000.0))
        self.noise = declare(self, "noise", 0.03, "standard deviation of the position noise (m)", read_only=True,
                             float_range=(0.0, 10.0))
        self.start_delay = declare(self, "start_delay", 0.5, "seconds the robot waits at a new plan's first pose",
                                   read_only=True, float_range=(0.0, 60.0))
        self.frame_id = declare(self, "frame_id", conversions.DEFAULT_FRAME, "frame of the odometry (the plan's)",
                                read_only=True)
        self.child_frame_id = declare(self, "child_frame_id", "base_link", "the robot's frame", read_only=True)
        qos = declare(self, "odom_qos", "best_effort", "reliability of `odom`: best_effort or reliable",
                      read_only=True, constraints="one of: best_effort, reliable")
        seed = declare(self, "seed", 0, "random seed of the noise", read_only=True, int_range=(0, 2**31 - 1))
        if qos not in ODOM_QOS:
            raise NodeConfigError(f"parameter 'odom_qos': expected one of {', '.join(ODOM_QOS)}, got {qos!r}")
        self.robot = Unicycle(float(max_speed), float(turn), float(radius))
        self.rng = np.random.default_rng(int(seed))
        self.started = False
        self.wait_ticks = 0
        self.plans = 0
        self.refusals = Refusals(self.get_logger())
        self.health = HealthReporter(self, lambda: {"node": self.get_fully_qualified_name(), "version": __version__,
                                                    "plans": self.plans, "moving": self.started},
                                     refusals=self.refusals, status_topic=None)
        self.pub_odom = self.create_publisher(Odometry, "odom", ODOM_QOS[qos])
        self.create_subscription(Path, "plan", self._on_plan, LATCHED)
        self.create_timer(1.0 / float(self.rate), self._tick)
        self.get_logger().info(f"simulated robot: max speed {float(max_speed):g} m/s, turn rate {float(turn):g} "
                               f"rad/s, odometry at {float(self.rate):g} Hz ({qos}), noise {float(self.noise):g} m; "
                               "waiting for a plan")

    def _on_plan(self, msg: Path) -> None:
        if not msg.poses:
            self.refusals.refuse("empty_plan", "an empty plan: ignored")
            return
        points = [(p.pose.position.x, p.pose.position.y) for p in msg.poses]
        if not all(math.isfinite(v) for p in points for v in p):
            self.refusals.refuse("not_finite", "a plan with non-finite positions: ignored")
            return
        if msg.header.frame_id and msg.header.frame_id != self.frame_id:
            self.get_logger().warning(f"plan in frame {msg.header.frame_id!r}, odometry in {self.frame_id!r}")
        first = msg.poses[0].pose
        self.robot.place(points[0][0], points[0][1], yaw_of(first.orientation), points[1:])
        self.wait_ticks = round(float(self.start_delay) * float(self.rate))
        self.started = True
        self.plans += 1
        self.health.mark()

    def _tick(self) -> None:
        if not self.started:
            return
        if self.wait_ticks > 0:
            self.wait_ticks -= 1
            self.robot.v = self.robot.omega = 0.0
        else:
            self.robot.step(1.0 / float(self.rate))
        self.pub_odom.publish(self._odometry())

    def _odometry(self) -> Odometry:
        r = self.robot
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        msg.child_frame_id = self.child_frame_id
        nx, ny = self.rng.normal(0.0, float(self.noise), 2) if self.noise > 0 else (0.0, 0.0)
        msg.pose.pose.position.x = r.x + float(nx)
        msg.pose.pose.position.y = r.y + float(ny)
        msg.pose.pose.orientation = conversions.yaw_quaternion(r.yaw)
        var = float(self.noise) ** 2
        cov = [0.0] * 36
        cov[0] = cov[7] = var
        cov[14] = cov[21] = cov[28] = 1e6  # z, roll, pitch: not estimated
        cov[35] = 0.01
        msg.pose.covariance = cov
        msg.twist.twist.linear.x = r.v
        msg.twist.twist.angular.z = r.omega
        return msg


def main(args: list[str] | None = None) -> int:
    return run_node("sim", SimNode, args)


if __name__ == "__main__":
    sys.exit(main())
