"""The QoS profiles of the topic contract for a subscriber in a test: the package's own (pedirl_ros.nodes.qos),
so that a test asks for exactly what the nodes, the demo and the client commands use."""

from __future__ import annotations

from pedirl_ros.nodes.qos import LATCHED, STATUS, STREAM

__all__ = ["LATCHED", "STATUS", "STREAM"]
