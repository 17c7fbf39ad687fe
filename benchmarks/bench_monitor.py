"""Benchmark the Monitor under the reference load.

Reference load: 4 probes at 20 kHz in frames of 1000 samples (20 frames/s/probe), speed at
100 Hz, update at 10 Hz. The frames are generated before timing; only the Monitor calls are
timed (process CPU time). Prints the probe samples processed per second of one core and
the fraction of one core the reference load uses.

Usage::

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_monitor.py [--seconds 30] [--map map.json]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from disk_flutter_ros.monitor import Monitor, MonitorConfig
from disk_flutter_ros.solver.flutter_map import FlutterMap

PROBES = ("p0", "p1", "p2", "p3")
FS = 20_000.0
FRAME = 1000
UPDATE_HZ = 10.0
SPEED_HZ = 100.0
NS = 1_000_000_000


def _map(path: str | None) -> FlutterMap:
    if path:
        return FlutterMap.load(path)
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.diskfile import load_disk

    return compute_map(load_disk())


def _events(seconds: float, speed_rpm: float, seed: int) -> list[tuple]:
    """Time-ordered monitor calls: ("speed", t, v), ("frame", pid, t, x), ("update", t)."""
    rng = np.random.default_rng(seed)
    frame_ns = round(FRAME * NS / FS)
    out: list[tuple] = []
    t_end = round(seconds * NS)
    ticks = sorted(
        {("s", t) for t in range(0, t_end, round(NS / SPEED_HZ))}
        | {("f", t) for t in range(0, t_end, frame_ns)}
        | {("u", t) for t in range(round(NS / UPDATE_HZ), t_end + 1, round(NS / UPDATE_HZ))},
        key=lambda e: (e[1], e[0]),
    )
    for kind, t in ticks:
        if kind == "s":
            out.append(("speed", t, speed_rpm + rng.normal(0.0, 0.5)))
        elif kind == "f":
            tt = t / NS + np.arange(FRAME) / FS
            for i, pid in enumerate(PROBES):
                x = (
                    20e-6 * np.sin(2 * np.pi * speed_rpm / 60.0 * tt + i)
                    + 5e-6 * np.sin(2 * np.pi * 137.0 * tt)
                    + 1e-6 * rng.standard_normal(FRAME)
                ).astype(np.float32)  # as it comes out of a ProbeFrame message
                out.append(("frame", pid, t, x))
        else:
            out.append(("update", t))
    return out


def run(seconds: float, fmap: FlutterMap, config: MonitorConfig) -> tuple[float, int]:
    """CPU seconds spent in the Monitor and probe samples processed."""
    events = _events(seconds, 2200.0, seed=1)
    mon = Monitor(fmap, config)
    samples = 0
    cpu0 = time.process_time()
    for e in events:
        if e[0] == "frame":
            mon.on_probe_frame(e[1], e[2], FS, e[3])
            samples += FRAME
        elif e[0] == "speed":
            mon.on_speed(e[1], e[2])
        else:
            a = mon.update(e[1])
    cpu = time.process_time() - cpu0
    assert a.state.value in ("OK", "APPROACHING"), a.message
    return cpu, samples


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated data time (s)")
    ap.add_argument("--map", default=None, help="flutter map JSON (default: compute it)")
    args = ap.parse_args(argv)
    fmap = _map(args.map)
    config = MonitorConfig()
    cpu, samples = run(args.seconds, fmap, config)
    rate = samples / cpu
    load = len(PROBES) * FS
    print(f"data time           : {args.seconds:.1f} s, {samples} probe samples")
    print(f"monitor CPU time    : {cpu:.3f} s")
    print(f"throughput          : {rate:,.0f} probe samples per second per core")
    print(
        f"reference load      : {len(PROBES)} probes x {FS:.0f} Hz, frames of {FRAME}, "
        f"update {UPDATE_HZ:g} Hz, spectrum {config.spectrum_rate_hz:g} Hz"
    )
    frac = cpu / args.seconds
    print(f"CPU fraction used   : {frac:.1%} of one core ({load / rate:.1%} by rate)")
    print(f"goal < 10 % of one core: {'met' if frac < 0.10 else 'NOT met'}")


if __name__ == "__main__":
    main()
