"""Several saws: one flutter monitoring node per saw, each in its own namespace.

    ros2 launch disk_flutter_ros mill.launch.py saws:=saw1,saw2,saw3 \
        params_file:=/path/to/monitor_params.yaml

Each node gets the same parameters file plus its own ``saw_id`` (the namespace's name);
give a saw its own disk or map with a parameters file per saw (``params_file_<saw>``), e.g.
``params_file_saw2:=/path/to/saw2.yaml``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "disk_flutter_ros"


def _saw_nodes(context):
    saws = [s.strip().strip("/") for s in context.launch_configurations["saws"].split(",")]
    common = context.launch_configurations["params_file"]
    nodes = []
    for saw in filter(None, saws):
        params = context.launch_configurations.get(f"params_file_{saw}", common)
        nodes.append(
            Node(
                package=PACKAGE,
                executable="monitor",
                name="flutter_monitor",
                namespace=f"/{saw}",
                parameters=[params, {"saw_id": saw}],
                output="screen",
            )
        )
    return nodes


def generate_launch_description():
    default_params = os.path.join(
        get_package_share_directory(PACKAGE), "config", "monitor_params.yaml"
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument("saws", default_value="saw1,saw2"),
            DeclareLaunchArgument("params_file", default_value=default_params),
            OpaqueFunction(function=_saw_nodes),
        ]
    )
