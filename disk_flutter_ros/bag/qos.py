"""The project's QoS profiles: the one table, without rclpy.

Every topic's QoS is written once, here, as rosbag2 records it (``offered_qos_profiles``,
metadata version 9). The bag writer stores these dicts; disk_flutter_ros/ros/qos.py builds
the rclpy ``QoSProfile`` objects the publishers and subscriptions use from the same table
(:data:`TABLE`), so the two cannot drift apart. Durations that the publishers leave
unspecified are recorded as Fast DDS reports them: infinite (``RMW_DURATION_INFINITE`` =
9223372036 s + 854775807 ns).

Two profiles are subscription-side only (never offered, so never recorded in a bag): the
node's probe input queue (:data:`PROBE_INPUT`) is deeper than what the probe publishers
offer, because it must hold the frames that arrive while an update runs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import yaml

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

INFINITE = {"sec": 9223372036, "nsec": 854775807}

QosDict = dict[str, Any]

#: The policies a profile of the table sets (the rest are the middleware's defaults).
POLICIES = ("history", "depth", "reliability", "durability")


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


#: Frame rate of the 10x probe burst the node must take without dropping (4 probes at
#: 200 kHz in 1000-sample frames), and how long its input queue must hold it: longer
#: than the slowest update at that rate (about 70 ms) plus scheduling hiccups on a
#: loaded 2-core machine.
BURST_FRAMES_PER_S = 800
PROBE_INPUT_HOLD_S = 0.625

#: The table: name -> (reliability, durability, depth); history keep_last throughout.
TABLE: dict[str, tuple[str, str, int]] = {
    # rclpy's sensor-data profile: how the node subscribes to the speed, and offers the
    # spectrum (processed data for plotting).
    "SENSOR": ("best_effort", "volatile", 5),
    # Probe frames as the drivers (the simulated saw, the republisher) offer them: reliable
    # as REP 2003 asks of sensor drivers (a default-QoS subscriber and a sensor-data one both
    # match), with a deeper queue.
    "PROBES": ("reliable", "volatile", 50),
    # The node's probe input queue (subscription only): 500 frames, 0.625 s of the 10x
    # burst, 6 s at the reference load (80 frames/s); about 2 MB of 1000-sample frames.
    "PROBE_INPUT": ("best_effort", "volatile", round(BURST_FRAMES_PER_S * PROBE_INPUT_HOLD_S)),
    # Flutter status and safe speed: latched (a late subscriber gets the last value).
    "LATCHED": ("reliable", "transient_local", 1),
    # /diagnostics as diagnostic_updater publishes it.
    "DIAGNOSTICS": ("reliable", "volatile", 10),
    # /clock.
    "CLOCK": ("best_effort", "volatile", 1),
    # rclpy's default publisher profile: the drivers' speed (REP 2003), anything else.
    "DEFAULT": ("reliable", "volatile", 10),
}

SENSOR = profile(*TABLE["SENSOR"])
PROBES = profile(*TABLE["PROBES"])
PROBE_INPUT = profile(*TABLE["PROBE_INPUT"])
LATCHED = profile(*TABLE["LATCHED"])
DIAGNOSTICS = profile(*TABLE["DIAGNOSTICS"])
CLOCK = profile(*TABLE["CLOCK"])
DEFAULT = profile(*TABLE["DEFAULT"])

#: Topic (last name, or absolute for the global topics) -> the profile offered on it.
#: Sensor drivers offer reliable (REP 2003); the node subscribes best effort (SUBSCRIBED),
#: which matches both reliable and best-effort publishers.
OFFERED: dict[str, str] = {
    SPEED_TOPIC: "DEFAULT",
    SPEED_RPM_TOPIC: "DEFAULT",
    SPECTRUM_TOPIC: "SENSOR",
    PROBE_TOPIC: "PROBES",
    STATUS_TOPIC: "LATCHED",
    SAFE_SPEED_TOPIC: "LATCHED",
    DIAGNOSTICS_TOPIC: "DIAGNOSTICS",
    CLOCK_TOPIC: "CLOCK",
}
#: How the project subscribes: sensor data best effort (REP 2003: sensor-data QoS on the
#: subscription side), the probe frames into a deeper queue than offered.
SUBSCRIBED: dict[str, str] = {
    **OFFERED,
    SPEED_TOPIC: "SENSOR",
    SPEED_RPM_TOPIC: "SENSOR",
    PROBE_TOPIC: "PROBE_INPUT",
}


def _name(topic: str, table: Mapping[str, str]) -> str:
    if topic in (DIAGNOSTICS_TOPIC, CLOCK_TOPIC):
        return table[topic]
    return table.get(topic.rsplit("/", 1)[-1], "DEFAULT")


def offered_name(topic: str) -> str:
    """The table's name of the profile offered on ``topic`` (absolute or relative name,
    any namespace): e.g. ``/saw1/probes`` -> "PROBES"; unknown topics -> "DEFAULT"."""
    return _name(topic, OFFERED)


def subscribed_name(topic: str) -> str:
    """The table's name of the profile to subscribe to ``topic`` with (the offered one,
    but "PROBE_INPUT" for the probe frames)."""
    return _name(topic, SUBSCRIBED)


def for_topic(topic: str) -> QosDict:
    """The profile the project's publishers offer on ``topic`` (absolute name, any
    namespace): e.g. ``/saw1/probes`` -> PROBES; unknown topics -> DEFAULT."""
    return profile(*TABLE[offered_name(topic)])


class _Dumper(yaml.SafeDumper):
    """PyYAML's safe dumper (no object tags) that writes a map met twice twice, not as an
    anchor and an alias (as yaml-cpp's YAML::Dump does)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def yaml_text(value: Any) -> str:
    """YAML of plain data (maps, sequences, str, int, float, bool, None) in block style as
    rosbag2 writes it, one scalar a line."""
    return yaml.dump(
        value,
        Dumper=_Dumper,
        sort_keys=False,
        default_flow_style=False,
        allow_unicode=True,
        width=1 << 30,
    )


def to_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` channel-metadata string (a YAML sequence); empty string
    for no profiles."""
    return yaml_text([dict(p) for p in profiles]) if profiles else ""
