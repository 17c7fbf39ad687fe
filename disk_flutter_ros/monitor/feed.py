"""The one path from decoded input messages to the Monitor, for the node and for replay.

A message here is anything with the fields of disk_flutter_msgs/SpindleSpeed or
ProbeFrame: rclpy's message objects in the node, the bag reader's decoded messages in
replay. Both feed the Monitor the same values the same way (stamps from the header in
integer ns, the samples as received: a float32 array, not copied to float64, since the
Monitor's buffers take them as they are).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..vocabulary import stamp_ns
from .monitor import Monitor


def probe_samples(samples_m: Any) -> Any:
    """The samples of a ProbeFrame as an array without a Python loop: rclpy gives an
    ``array.array('f')`` (viewed as float32, no copy), a bag reader a numpy array (as is);
    anything else goes to the Monitor as it is, which checks it (and refuses non-numbers)."""
    if isinstance(samples_m, np.ndarray):
        return samples_m
    try:
        return np.frombuffer(memoryview(samples_m), dtype=np.float32)
    except (TypeError, ValueError):
        return samples_m


class MonitorFeed:
    """Feeds a :class:`Monitor` from input messages (see the module docstring)."""

    def __init__(self, monitor: Monitor) -> None:
        self.monitor = monitor

    def speed(self, msg: Any) -> tuple[int, float]:
        """A SpindleSpeed: stamped by its header. Returns (stamp ns, speed rpm)."""
        stamp, rpm = stamp_ns(msg.header.stamp), float(msg.speed_rpm)
        self.monitor.on_speed(stamp, rpm)
        return stamp, rpm

    def speed_value(self, speed_rpm: float, stamp: int) -> None:
        """A bare speed (std_msgs/Float64 on spindle_speed_rpm, rpm): it has no stamp, so
        the caller gives one (the node's clock at receipt, replay's log time)."""
        self.monitor.on_speed(stamp, float(speed_rpm))

    def probe(self, msg: Any) -> tuple[int, float, Any]:
        """A ProbeFrame. Returns (stamp ns, sample rate Hz, samples) as fed."""
        stamp, fs = stamp_ns(msg.header.stamp), float(msg.sample_rate_hz)
        samples = probe_samples(msg.samples_m)
        self.monitor.on_probe_frame(
            msg.probe_id, stamp, fs, samples, float(msg.radius_m), float(msg.angle_rad)
        )
        return stamp, fs, samples
