"""QoS profiles as rosbag2 records them (``offered_qos_profiles``), without rclpy.

The values mirror disk_flutter_ros/ros/qos.py (a test checks it); durations that the
publishers leave unspecified are recorded as Fast DDS reports them: infinite
(``RMW_DURATION_INFINITE`` = 9223372036 s + 854775807 ns).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ..vocabulary import (
    CLOCK_TOPIC,
    DIAGNOSTICS_TOPIC,
    PROBE_TOPIC,
    SAFE_SPEED_TOPIC,
    SPECTRUM_TOPIC,
    SPEED_RPM_TOPIC,
    SPEED_TOPIC,
    STATUS_TOPIC,
)
from . import _yaml

INFINITE = {"sec": 9223372036, "nsec": 854775807}

QosDict = dict[str, Any]


def profile(reliability: str, durability: str, depth: int, history: str = "keep_last") -> QosDict:
    """One offered profile in rosbag2's (metadata version 9) form."""
    return {
        "history": history,
        "depth": depth,
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(INFINITE),
        "lifespan": dict(INFINITE),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(INFINITE),
        "avoid_ros_namespace_conventions": False,
    }


#: rclpy's sensor-data profile (speed, Float64 speed, spectrum).
SENSOR = profile("best_effort", "volatile", 5)
#: Probe frames (sensor data, deeper queue).
PROBES = profile("best_effort", "volatile", 50)
#: Flutter status and safe speed (latched).
LATCHED = profile("reliable", "transient_local", 1)
#: /diagnostics.
DIAGNOSTICS = profile("reliable", "volatile", 10)
#: /clock.
CLOCK = profile("best_effort", "volatile", 1)
#: rclpy's default publisher profile (anything else).
DEFAULT = profile("reliable", "volatile", 10)

_BY_NAME: dict[str, QosDict] = {
    SPEED_TOPIC: SENSOR,
    SPEED_RPM_TOPIC: SENSOR,
    SPECTRUM_TOPIC: SENSOR,
    PROBE_TOPIC: PROBES,
    STATUS_TOPIC: LATCHED,
    SAFE_SPEED_TOPIC: LATCHED,
}


def for_topic(topic: str) -> QosDict:
    """The profile the project's publishers offer on ``topic`` (absolute name, any
    namespace): e.g. ``/saw1/probes`` -> PROBES; unknown topics -> DEFAULT."""
    if topic == DIAGNOSTICS_TOPIC:
        return dict(DIAGNOSTICS)
    if topic == CLOCK_TOPIC:
        return dict(CLOCK)
    return dict(_BY_NAME.get(topic.rsplit("/", 1)[-1], DEFAULT))


def to_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` channel-metadata string (YAML::Dump of the sequence);
    empty string for no profiles."""
    return _yaml.dump(list(profiles)) if profiles else ""
