"""Replay speed (x real time) of a long bag, beside the raw time to read and decode it.

The bag: the default disk held at 1055 rpm for 10 minutes (``hold 1055 600s``), its four
default probes at 20 kHz in frames of 1000 samples, speed at 50 Hz, written by the
simulator (``write_sim_bag``, as ``disk-flutter sim --out`` does). It is generated once
and cached in the temporary directory (keyed by the disk model and the settings).

Timed (wall clock, best of ``--repeat``):

(a) read + decode every message (``disk_flutter_ros.bag.read_messages``);
(b) the full replay (``disk_flutter_ros.replay.replay``) with the map of the bag's disk,
    split into the read+decode of (a), the Welch segment transforms (numpy's rfft, timed
    around each call) and the rest.

Prints both, as x real time, and the ratio replay / raw read. Goal: replay >= 100x real
time and within 3x of the raw read. With ``BENCH_PROFILE=1`` (or ``--profile``) the
replay is also run under cProfile and the top functions are printed.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_replay.py [--minutes 10]
        [--repeat 2] [--profile] [--top 25]
"""

from __future__ import annotations

import argparse
import cProfile
import hashlib
import json
import os
import pstats
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from disk_flutter_ros.bag import read_messages  # noqa: E402
from disk_flutter_ros.replay import replay  # noqa: E402
from disk_flutter_ros.sim import SimConfig, Simulator, parse_profile  # noqa: E402
from disk_flutter_ros.sim.to_bag import run_metadata, write_sim_bag  # noqa: E402
from disk_flutter_ros.solver.analysis import compute_map  # noqa: E402
from disk_flutter_ros.solver.diskfile import load_disk  # noqa: E402
from disk_flutter_ros.solver.flutter_map import FlutterMap  # noqa: E402

SPEED_RPM = 1055.0
RATE_HZ = 20_000.0
SEED = 1
#: Bump when the way the bag is generated changes (invalidates the cache).
CACHE_VERSION = 1


def bag_path(minutes: float) -> tuple[Path, str]:
    """Cached bag path for ``minutes`` of data, and the profile text."""
    model = load_disk()
    profile = f"hold {SPEED_RPM:g} {minutes * 60:g}s"
    key = json.dumps(
        {
            "v": CACHE_VERSION,
            "disk": model.to_dict(),
            "profile": profile,
            "rate": RATE_HZ,
            "seed": SEED,
        },
        sort_keys=True,
    )
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / "disk_flutter_ros-bench"
    return folder / f"replay-{digest}.mcap", profile


def ensure_bag(minutes: float) -> Path:
    """Generate the bag (once) and return its path."""
    path, profile_text = bag_path(minutes)
    if path.exists():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    model = load_disk()
    profile = parse_profile(profile_text)
    config = SimConfig(sample_rate_hz=RATE_HZ)
    sim = Simulator(model, config=config, seed=SEED)
    sys.stderr.write(f"bench_replay: generating {path} ({profile_text}) ...\n")
    t0 = time.perf_counter()
    staging = path.parent / f"tmp-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    tmp = staging / path.name  # the bag folder, named as it will be

    def metadata() -> dict[str, object]:
        return run_metadata(model, "profile", config, SEED, {"profile": profile.to_text()})

    write_sim_bag(tmp, sim.run(profile), "/saw1", "saw1", metadata, overwrite=True)
    tmp.replace(path)  # atomic: a killed run never leaves a half bag under the cache name
    shutil.rmtree(staging, ignore_errors=True)
    sys.stderr.write(f"bench_replay: generated in {time.perf_counter() - t0:.1f} s\n")
    return path


def time_read(path: Path) -> tuple[float, int]:
    """Wall time (s) to read and decode every message, and the message count."""
    t0 = time.perf_counter()
    n = 0
    for _msg in read_messages(path):
        n += 1
    return time.perf_counter() - t0, n


def time_replay(path: Path, fmap: FlutterMap) -> tuple[float, float, int, float, int]:
    """Wall time (s) of the full replay, the bag's duration (s), the events found, and the
    wall time (s) and rows of the Welch segment transforms in it (numpy's rfft, timed
    around each call: 6000 calls, well under 0.1 % of the replay)."""
    fft = [0.0, 0]
    rfft = np.fft.rfft

    def timed_rfft(a: Any, *args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        try:
            return rfft(a, *args, **kwargs)
        finally:
            fft[0] += time.perf_counter() - t
            fft[1] += a.shape[0] if a.ndim > 1 else 1

    np.fft.rfft = timed_rfft
    try:
        t0 = time.perf_counter()
        result = replay([path], fmap)
        wall = time.perf_counter() - t0
    finally:
        np.fft.rfft = rfft
    assert not result.errors, result.errors
    return wall, result.duration_s, len(result.events), fft[0], int(fft[1])


def profile_replay(path: Path, fmap: FlutterMap, top: int) -> None:
    """Run the replay under cProfile; print the top functions by own and by total time."""
    prof = cProfile.Profile()
    prof.enable()
    replay([path], fmap)
    prof.disable()
    stats = pstats.Stats(prof, stream=sys.stdout)
    stats.strip_dirs()
    print(f"\n-- replay profile: top {top} by own time --")
    stats.sort_stats("tottime").print_stats(top)
    print(f"-- replay profile: top {top} by cumulative time --")
    stats.sort_stats("cumulative").print_stats(top)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="bag length (min)")
    ap.add_argument("--repeat", type=int, default=2, help="timed runs (best kept)")
    ap.add_argument("--profile", action="store_true", help="also print a cProfile split")
    ap.add_argument("--top", type=int, default=25, help="functions listed by the profile")
    args = ap.parse_args(argv)
    path = ensure_bag(args.minutes)
    fmap = compute_map(load_disk())  # the bag's disk: the embedded default
    reads = [time_read(path) for _ in range(max(args.repeat, 1))]
    t_read, n_msgs = min(reads)
    runs = [time_replay(path, fmap) for _ in range(max(args.repeat, 1))]
    t_replay, duration, n_events, t_fft, n_fft = min(runs)
    files = [path] if path.is_file() else [f for f in path.rglob("*") if f.is_file()]
    size = sum(f.stat().st_size for f in files) / 1e6
    print(
        f"bag: {duration:.0f} s of the default disk at {SPEED_RPM:g} rpm, 4 probes x "
        f"{RATE_HZ:g} Hz, {n_msgs} messages, {size:.0f} MB ({path})"
    )
    print(f"  read+decode  {t_read:7.2f} s  x{duration / t_read:7.1f} real time")
    print(
        f"  replay       {t_replay:7.2f} s  x{duration / t_replay:7.1f} real time "
        f"({n_events} state changes)"
    )
    ok_rt = duration / t_replay >= 100.0
    ok_ratio = t_replay / t_read <= 3.0
    rest = t_replay - t_read - t_fft
    print(
        f"  of the replay: the read+decode ({t_read:.2f} s, timed above), {n_fft} segment "
        f"transforms {t_fft:.2f} s, the rest (feed, monitor, findings) {rest:.2f} s"
    )
    floor = t_read + t_fft
    print(
        f"  read + transforms alone: x{duration / floor:.1f} real time, "
        f"{floor / t_read:.2f}x the raw read (the best these two leave)"
    )
    print(
        f"  replay / raw read: {t_replay / t_read:.2f}  "
        f"(goal: >= 100x real time {'met' if ok_rt else 'NOT met'}, "
        f"<= 3x the raw read {'met' if ok_ratio else 'NOT met'})"
    )
    if args.profile or os.environ.get("BENCH_PROFILE"):
        profile_replay(path, fmap, args.top)


if __name__ == "__main__":
    main()
