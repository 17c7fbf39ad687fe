"""A separate publisher process for the node tests: speed and probe frames through a zone.

Synthetic data of known content, published in real time on the saw's topics:
  phase 1 (0 - t1):  steady 150 rpm below the map's first closed flutter zone (OK)
  phase 2 (t1 - t2): ramp to 15 rpm below the zone start (APPROACHING -> WARN)
  phase 3 (t2 - t3): inside the zone, a sine at the zone's frequency growing at the
                     zone's peak growth rate from 1 um, capped at 0.8 mm (FLUTTER -> ERROR)
then it stops publishing and exits (the node must go STALE).

    python tests/ros_scenario_publisher.py MAP_JSON NAMESPACE [--t1 S --t2 S --t3 S]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import rclpy
from disk_flutter_msgs.msg import ProbeFrame, SpindleSpeed

from disk_flutter_ros.ros import convert, qos
from disk_flutter_ros.solver.flutter_map import FlutterMap
from disk_flutter_ros.vocabulary import PROBE_TOPIC, SPEED_TOPIC

RATE_HZ = 10_000.0
FRAME = 500  # samples: 20 frames/s per probe
PROBES = (("p0", 0.27, math.radians(90.0)), ("p1", 0.27, math.radians(200.0)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("map_json")
    ap.add_argument("namespace")
    ap.add_argument("--t1", type=float, default=7.0)
    ap.add_argument("--t2", type=float, default=10.0)
    ap.add_argument("--t3", type=float, default=17.0)
    args = ap.parse_args()
    fmap = FlutterMap.load(args.map_json)
    zone = next(z for z in fmap.flutter_zones if not z.open_start and not z.open_end)
    f_z, sigma = zone.frequency_hz, zone.max_growth_rate_1_s
    mid = zone.peak_rpm

    rclpy.init()
    node = rclpy.create_node("scenario_publisher", namespace=args.namespace)
    pub_speed = node.create_publisher(SpindleSpeed, SPEED_TOPIC, qos.SENSOR)
    pub_probe = node.create_publisher(ProbeFrame, PROBE_TOPIC, qos.PROBES)
    rng = np.random.default_rng(7)
    # The scenario's clock starts once the node subscribes to both topics: on a loaded
    # machine discovery can take seconds, and phase 1 must not run before anyone listens.
    deadline = time.monotonic() + 60.0
    while pub_speed.get_subscription_count() == 0 or pub_probe.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            raise SystemExit("scenario publisher: no subscriber on speed/probes within 60 s")
        rclpy.spin_once(node, timeout_sec=0.05)
    print("scenario publisher: subscribers matched, starting", flush=True)
    t0 = time.monotonic()
    stamp0 = node.get_clock().now().nanoseconds
    k = 0  # frame index
    t_zone = None
    try:
        while True:
            t = k * FRAME / RATE_HZ
            if t >= args.t3:
                break
            while time.monotonic() - t0 < t:
                time.sleep(0.002)
            if t < args.t1:
                rpm = zone.start_rpm - 150.0
            elif t < args.t2:
                rpm = zone.start_rpm - 150.0 + 135.0 * (t - args.t1) / (args.t2 - args.t1)
            else:
                rpm = mid
                t_zone = args.t2 if t_zone is None else t_zone
            stamp = stamp0 + int(t * 1e9)
            pub_speed.publish(convert.speed_msg(stamp, "saw1", rpm))
            tt = t + np.arange(FRAME) / RATE_HZ
            runout = 5e-6 * np.sin(2 * np.pi * rpm / 60.0 * tt)
            noise = 2e-7 * rng.standard_normal(FRAME)
            flutter = np.zeros(FRAME)
            if t_zone is not None:
                amp = np.minimum(1e-6 * np.exp(sigma * (tt - t_zone)), 8e-4)
                flutter = amp * np.sin(2 * np.pi * f_z * tt)
            for i, (pid, r, ang) in enumerate(PROBES):
                x = runout + noise + flutter * math.cos(i * 1.3)
                pub_probe.publish(convert.probe_msg(stamp, pid, RATE_HZ, r, ang, x))
            rclpy.spin_once(node, timeout_sec=0.0)
            k += 1
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
