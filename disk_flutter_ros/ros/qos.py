"""QoS profiles of the project's topics (sensor data in, latched status out), as rclpy
``QoSProfile`` objects built from the one table in disk_flutter_ros/bag/qos.py (which is
what bags record as ``offered_qos_profiles``, without rclpy)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..bag import qos as table


def profile(p: Mapping[str, Any]) -> QoSProfile:
    """The rclpy profile of one table entry (a rosbag2-form dict): history, depth,
    reliability and durability set, the rest the middleware's defaults."""
    return QoSProfile(
        history=HistoryPolicy.get_from_short_key(p["history"]),
        depth=int(p["depth"]),
        reliability=ReliabilityPolicy.get_from_short_key(p["reliability"]),
        durability=DurabilityPolicy.get_from_short_key(p["durability"]),
    )


#: Speed and Float64 speed in, spectrum out: best effort, keep last 5 (rclpy's
#: sensor-data profile).
SENSOR = profile(table.SENSOR)

#: Probe frames as the publishers offer them: sensor data with a deeper queue.
PROBES = profile(table.PROBES)

#: The node's probe subscription: its input queue holds 0.625 s of the 10x burst (see
#: bag/qos.py), so the frames that arrive during a slow update are not dropped.
PROBE_INPUT = profile(table.PROBE_INPUT)

#: Flutter status and safe speed: reliable and transient-local (a late subscriber gets the
#: last value: "latched").
LATCHED = profile(table.LATCHED)

#: /diagnostics as diagnostic_updater publishes it.
DIAGNOSTICS = profile(table.DIAGNOSTICS)

#: /clock.
CLOCK = profile(table.CLOCK)

#: rclpy's default publisher profile (anything else).
DEFAULT = profile(table.DEFAULT)


def offered(topic: str) -> QoSProfile:
    """The profile the project's publishers offer on ``topic`` (any namespace)."""
    return profile(table.for_topic(topic))


def subscribed(topic: str) -> QoSProfile:
    """The profile to subscribe to ``topic`` with (PROBE_INPUT for the probe frames)."""
    return profile(table.profile(*table.TABLE[table.subscribed_name(topic)]))
