"""The stop arriving under a running loop reads as a stop, a real rclpy error does not
(disk_flutter_ros.ros.shutdown; a real rclpy context, no node, no DDS traffic)."""

from __future__ import annotations

import pytest

rclpy = pytest.importorskip("rclpy")


def test_a_runtime_error_is_the_stop_only_once_the_context_is_shut_down():
    from rclpy.executors import ExternalShutdownException

    from disk_flutter_ros.ros.shutdown import is_shutdown

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=119)
    try:
        err = RuntimeError("failed to initialize wait set: the given context is not valid")
        assert not is_shutdown(err, ctx)  # context alive: a real error
        assert not is_shutdown(ValueError("x"), ctx)
        assert is_shutdown(KeyboardInterrupt(), ctx)
        assert is_shutdown(ExternalShutdownException(), ctx)
    finally:
        rclpy.shutdown(context=ctx)
    assert is_shutdown(err, ctx)  # raised after the signal handler shut the context down
    assert not is_shutdown(ValueError("x"), ctx)  # not an rclpy runtime error


def test_the_executor_race_raises_a_runtime_error_on_a_shut_down_context():
    """What the node's spin meets (ros2/rclpy#398): a wait set on a context shut down
    under it raises an RCLError, a RuntimeError, which is_shutdown recognises."""
    from rclpy.executors import SingleThreadedExecutor

    from disk_flutter_ros.ros.shutdown import is_shutdown

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=119)
    executor = SingleThreadedExecutor(context=ctx)
    rclpy.shutdown(context=ctx)
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    with pytest.raises(RuntimeError) as info:
        _rclpy.WaitSet(0, 0, 0, 0, 0, 0, ctx.handle)
    assert is_shutdown(info.value, ctx)
    executor.shutdown(timeout_sec=0.1)


def test_a_publishing_loop_ends_quietly_on_the_stop_and_not_on_an_error():
    from disk_flutter_ros.ros.shutdown import publishing

    rclpy.init(domain_id=119)
    node = rclpy.create_node("shutdown_probe")
    with publishing(node):
        rclpy.shutdown()  # what rclpy's signal handler does from its thread
        raise RuntimeError("publisher's context is invalid")
    assert not rclpy.ok()

    rclpy.init(domain_id=119)
    node = rclpy.create_node("shutdown_probe")
    with pytest.raises(RuntimeError, match="a real one"), publishing(node):
        raise RuntimeError("a real one")  # context still valid: not the stop
    assert not rclpy.ok()  # shut down all the same
