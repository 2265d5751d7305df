"""The QoS profiles of the topic contract as a subscriber in a test asks for them (msg_docs/topics.md)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""hypotheses, world_markers: reliable, transient local, the last message."""
STATUS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""status: latched like LATCHED, but several nodes share the topic, and a keep-last-1 reader keeps only the
newest of the latched samples that arrive together (the other nodes' status is lost until they next change)."""
STREAM = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
"""reward, episode, pose, belief, estimate, trajectory: reliable, a deep queue."""
