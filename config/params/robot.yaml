# An observer (and a recorder) watching a robot: ros2 launch pedirl_ros robot.launch.py, or
# ros2 run pedirl_ros observer --ros-args -r __ns:=/robot --params-file robot.yaml
# Copy this file and set your world (a shipped name or a world YAML path) and how the robot reports itself.
/**:
  ros__parameters:
    world: exp2
    frame_id: map          # the frame of the robot's poses
    pose_type: pose        # pose (PoseStamped), pose_with_covariance (PoseWithCovarianceStamped), odometry
    pose_qos: reliable     # best_effort for sensor-data publishers
    lambda: 2.0            # the observer's model of the demonstrator: Boltzmann temperature
    # cell_size: 1.0       # metres per cell, and grid_origin: [x, y, yaw] of cell (0, 0)'s corner in the
    # grid_origin: [0.0, 0.0, 0.0]   frame; default: the world's own (a map world's resolution and origin)
    compression: zstd      # recorder
    output: runs/          # recorder: a folder (gets pedirl_<timestamp>.mcap) or a .mcap file
