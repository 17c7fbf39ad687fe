"""One saw: the flutter monitoring node in the saw's namespace.

    ros2 launch disk_flutter_ros monitor.launch.py namespace:=/saw1 \
        params_file:=/path/to/monitor_params.yaml use_sim_time:=false

The default parameters file is the package's config/monitor_params.yaml (the embedded
default disk, map computed at start-up).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "disk_flutter_ros"


def generate_launch_description():
    default_params = os.path.join(
        get_package_share_directory(PACKAGE), "config", "monitor_params.yaml"
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument("namespace", default_value="/saw1"),
            DeclareLaunchArgument("params_file", default_value=default_params),
            DeclareLaunchArgument("use_sim_time", default_value="false"),
            Node(
                package=PACKAGE,
                executable="monitor",
                name="flutter_monitor",
                namespace=LaunchConfiguration("namespace"),
                parameters=[
                    LaunchConfiguration("params_file"),
                    {"use_sim_time": LaunchConfiguration("use_sim_time")},
                ],
                output="screen",
            ),
        ]
    )
