# An observer (and a recorder) watching a robot: ros2 launch pedirl_ros robot.launch.py, or
# ros2 run pedirl_ros observer --ros-args -r __ns:=/robot --params-file robot.yaml
# Copy this file and set your world (a shipped name or a world YAML path) and how its grid lies in the map.
/**:
  ros__parameters:
    world: exp2
    frame_id: map          # the frame of the robot's poses
    cell_size: 1.0         # metres per grid cell
    cell_tolerance: 0.25   # metres (per axis) a pose may be from its cell's centre
    lambda: 2.0            # the observer's model of the demonstrator: Boltzmann temperature
    compression: zstd      # recorder
    output: runs/          # recorder: a folder (gets pedirl_<timestamp>.mcap) or a .mcap file
