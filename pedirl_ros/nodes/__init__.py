"""Thin rclpy adapters over the core: planner, observer, recorder (topics documented in msg_docs/)."""
