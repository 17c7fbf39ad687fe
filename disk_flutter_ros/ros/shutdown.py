"""Ending on Ctrl-C / SIGTERM without a traceback, for processes that keep rclpy's own
signal handlers (the monitor node, the live simulator, the republisher).

rclpy's signal handler shuts the context down from another thread. A loop caught between
two calls then gets an ``RCLError`` (a ``RuntimeError``): the executor cannot build its
wait set ("the given context is not valid"), or a publisher's context is invalid. That is
the shutdown arriving, not a fault (ros2/rclpy#398, ros2/ros2cli#854); the same error
with the context still valid is a real one and is raised.
"""

from __future__ import annotations

from rclpy.context import Context
from rclpy.executors import ExternalShutdownException

#: What a process that was asked to stop may see at the moment it stops.
STOPPING = (KeyboardInterrupt, ExternalShutdownException)


def is_shutdown(exc: BaseException, context: Context) -> bool:
    """True if ``exc`` is the stop arriving: Ctrl-C / SIGTERM, rclpy's external shutdown,
    or an rclpy runtime error raised because ``context`` was shut down under the caller."""
    if isinstance(exc, STOPPING):
        return True
    return isinstance(exc, RuntimeError) and not context.ok()
