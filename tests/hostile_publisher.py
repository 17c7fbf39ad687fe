"""A publisher process of unusual live input for the hostile-node tests (issue 18).

    python tests/hostile_publisher.py MODE NAMESPACE --duration S [--rpm RPM]

Modes (stamps on the system clock, which is the node's ROS clock):

* ``saw``: a healthy saw: speed at 40 Hz (``--rpm``, default 1055), probes p0 and p1 at
  10 kHz in 500-sample frames.
* ``stray_probe``: the healthy saw, plus ONE frame of a probe id ``p1x`` after 1.5 s.
* ``speed_only``: speed samples at ``--rpm`` at 40 Hz, offset by half a period (a second
  speed publisher interleaved with the saw's own).
* ``dither``: speed at 1 kHz alternating ``--rpm`` +- 0.3 rpm (a speed at a zone edge),
  and the healthy probes.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np
import rclpy
from disk_flutter_msgs.msg import ProbeFrame, SpindleSpeed
from rclpy.executors import SingleThreadedExecutor

from disk_flutter_ros.ros import qos

NS = 1_000_000_000


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("mode", choices=["saw", "stray_probe", "speed_only", "dither"])
    p.add_argument("namespace")
    p.add_argument("--duration", type=float, required=True)
    p.add_argument("--rpm", type=float, default=1055.0)
    a = p.parse_args()
    rclpy.init()
    node = rclpy.create_node(f"hostile_{a.mode}", namespace=a.namespace)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    pub_speed = node.create_publisher(SpindleSpeed, "spindle_speed", qos.SENSOR)
    pub_probe = node.create_publisher(ProbeFrame, "probes", qos.PROBES)
    rng = np.random.default_rng(3)
    rate, frame = 10_000.0, 500
    speed_period = 0.001 if a.mode == "dither" else 0.025
    offset = 0.0125 if a.mode == "speed_only" else 0.0
    probes = a.mode != "speed_only"
    k_speed = 0
    stray_sent = False
    # wait for the node to subscribe (at most 10 s), so no one misses the start
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and (
        pub_speed.get_subscription_count() == 0
        or (probes and pub_probe.get_subscription_count() == 0)
    ):
        ex.spin_once(timeout_sec=0.05)
    t0 = time.time_ns()
    next_speed = t0 + round(offset * NS)
    next_frame = t0 + round(frame / rate * NS)  # published once its samples are complete
    end = t0 + round(a.duration * NS)
    while time.time_ns() < end:
        now = time.time_ns()
        while next_speed <= now:
            m = SpindleSpeed()
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(next_speed, NS)
            m.saw_id = "saw1"
            rpm = a.rpm
            if a.mode == "dither":
                rpm += 0.3 if k_speed % 2 else -0.3
            m.speed_rpm = rpm
            pub_speed.publish(m)
            k_speed += 1
            next_speed += round(speed_period * NS)
        while probes and next_frame <= now:
            start = next_frame - round(frame / rate * NS)
            ids = ["p0", "p1"]
            if a.mode == "stray_probe" and not stray_sent and start - t0 > 1.5 * NS:
                ids.append("p1x")
                stray_sent = True
            for pid in ids:
                t = start / NS + np.arange(frame) / rate
                x = 2e-5 * np.sin(2 * math.pi * (a.rpm / 60.0) * t)
                x += 1e-6 * rng.standard_normal(frame)
                f = ProbeFrame()
                f.header.stamp.sec, f.header.stamp.nanosec = divmod(start, NS)
                f.probe_id = pid
                f.sample_rate_hz = rate
                f.radius_m = 0.27
                f.angle_rad = 0.0 if pid == "p0" else 1.0
                f.samples_m = x.astype(np.float32)
                pub_probe.publish(f)
            next_frame += round(frame / rate * NS)
        ex.spin_once(timeout_sec=0.0005)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
