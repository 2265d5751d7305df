"""The `pedirl` command line: one module per subcommand; never imports rclpy."""
