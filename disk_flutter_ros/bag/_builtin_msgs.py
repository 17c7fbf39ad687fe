"""Fallback copies of the standard .msg texts the project's bags use (ROS 2 Jazzy).

Used only when neither the ROS installation (``sys.prefix/share/<pkg>/msg``) nor another
search path has the file, so that bags can be written on a machine without ROS. A test
checks that they equal the installed files byte for byte.
"""

from __future__ import annotations

TEXTS: dict[str, str] = {
    "builtin_interfaces/msg/Time": (
        "# This message communicates ROS Time defined here:\n"
        "# https://design.ros2.org/articles/clock_and_time.html\n"
        "\n"
        "# The seconds component, valid over all int32 values.\n"
        "int32 sec\n"
        "\n"
        "# The nanoseconds component, valid in the range "
        "[0, 1e9), to be added to the seconds component. \n"
        "# e.g.\n"
        "# The time -1.7 seconds is represented as {sec: -2, nanosec: 3e8}\n"
        "# The time 1.7 seconds is represented as {sec: 1, nanosec: 7e8}\n"
        "uint32 nanosec\n"
    ),
    "builtin_interfaces/msg/Duration": (
        "# Duration defines a period between two time points.\n"
        "# Messages of this datatype are of ROS Time following this design:\n"
        "# https://design.ros2.org/articles/clock_and_time.html\n"
        "\n"
        "# The seconds component, valid over all int32 values.\n"
        "int32 sec\n"
        "\n"
        "# The nanoseconds component, valid in the range "
        "[0, 1e9), to be added to the seconds component. \n"
        "# e.g.\n"
        "# The duration -1.7 seconds is represented as {sec: -2, nanosec: 3e8}\n"
        "# The duration 1.7 seconds is represented as {sec: 1, nanosec: 7e8}\n"
        "uint32 nanosec\n"
    ),
    "std_msgs/msg/Header": (
        "# Standard metadata for higher-level stamped data types.\n"
        "# This is generally used to communicate timestamped data\n"
        "# in a particular coordinate frame.\n"
        "\n"
        "# Two-integer timestamp that is expressed as seconds and nanoseconds.\n"
        "builtin_interfaces/Time stamp\n"
        "\n"
        "# Transform frame with which this data is associated.\n"
        "string frame_id\n"
    ),
    "std_msgs/msg/Float64": (
        "# This was originally provided as an example message.\n"
        "# It is deprecated as of Foxy\n"
        "# It is recommended to create your own semantically meaningful message.\n"
        "# However if you would like to continue using t"
        "his please use the equivalent in example_msgs.\n"
        "\n"
        "float64 data\n"
    ),
    "diagnostic_msgs/msg/DiagnosticArray": (
        "# This message is used to send diagnostic information about the state of the robot.\n"
        "std_msgs/Header header # for timestamp\n"
        "DiagnosticStatus[] status # an array of components being reported on\n"
    ),
    "diagnostic_msgs/msg/DiagnosticStatus": (
        "# This message holds the status of an individual component of the robot.\n"
        "\n"
        "# Possible levels of operations.\n"
        "byte OK=0\n"
        "byte WARN=1\n"
        "byte ERROR=2\n"
        "byte STALE=3\n"
        "\n"
        "# Level of operation enumerated above.\n"
        "byte level\n"
        "# A description of the test/component reporting.\n"
        "string name\n"
        "# A description of the status.\n"
        "string message\n"
        "# A hardware unique string.\n"
        "string hardware_id\n"
        "# An array of values associated with the status.\n"
        "KeyValue[] values\n"
        "\n"
    ),
    "diagnostic_msgs/msg/KeyValue": (
        "# What to label this value when viewing.\n"
        "string key\n"
        "# A value to track over time.\n"
        "string value\n"
    ),
    "rosgraph_msgs/msg/Clock": (
        "# This message communicates the current time.\n"
        "#\n"
        "# For more information, see https://design.ros2.org/articles/clock_and_time.html.\n"
        "builtin_interfaces/Time clock\n"
    ),
}
