"""Whether ROS 2 can be used here, asked without importing rclpy at module load.

The analysis commands (map, modes, sim --out, replay, report) run from a plain
``pip install disk_flutter_ros``; the live ones need ROS 2 Jazzy. This module tells the
user, in one line, what is missing and how to get it.
"""

from __future__ import annotations

import importlib

from ..errors import RosUnavailableError

#: What the live commands import, and where each comes from.
REQUIRED = (
    ("rclpy", "ROS 2 Jazzy's Python client library"),
    ("diagnostic_msgs.msg", "the ROS 2 common interfaces"),
    ("disk_flutter_msgs.msg", "this project's messages (msg_schemas/)"),
)
HOW = (
    "install the ROS extra (pip install 'disk_flutter_ros[ros]') and build the messages "
    "(make install, or colcon build in a ROS 2 Jazzy workspace); see the README"
)


def require_ros(what: str) -> None:
    """Import what the live commands need; raise a one-line error naming what is missing.

    Parameters
    ----------
    what : str
        The command, for the message (e.g. ``"monitor"``, ``"sim --ros"``).

    Raises
    ------
    RosUnavailableError
        If rclpy or a message package cannot be imported.
    """
    for module, meaning in REQUIRED:
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise RosUnavailableError(
                f"{what} needs ROS 2: {module} ({meaning}) cannot be imported ({exc}); {HOW}"
            ) from exc
