"""Write a simulator run straight into a rosbag2-compatible MCAP bag (no ROS needed).

The bag carries, besides the speed and probe topics of the saw's namespace, a
``disk_flutter_ros`` metadata record with the disk model, the scenario's ground truth and
the simulator settings (JSON), so replay can rebuild the map and check the truth.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from .bag import PROJECT_METADATA, BagWriter
from .sim import ProbeFrameData, SimEvent, SpeedSample
from .vocabulary import PROBE_TOPIC, SPEED_TOPIC

SPEED_TYPE = "disk_flutter_msgs/msg/SpindleSpeed"
PROBE_TYPE = "disk_flutter_msgs/msg/ProbeFrame"
NS = 1_000_000_000


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // NS, "nanosec": ns % NS}


def topic(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def write_sim_bag(
    path: str | Path,
    events: Iterable[SimEvent],
    namespace: str,
    saw_id: str,
    metadata: Callable[[], Mapping[str, Any]],
    overwrite: bool = False,
) -> dict[str, int]:
    """Write ``events`` to a bag at ``path``.

    ``metadata`` is called once the events are exhausted (so the ground truth can be the
    one the simulation achieved); its values are stored as JSON in the project's metadata
    record. Returns the message count per topic.
    """
    speed_topic, probe_topic = topic(namespace, SPEED_TOPIC), topic(namespace, PROBE_TOPIC)
    with BagWriter(path, overwrite=overwrite) as bag:
        bag.add_topic(speed_topic, SPEED_TYPE)
        bag.add_topic(probe_topic, PROBE_TYPE)
        for ev in events:
            if isinstance(ev, SpeedSample):
                msg: dict[str, Any] = {
                    "header": {"stamp": _stamp(ev.stamp_ns), "frame_id": ""},
                    "saw_id": saw_id,
                    "speed_rpm": float(ev.speed_rpm),
                }
                bag.write(speed_topic, SPEED_TYPE, msg, ev.stamp_ns)
            elif isinstance(ev, ProbeFrameData):
                msg = {
                    "header": {"stamp": _stamp(ev.stamp_ns), "frame_id": ""},
                    "probe_id": ev.probe_id,
                    "sample_rate_hz": float(ev.sample_rate_hz),
                    "radius_m": float(ev.radius_m),
                    "angle_rad": float(ev.angle_rad),
                    "samples_m": ev.samples_m,
                }
                bag.write(probe_topic, PROBE_TYPE, msg, ev.stamp_ns)
        record = {k: json.dumps(v, sort_keys=True) for k, v in metadata().items()}
        bag.add_metadata(PROJECT_METADATA, record)
        return bag.counts
