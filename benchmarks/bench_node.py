"""Benchmark: the monitoring node over real DDS (loopback).

1. CPU of the node process at the reference load (4 probes at 20 kHz in 1000-sample
   frames, the speed with every frame, updates at 10 Hz), from /proc over 15 s of
   publishing.
2. End-to-end latency: the speed sits just below the first zone (WARN) while a component
   at the zone's frequency grows (below the large-amplitude alarm level); then the speed
   and probe frames step into the zone; the latency is from publishing the first frame
   inside the zone to receiving the ERROR status, over 20 trials (median and p99), with
   a 0.1 s update period. Trials over 100 ms, and trials with no ERROR within 3 s (not
   in the figures: counted apart), are listed with what the node said with
   BENCH_VERBOSE=1. Each trial starts from a node out of alarm (the quiet part runs on
   until the previous trial's FLUTTER / LOCKED_IN has cleared); a trial whose node was in
   FLUTTER / LOCKED_IN before its first frame in the zone is left out and counted.

The node, the frames and the trial: benchmarks/node_driver.py.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np
from node_driver import (
    TRIAL_PARAMS,
    ProbeDriver,
    cpu_seconds,
    start_node,
    stop_node,
)

NS = "/bench"
DOMAIN = 91


def main() -> None:
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN))
    tmp = Path(tempfile.mkdtemp(prefix="bench_node_"))
    os.environ["ROS_LOG_DIR"] = str(tmp / "log")
    import rclpy
    from disk_flutter_msgs.msg import FlutterStatus

    from disk_flutter_ros.ros import qos
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.diskfile import load_disk

    from rosproc import Listener

    fmap = compute_map(load_disk())
    map_file = tmp / "map.json"
    fmap.save(map_file)
    zone = next(z for z in fmap.flutter_zones if not z.open_start and not z.open_end)
    proc = start_node({"map_file": map_file, **TRIAL_PARAMS}, NS)
    rclpy.init()
    node = rclpy.create_node("bench_publisher", namespace=NS)
    status_topic = f"{NS}/flutter_status"
    listener = Listener(DOMAIN, "bench_listener")
    listener.subscribe(FlutterStatus, status_topic, qos.LATCHED)
    drive = ProbeDriver(node, listener, status_topic, zone.frequency_hz)
    try:
        listener.wait_for_first(status_topic, 60.0)  # the node is up
        drive.start()
        # 1. CPU at the reference load (a stable speed below the first zone).
        t = drive.run_for(3.0, zone.start_rpm - 200, 0.0, 0.0)
        c0, w0 = cpu_seconds(proc.pid), time.monotonic()
        t = drive.run_for(15.0, zone.start_rpm - 200, 0.0, t)
        cpu = (cpu_seconds(proc.pid) - c0) / (time.monotonic() - w0)
        # 2. Latency trials inside the zone: from the first frame inside, until the ERROR.
        latencies = []
        slow: list[str] = []  # what the node said in the trials over 100 ms (or with no ERROR)
        began_in_alarm = 0  # trials whose node was still (or already) in alarm at the entry
        trials = 20
        below, inside = zone.start_rpm - 30.0, zone.peak_rpm
        for trial in range(trials):
            entry = drive.zone_entry(below, inside, t)
            t, t_first, hit = entry.t, entry.t_first, entry.hits
            if entry.began_in_alarm:
                began_in_alarm += 1
                slow.append(f"trial {trial}: began in {entry.state_before}")
                continue
            if hit:
                latencies.append(hit[0] - t_first)
            if not hit or hit[0] - t_first > 0.1:
                said = [
                    f"{1e3 * (tr - t_first):+.0f} ms {m.state} (growth {m.growth_rate_1_s:.2f}"
                    f" 1/s, amplitude {1e6 * m.amplitude_m:.0f} um): {m.message[:90]}"
                    for tr, m in listener.received[status_topic][entry.n_before :]
                ]
                slow.append(f"trial {trial}: " + ("; ".join(dict.fromkeys(said[:6]))))
        lat = np.array(latencies) * 1e3
        if os.environ.get("BENCH_VERBOSE"):
            print("  latencies (ms):", np.round(lat, 1).tolist())
            for line in slow:
                print("  slow:", line)
        print("monitoring node over DDS (loopback), default disk")
        print(
            f"  reference load (4 probes x 20 kHz, 1000-sample frames): node CPU "
            f"{100 * cpu:.1f} % of one core (goal < 10 %: {'met' if cpu < 0.10 else 'NOT met'})"
        )
        if lat.size:
            print(
                f"  probe frame entering the zone -> ERROR status: median {np.median(lat):.1f} ms,"
                f" p99 {np.percentile(lat, 99):.1f} ms, max {lat.max():.1f} ms over {lat.size}"
                f" trials (update period 100 ms; goal p99 < 100 ms:"
                f" {'met' if np.percentile(lat, 99) < 100 else 'NOT met'}); over 100 ms:"
                f" {int((lat > 100).sum())}; no ERROR within 3 s:"
                f" {trials - lat.size - began_in_alarm}; left out, the node in alarm before"
                f" the entry: {began_in_alarm}"
            )
        else:
            print("  no ERROR status seen in the latency trials")
    finally:
        listener.close()
        node.destroy_node()
        rclpy.shutdown()
        stop_node(proc)


if __name__ == "__main__":
    main()
