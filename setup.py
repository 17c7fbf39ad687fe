"""For colcon (ament_python) and setuptools: the project is configured in pyproject.toml.

This adds only what a ROS 2 install space needs beside the Python package: the ament index
marker, package.xml, the launch files and parameters, and the node executables in
lib/disk_flutter_ros/ (where ``ros2 run`` and launch look for them).
"""

from setuptools import setup

PACKAGE = "disk_flutter_ros"

setup(
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", ["launch/monitor.launch.py", "launch/mill.launch.py"]),
        (f"share/{PACKAGE}/config", ["examples/monitor_params.yaml"]),
        (f"lib/{PACKAGE}", [f"ros_bin/{x}" for x in ("monitor", "sim", "record", "dashboard")]),
    ]
)
