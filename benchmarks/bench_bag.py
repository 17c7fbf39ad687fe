"""Bag write / read+decode throughput.

A bag of ``--seconds`` (default 60) of a saw: 4 probes at 20 kHz in frames of 1000 samples
(80 ProbeFrames/s) + the spindle speed at 50 Hz. Times BagWriter.write (the CDR encoder +
zstd chunks), the full read + decode (read_messages), the raw read, and the samples to
numpy float64 as the replay does; prints MB/s, messages/s and x real time. Then the CDR
codec alone (``schemas.codec(type).decode`` / ``.encode``, no file): ProbeFrames of 1000
and of 10 samples and SpindleSpeed, messages/s, best of 5 runs.

    .venv/bin/python benchmarks/bench_bag.py [--seconds 60] [--compression zstd|lz4|none]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from disk_flutter_ros.bag import BagWriter, read_messages, read_raw_messages, summary  # noqa: E402

RATE_HZ = 20_000.0
FRAME = 1000
PROBES = (("p0", 0.27, 0.0), ("p1", 0.27, math.pi / 2), ("p2", 0.27, math.pi), ("p3", 0.2, 4.0))
SPEED_HZ = 50.0
NS = 1_000_000_000
SPEED = ("/saw1/spindle_speed", "disk_flutter_msgs/msg/SpindleSpeed")
PROBE = ("/saw1/probes", "disk_flutter_msgs/msg/ProbeFrame")


def stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // NS, "nanosec": ns % NS}


def write_bag(path: Path, seconds: float, compression: str) -> tuple[float, int]:
    rng = np.random.default_rng(1)
    t0 = 1_700_000_000 * NS
    n_frames = int(seconds * RATE_HZ / FRAME)
    frame_ns = int(FRAME / RATE_HZ * NS)
    speed_every = int(NS / SPEED_HZ)
    next_speed = 0
    n = 0
    # the data generation is outside the timed part
    data = (1e-5 * rng.standard_normal((len(PROBES), FRAME))).astype(np.float32)
    elapsed = 0.0
    with BagWriter(path, compression=compression) as w:
        for k in range(n_frames):
            t = k * frame_ns
            msgs = []
            while next_speed <= t:
                msgs.append(
                    (
                        SPEED,
                        {
                            "header": {"stamp": stamp(t0 + next_speed)},
                            "saw_id": "saw1",
                            "speed_rpm": 3000.0 + next_speed / NS,
                        },
                        t0 + next_speed,
                    )
                )
                next_speed += speed_every
            for i, (pid, r, a) in enumerate(PROBES):
                msg = {
                    "header": {"stamp": stamp(t0 + t)},
                    "probe_id": pid,
                    "sample_rate_hz": RATE_HZ,
                    "radius_m": r,
                    "angle_rad": a,
                    "samples_m": data[i] + np.float32(k * 1e-9),
                }
                msgs.append((PROBE, msg, t0 + t + frame_ns))
            c0 = time.perf_counter()
            for (topic, typ), msg, log_t in msgs:
                w.write(topic, typ, msg, log_t)
                n += 1
            elapsed += time.perf_counter() - c0
        c0 = time.perf_counter()
    elapsed += time.perf_counter() - c0  # finish()
    return elapsed, n


def codec_rates(n: int = 4000, repeats: int = 5) -> list[tuple[str, float, float]]:
    """(message, decode msg/s, encode msg/s) of the CDR codec alone, best of ``repeats``."""
    from disk_flutter_ros.bag.schemas import codec

    cases = [
        (
            f"ProbeFrame[{k}]",
            PROBE[1],
            {
                "header": {"stamp": stamp(1_700_000_000 * NS), "frame_id": ""},
                "probe_id": "p0",
                "sample_rate_hz": RATE_HZ,
                "radius_m": 0.27,
                "angle_rad": 0.0,
                "samples_m": np.linspace(0.0, 1e-5, k, dtype=np.float32),
            },
        )
        for k in (FRAME, 10)
    ]
    cases.append(
        (
            "SpindleSpeed",
            SPEED[1],
            {"header": {"stamp": stamp(1_700_000_000 * NS)}, "saw_id": "saw1", "speed_rpm": 3e3},
        )
    )
    out = []
    for name, type_name, msg in cases:
        c = codec(type_name)
        data = c.encode(msg)
        best_dec = best_enc = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(n):
                c.decode(data)
            best_dec = min(best_dec, time.perf_counter() - t0)
            t0 = time.perf_counter()
            for _ in range(n):
                c.encode(msg)
            best_enc = min(best_enc, time.perf_counter() - t0)
        out.append((name, n / best_dec, n / best_enc))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--compression", default="zstd", choices=("zstd", "lz4", "none"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        t_write, n = write_bag(path, args.seconds, args.compression)
        size = path.stat().st_size
        payload = 0
        t0 = time.perf_counter()
        n_read = 0
        for raw in read_raw_messages(path):
            payload += len(raw.data)
            n_read += 1
        t_raw = time.perf_counter() - t0
        t0 = time.perf_counter()
        n_dec = 0
        samples = 0
        for _topic, _typ, _t, msg in read_messages(path):
            n_dec += 1
            s = getattr(msg, "samples_m", None)
            if s is not None:
                samples += np.asarray(s, dtype=np.float64).size
        t_dec = time.perf_counter() - t0
        t0 = time.perf_counter()
        s = summary(path)
        t_sum = time.perf_counter() - t0
        assert n_read == n == n_dec == s.message_count, (n, n_read, n_dec, s.message_count)
    mb = payload / 1e6
    print(
        f"bag: {args.seconds:g} s of 4 probes x {RATE_HZ:g} Hz (frames of {FRAME}) + "
        f"{SPEED_HZ:g} Hz speed = {n} messages, {mb:.1f} MB CDR, file {size / 1e6:.1f} MB "
        f"({args.compression})"
    )
    for what, sec in (("write", t_write), ("read raw", t_raw), ("read+decode", t_dec)):
        print(
            f"  {what:12s} {sec:7.3f} s  {mb / sec:8.1f} MB/s  {n / sec:9.0f} msg/s  "
            f"x{args.seconds / sec:7.1f} real time"
        )
    print(f"  summary      {t_sum * 1e3:7.2f} ms (from the statistics record)")
    print(f"  decoded {samples} samples ({samples / RATE_HZ / len(PROBES):.1f} s per probe)")
    print("codec alone (no file), best of 5:")
    for name, dec, enc in codec_rates():
        print(f"  {name:16s} decode {dec:9.0f} msg/s  encode {enc:9.0f} msg/s")


if __name__ == "__main__":
    main()
