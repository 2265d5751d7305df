"""The QoS profiles of the topic contract as a subscriber in a test asks for them (msg_docs/topics.md)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""hypotheses, world_markers, status: reliable, transient local, the last message."""
STREAM = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
"""reward, episode, pose, belief, estimate, trajectory: reliable, a deep queue."""
