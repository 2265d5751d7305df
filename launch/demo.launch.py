"""The showing-versus-doing demo: planner + observer in show/ (showing) and do/ (doing), one recorder.

    ros2 launch pedirl_ros demo.launch.py [params_file:=my.yaml] [output:=runs/]

Then ask for demonstrations: `pedirl teach oxo --ns show`; watch the beliefs: `pedirl watch --ns show`.
Every parameter comes from the parameter file (default: the installed config/params/demo.yaml).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = "pedirl_ros"
NAMESPACES = ("show", "do")


def generate_launch_description() -> LaunchDescription:
    params = LaunchConfiguration("params_file")
    actions = [
        DeclareLaunchArgument(
            "params_file",
            default_value=PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "params", "demo.yaml"]),
            description="parameter file of every node (/** for all, /show/planner etc. per node)"),
        DeclareLaunchArgument("output", default_value="runs/",
                              description="recorder: folder (gets pedirl_<timestamp>.mcap) or .mcap file"),
    ]
    for namespace in NAMESPACES:
        actions.append(Node(package=PACKAGE, executable="planner", namespace=namespace, parameters=[params],
                            output="screen"))
        actions.append(Node(package=PACKAGE, executable="observer", namespace=namespace, parameters=[params],
                            output="screen"))
    actions.append(Node(package=PACKAGE, executable="recorder", output="screen",
                        parameters=[params, {"output": LaunchConfiguration("output")}]))
    return LaunchDescription(actions)
