"""MCAP recordings: writing (the recorder's) and reading (offline analysis); no rclpy."""
