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
   BENCH_VERBOSE=1.

Frames are stamped with their data time (a sensor's sample clock) and published once
complete; the status is read with the tests' Listener (tests/rosproc.py).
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
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))  # rosproc: the tests' DDS listener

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

    from rosproc import Listener, monitor_args

    fmap = compute_map(load_disk())
    map_file = tmp / "map.json"
    fmap.save(map_file)
    zone = next(z for z in fmap.flutter_zones if not z.open_start and not z.open_end)
    params = {
        "map_file": map_file,
        "update_rate_hz": "10.0",
        "monitor.min_dwell_s": "0.5",
        "monitor.spectrum_rate_hz": "10.0",
    }
    node_cmd = [sys.executable, *monitor_args(params, NS)]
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
    status_topic = f"{NS}/flutter_status"
    listener = Listener(DOMAIN, "bench_listener")
    listener.subscribe(FlutterStatus, status_topic, qos.LATCHED)
    spin = listener.executor.spin_once
    rng = np.random.default_rng(1)
    clock = node.get_clock()

    frame_s = FRAME / RATE
    # Data time t (s) runs with the wall clock from t0 = 0 at anchor[0] (monotonic) and
    # stamp anchor[1] (ROS clock): frame [t, t + frame_s) is published when complete, at
    # t + frame_s, and stamped with t, as a sensor's sample clock does. (Stamped with the
    # time of publishing, a publisher delayed by more than the monitor's gap tolerance,
    # 5 ms, makes a stamp gap, which the node rightly reports as a SENSOR_FAULT for
    # fault_hold_s, 2 s: a trial of 2 s with no FLUTTER.)
    anchor: list[float] = []

    def publish(rpm: float, t: float, flutter_m: float) -> None:
        stamp = int(anchor[1]) + round(t * 1e9)
        pub_speed.publish(convert.speed_msg(stamp, "bench", rpm))
        tt = t + np.arange(FRAME) / RATE
        base = 5e-6 * np.sin(2 * np.pi * rpm / 60 * tt) + 3e-7 * rng.standard_normal(FRAME)
        x = base + flutter_m * np.sin(2 * np.pi * zone.frequency_hz * tt)
        for pid, r, a in PROBES:
            pub_probe.publish(convert.probe_msg(stamp, pid, RATE, r, a, x))

    def wait_until(t: float, done: Any = None) -> bool:
        """Spin until the data time t is reached on the wall clock (or done() is true)."""
        while time.monotonic() - anchor[0] < t:
            spin(timeout_sec=0.001)
            if done is not None and done():
                return True
        return False

    def run_for(seconds: float, rpm: float, flutter_m: Any, t: float) -> float:
        """Publish in real time for ``seconds`` from data time t (``flutter_m``: a number
        or a function of t); returns the data time reached."""
        end = t + seconds
        while t < end - 1e-9:
            wait_until(t + frame_s)
            publish(rpm, t, flutter_m(t) if callable(flutter_m) else flutter_m)
            t += frame_s
        return t

    try:
        listener.wait_for_first(status_topic, 60.0)  # the node is up
        anchor[:] = [time.monotonic(), clock.now().nanoseconds]
        # 1. CPU at the reference load (a stable speed below the first zone).
        t = run_for(3.0, zone.start_rpm - 200, 0.0, 0.0)
        c0, w0 = cpu_seconds(proc.pid), time.monotonic()
        t = run_for(15.0, zone.start_rpm - 200, 0.0, t)
        cpu = (cpu_seconds(proc.pid) - c0) / (time.monotonic() - w0)
        # 2. Latency trials inside the zone.
        latencies = []
        slow: list[str] = []  # what the node said in the trials over 100 ms (or with no ERROR)
        trials = 20
        below, inside = zone.start_rpm - 30.0, zone.peak_rpm
        for trial in range(trials):
            t = run_for(3.0, below, 0.0, t)  # quiet, just below the zone: WARN
            # A component at the zone's frequency starts to grow (still below the zone).
            grow_t0 = t

            def growing(x: float, t0: float = grow_t0) -> float:
                return min(5e-5 * math.exp(x - t0), 4.5e-4)

            t = run_for(2.0, below, growing, t)
            # Into the zone: from the first frame inside, until the ERROR status.
            n_before = len(listener.received[status_topic])

            def hits(n: int = n_before) -> list[float]:
                return [
                    tr
                    for tr, s in listener.states(status_topic, n)
                    if s in ("FLUTTER", "LOCKED_IN")
                ]

            wait_until(t + frame_s)
            t_first: float | None = None
            end = t + 3.0
            hit: list[float] = []
            while t < end and not hit:
                publish(inside, t, growing(t))
                t_first = t_first if t_first is not None else time.monotonic()
                t += frame_s
                wait_until(t + frame_s, hits)
                hit = hits()
            assert t_first is not None
            if hit:
                latencies.append(hit[0] - t_first)
            if not hit or hit[0] - t_first > 0.1:
                said = [
                    f"{1e3 * (tr - t_first):+.0f} ms {m.state} (growth {m.growth_rate_1_s:.2f}"
                    f" 1/s, amplitude {1e6 * m.amplitude_m:.0f} um): {m.message[:90]}"
                    for tr, m in listener.received[status_topic][n_before:]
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
                f" {int((lat > 100).sum())}; no ERROR within 3 s: {trials - lat.size}"
            )
        else:
            print("  no ERROR status seen in the latency trials")
    finally:
        listener.close()
        node.destroy_node()
        rclpy.shutdown()
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)


if __name__ == "__main__":
    main()
