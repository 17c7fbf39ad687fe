"""Ending on Ctrl-C / SIGTERM without a traceback, for processes that keep rclpy's own
signal handlers (the monitor node, the live simulator, the republisher).

rclpy's signal handler shuts the context down from another thread. A loop caught between
two calls then gets an ``RCLError`` (a ``RuntimeError``): the executor cannot build its
wait set ("the given context is not valid"), or a publisher's context is invalid. That is
the shutdown arriving, not a fault (ros2/rclpy#398, ros2/ros2cli#854); the same error
with the context still valid is a real one and is raised.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

#: What a process that was asked to stop may see at the moment it stops.
STOPPING = (KeyboardInterrupt, ExternalShutdownException)


def is_shutdown(exc: BaseException, context: Context) -> bool:
    """True if ``exc`` is the stop arriving: Ctrl-C / SIGTERM, rclpy's external shutdown,
    or an rclpy runtime error raised because ``context`` was shut down under the caller."""
    if isinstance(exc, STOPPING):
        return True
    return isinstance(exc, RuntimeError) and not context.ok()


@contextmanager
def publishing(node: Node) -> Iterator[None]:
    """Around a publishing loop: a stop ends it quietly (see :func:`is_shutdown`), any other
    error passes; the node is destroyed and rclpy shut down in every case."""
    try:
        yield
    except (*STOPPING, RuntimeError) as exc:
        if not is_shutdown(exc, node.context):
            raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
