"""The QoS profiles of the topic contract (msg_docs/topics.md), defined once: the nodes publish with them,
and the demo, the client commands and the tests subscribe with them."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["LATCHED", "STATUS", "STREAM"]

LATCHED = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""Latched: reliable, transient local, keep last 1 (a late subscriber still gets the last message):
hypotheses, trajectory, plan, world_markers, status, observed_episode, a live map."""

STATUS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""A subscriber's profile for `status`: latched like LATCHED, but the planner and the observer share the topic,
and a keep-last-1 reader keeps only the newest of the latched samples that arrive together (the other node's
status would be lost until it next changes)."""

STREAM = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
"""Stream: reliable, volatile, keep last 1000: reward, episode, pose, belief, estimate."""
