"""Benchmark: the monitoring node over real DDS (loopback).

1. CPU of the node process at the reference load (4 probes at 20 kHz in 1000-sample
   frames, speed at 50 Hz, updates at 10 Hz), from /proc over 15 s of publishing.
2. End-to-end latency: the speed sits just below the first zone (WARN) while a component
   at the zone's frequency grows (below the large-amplitude alarm level); then the speed
   and probe frames step into the zone; the latency is from publishing the first frame
   inside the zone to receiving the ERROR status, over 20 trials (median and p99), with
   a 0.1 s update period.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

NS = "/bench"
DOMAIN = 91
RATE = 20_000.0
FRAME = 1000
PROBES = [(f"p{i}", 0.27, math.radians(60.0 + 75.0 * i)) for i in range(4)]


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN))
    tmp = Path(tempfile.mkdtemp(prefix="bench_node_"))
    os.environ["ROS_LOG_DIR"] = str(tmp / "log")
    import rclpy
    from disk_flutter_msgs.msg import FlutterStatus, ProbeFrame, SpindleSpeed

    from disk_flutter_ros.ros import convert, qos
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.diskfile import load_disk

    fmap = compute_map(load_disk())
    map_file = tmp / "map.json"
    fmap.save(map_file)
    zone = next(z for z in fmap.flutter_zones if not z.open_start and not z.open_end)
    node_cmd = [
        sys.executable,
        "-m",
        "disk_flutter_ros.cli",
        "monitor",
        "--ros-args",
        "-r",
        f"__ns:={NS}",
        "-p",
        f"map_file:={map_file}",
        "-p",
        "update_rate_hz:=10.0",
        "-p",
        "monitor.min_dwell_s:=0.5",
        "-p",
        "monitor.spectrum_rate_hz:=10.0",
    ]
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        node_cmd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    rclpy.init()
    node = rclpy.create_node("bench_publisher", namespace=NS)
    pub_speed = node.create_publisher(SpindleSpeed, "spindle_speed", qos.SENSOR)
    pub_probe = node.create_publisher(ProbeFrame, "probes", qos.PROBES)
    states: list[tuple[float, str]] = []
    node.create_subscription(
        FlutterStatus,
        "flutter_status",
        lambda m: states.append((time.monotonic(), m.state)),
        qos.LATCHED,
    )
    rng = np.random.default_rng(1)
    clock = node.get_clock()

    def publish(rpm: float, t: float, flutter_m: float) -> None:
        stamp = clock.now().nanoseconds
        pub_speed.publish(convert.speed_msg(stamp, "bench", rpm))
        tt = t + np.arange(FRAME) / RATE
        base = 5e-6 * np.sin(2 * np.pi * rpm / 60 * tt) + 3e-7 * rng.standard_normal(FRAME)
        x = base + flutter_m * np.sin(2 * np.pi * zone.frequency_hz * tt)
        for pid, r, a in PROBES:
            pub_probe.publish(convert.probe_msg(stamp, pid, RATE, r, a, x))

    def run_for(seconds: float, rpm: float, flutter_m: float, t0: float) -> float:
        """Publish in real time for ``seconds``; returns the data time reached."""
        start = time.monotonic()
        t = t0
        while time.monotonic() - start < seconds:
            publish(rpm, t, flutter_m)
            t += FRAME / RATE
            while time.monotonic() - start < t - t0:
                rclpy.spin_once(node, timeout_sec=0.001)
        return t

    try:
        deadline = time.monotonic() + 60
        while not states and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        # 1. CPU at the reference load (a stable speed below the first zone).
        t = run_for(3.0, zone.start_rpm - 200, 0.0, 0.0)
        c0, w0 = cpu_seconds(proc.pid), time.monotonic()
        t = run_for(15.0, zone.start_rpm - 200, 0.0, t)
        cpu = (cpu_seconds(proc.pid) - c0) / (time.monotonic() - w0)
        # 2. Latency trials inside the zone.
        latencies = []
        frame_s = FRAME / RATE
        below, inside = zone.start_rpm - 30.0, zone.peak_rpm
        for _ in range(20):
            t = run_for(3.0, below, 0.0, t)  # quiet, just below the zone: WARN
            # A component at the zone's frequency starts to grow (still below the zone).
            grow_t0 = t
            start = time.monotonic()
            while time.monotonic() - start < 2.0:
                publish(below, t, min(5e-5 * math.exp(t - grow_t0), 4.5e-4))
                t += frame_s
                while time.monotonic() - start < t - grow_t0:
                    rclpy.spin_once(node, timeout_sec=0.001)
            n_before = len(states)
            t_first = None
            start = time.monotonic()
            k = 0
            while time.monotonic() - start < 3.0:
                publish(inside, t, min(5e-5 * math.exp(t - grow_t0), 4.5e-4))
                t_first = t_first if t_first is not None else time.monotonic()
                t += frame_s
                k += 1
                hit: list[float] = []
                while time.monotonic() - start < k * frame_s and not hit:
                    rclpy.spin_once(node, timeout_sec=0.001)
                    hit = [tr for tr, s in states[n_before:] if s in ("FLUTTER", "LOCKED_IN")]
                if hit:
                    latencies.append(hit[0] - t_first)
                    break
        lat = np.array(latencies) * 1e3
        if os.environ.get("BENCH_VERBOSE"):
            print("  latencies (ms):", np.round(lat, 1).tolist())
        print("monitoring node over DDS (loopback), default disk")
        print(
            f"  reference load (4 probes x 20 kHz, 1000-sample frames): node CPU "
            f"{100 * cpu:.1f} % of one core (goal < 10 %)"
        )
        if lat.size:
            print(
                f"  probe frame entering the zone -> ERROR status: median {np.median(lat):.1f} ms,"
                f" p99 {np.percentile(lat, 99):.1f} ms, max {lat.max():.1f} ms over {lat.size}"
                f" trials (update period 100 ms; goal p99 < 100 ms)"
            )
        else:
            print("  no ERROR status seen in the latency trials")
    finally:
        node.destroy_node()
        rclpy.shutdown()
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)


if __name__ == "__main__":
    main()
