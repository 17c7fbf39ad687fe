"""The simulated saw on live ROS topics (``disk-flutter sim --ros``).

Publishes the simulator's speed samples (disk_flutter_msgs/SpindleSpeed) and probe frames
(disk_flutter_msgs/ProbeFrame) on the saw's topics, paced in real time or ``speedup``
times faster, and /clock with the data time so a monitor with use_sim_time follows it.
Stamps are the data time: the node clock at start plus the simulated time.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable

import rclpy
from disk_flutter_msgs.msg import ProbeFrame, SpindleSpeed
from rosgraph_msgs.msg import Clock

from ..sim import ProbeFrameData, SimEvent, SpeedSample
from ..vocabulary import CLOCK_TOPIC, DEFAULT_NAMESPACE, PROBE_TOPIC, SIM_NODE_NAME, SPEED_TOPIC
from . import convert, pacing, qos
from .shutdown import publishing


def publish_live(
    events: Iterable[SimEvent],
    start_ns: int,
    saw_id: str,
    namespace: str = DEFAULT_NAMESPACE,
    speedup: float = 1.0,
    ros_args: list[str] | None = None,
    on_publish: object = None,
    wait_for_subscribers: int = 0,
    wait_timeout_s: float = 30.0,
) -> dict[str, int]:
    """Publish ``events`` (stamped from ``start_ns``) paced at ``speedup`` x real time.

    With ``wait_for_subscribers`` = N > 0 the run starts once the speed and the probe
    topics each have N subscriptions matched (or after ``wait_timeout_s``, with a warning
    on stderr), so that no subscriber misses its start; the stamps are then shifted by the
    time waited. Returns the number of messages published per topic. Stops cleanly on
    SIGINT/SIGTERM.
    """
    rclpy.init(args=["disk-flutter-sim", *(ros_args or [])])
    node = rclpy.create_node(SIM_NODE_NAME, namespace=namespace)
    # a sensor driver: reliable offers (REP 2003), from the one table
    pub_speed = node.create_publisher(SpindleSpeed, SPEED_TOPIC, qos.offered(SPEED_TOPIC))
    pub_probe = node.create_publisher(ProbeFrame, PROBE_TOPIC, qos.offered(PROBE_TOPIC))
    pub_clock = node.create_publisher(Clock, CLOCK_TOPIC, qos.CLOCK)
    counts = {SPEED_TOPIC: 0, PROBE_TOPIC: 0, CLOCK_TOPIC: 0}
    shift_ns = 0
    if wait_for_subscribers > 0:
        waited_from = clock_now_ns()
        pubs = (pub_speed, pub_probe)
        if not pacing.wait_for_subscribers(pubs, wait_for_subscribers, wait_timeout_s):
            found = ", ".join(f"{p.topic_name}: {p.get_subscription_count()}" for p in pubs)
            sys.stderr.write(
                f"disk-flutter sim: warning: waited {wait_timeout_s:g} s for "
                f"{wait_for_subscribers} subscriber(s) per topic ({found}); starting anyway\n"
            )
        shift_ns = clock_now_ns() - waited_from
    wall0 = time.monotonic()
    with publishing(node):
        for ev in events:
            pacing.sleep_until(wall0 + (ev.stamp_ns - start_ns) / 1e9 / speedup)
            if not rclpy.ok():
                break
            stamp = ev.stamp_ns + shift_ns
            if isinstance(ev, SpeedSample):
                pub_clock.publish(Clock(clock=convert.to_time(stamp)))
                pub_speed.publish(convert.speed_msg(stamp, saw_id, ev.speed_rpm))
                counts[SPEED_TOPIC] += 1
                counts[CLOCK_TOPIC] += 1
            elif isinstance(ev, ProbeFrameData):
                pub_probe.publish(
                    convert.probe_msg(
                        stamp,
                        ev.probe_id,
                        ev.sample_rate_hz,
                        ev.radius_m,
                        ev.angle_rad,
                        ev.samples_m,
                    )
                )
                counts[PROBE_TOPIC] += 1
            if callable(on_publish):
                on_publish(ev)
    return counts


def clock_now_ns() -> int:
    """Wall-clock start stamp for a live run (the edge of the system: data time origin)."""
    return time.time_ns()
