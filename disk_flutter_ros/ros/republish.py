"""Play a bag onto the live topics with /clock (``disk-flutter replay --republish``)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import rclpy
from rosgraph_msgs.msg import Clock

from ..bag import BagReader, summary
from ..vocabulary import CLOCK_TOPIC
from . import convert, pacing, qos
from .shutdown import publishing
from .types import message_class

#: How long to wait for subscribers to match before playing (s).
DISCOVERY_WAIT_S = 3.0


def republish(
    bags: Sequence[str | Path],
    speedup: float = 1.0,
    ros_args: Sequence[str] = (),
    topics: Sequence[str] | None = None,
) -> dict[str, int]:
    """Publish the bags' messages (as recorded, CDR bytes) paced by their log time at
    ``speedup`` x real time, with /clock = log time. Returns the counts per topic.

    Publishers are created up front and given up to ``DISCOVERY_WAIT_S`` to match their
    subscribers, so the first seconds of the bag are not lost to discovery. Each topic is
    offered with the project's profile for it (``qos.offered``): speed and probes reliable,
    as a sensor driver (REP 2003), the status latched, /diagnostics as diagnostic_updater.
    """
    rclpy.init(args=["disk-flutter-republish", *ros_args])
    node = rclpy.create_node("bag_republisher")
    clock = node.create_publisher(Clock, CLOCK_TOPIC, qos.CLOCK)
    pubs: dict[str, object] = {}
    counts: dict[str, int] = {}
    for path in bags:
        for topic, info in summary(path).topics.items():
            if (topics is None or topic in topics) and topic not in pubs:
                pubs[topic] = node.create_publisher(
                    message_class(info.type_name), topic, qos.offered(topic)
                )
    pacing.wait_for_subscribers([clock, *pubs.values()], 1, DISCOVERY_WAIT_S)
    with publishing(node):
        wall0 = time.monotonic()
        t0: int | None = None
        for path in bags:
            reader = BagReader(path, on_damage="report")
            for raw in reader.raw_messages(topics):
                if t0 is None:
                    t0 = raw.log_time_ns
                pacing.sleep_until(wall0 + (raw.log_time_ns - t0) / 1e9 / speedup)
                if not rclpy.ok():
                    return counts
                pub = pubs.get(raw.topic)
                if pub is None:
                    pub = node.create_publisher(
                        message_class(raw.type_name), raw.topic, qos.offered(raw.topic)
                    )
                    pubs[raw.topic] = pub
                clock.publish(Clock(clock=convert.to_time(raw.log_time_ns)))
                pub.publish(raw.data)  # type: ignore[attr-defined]
                counts[raw.topic] = counts.get(raw.topic, 0) + 1
    return counts
