"""An observer and a recorder watching a robot: the robot is the demonstrator, no planner runs.

    ros2 launch pedirl_ros robot.launch.py namespace:=robot pose_topic:=/robot/pose [params_file:=my.yaml]

The observer reads the robot's positions on `pose_topic` (remapped onto its `pose`; the message type is
the parameter file's `pose_type`: PoseStamped, PoseWithCovarianceStamped or Odometry), in the grid of the
world named in the parameter file (default: the installed config/params/robot.yaml), and publishes
`belief`, `estimate`, `status` in `namespace` and its health on /diagnostics. The recorder records the
namespace and /diagnostics. Watch it with `pedirl watch --ns robot`.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = "pedirl_ros"


def generate_launch_description() -> LaunchDescription:
    namespace = LaunchConfiguration("namespace")
    params = LaunchConfiguration("params_file")
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="robot", description="namespace of observer and recorder"),
        DeclareLaunchArgument("pose_topic", default_value="pose",
                              description="the robot's pose topic (relative names resolve in namespace)"),
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "params", "robot.yaml"]),
            description="parameter file of the observer and the recorder"),
        Node(package=PACKAGE, executable="observer", namespace=namespace, parameters=[params], output="screen",
             remappings=[("pose", LaunchConfiguration("pose_topic"))]),
        Node(package=PACKAGE, executable="recorder", namespace=namespace, parameters=[params], output="screen"),
    ])
