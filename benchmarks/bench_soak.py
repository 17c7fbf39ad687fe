"""Soak: a 1-hour simulated shift written to a bag, replayed and monitored; flat is the goal.

The shift: the default disk, six 10-minute cycles (``CYCLE`` below) of idling at 1055 rpm,
a 1 MPa cut, a push to 1395 rpm (close to the first critical speed, 1410 rpm: the monitor
warns), back to 1250 rpm (in the stable window 750-1360 rpm), a 1.5 MPa cut there, and
back to 1055 rpm. Two of the default probes at 10 kHz (not four at 20 kHz: it keeps the
run to a few minutes and the bag to about 270 MB), 1000-sample frames, speed at 50 Hz,
seed 1, written by the simulator as ``disk-flutter sim --out`` does, in a temporary
directory (removed at the end) by a child process, so the replay's memory is its own.

The replay is the real one (``disk_flutter_ros.replay.replay``, the node's Monitor),
with ``Monitor.update`` wrapped to time each call and to sample the process memory. It
prints, for the first and the last 5 minutes of bag time, and for the first 5 minutes of
the last cycle (the same work as the first window):

- the peak RSS;
- the mean / p99 / max time of one update (the mean, not the median: an update that
  recomputes the spectra costs ten times one that does not, and half of them do);
- the replay's wall time per bag second;

then the deep size of the Monitor's state after 5 minutes and at the end, and of the
replay's collected findings; the messages written vs present vs analysed per topic (all
must match); the time spent in each state, the not-OK episodes and the damages (none).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_soak.py [--minutes 60]
        [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

CYCLE = (
    "hold 1055 180s; cut 120s -1e6; hold 1055 60s; ramp 1055 1395 30s; hold 1395 20s; "
    "ramp 1395 1250 10s; hold 1250 60s; cut 60s -1.5e6; ramp 1250 1055 20s; hold 1055 40s"
)  # 600 s
CYCLE_S = 600.0
PROBES = 2
RATE_HZ = 10_000.0
SEED = 1
WINDOW_S = 300.0  # first / last 5 minutes
NS = 1_000_000_000


def shift(minutes: float) -> str:
    cycles = max(1, round(minutes * 60.0 / CYCLE_S))
    return "; ".join([CYCLE] * cycles)


def write_bag(path: Path, minutes: float) -> dict[str, int]:
    """The simulator's shift into ``path`` (run in a child process); the counts written."""
    from disk_flutter_ros.sim import SimConfig, Simulator, default_probes, parse_profile
    from disk_flutter_ros.sim.to_bag import run_metadata, write_sim_bag
    from disk_flutter_ros.solver.diskfile import load_disk

    model = load_disk()
    profile = parse_profile(shift(minutes))
    config = SimConfig(sample_rate_hz=RATE_HZ)
    sim = Simulator(model, probes=default_probes(model)[:PROBES], config=config, seed=SEED)

    def metadata() -> dict[str, object]:
        return run_metadata(model, "soak shift", config, SEED, {"profile": profile.to_text()})

    return write_sim_bag(path, sim.run(profile), "/saw1", "saw1", metadata)


def deep_size(obj: object) -> int:
    """Bytes held by ``obj`` and everything it references (numpy buffers counted once)."""
    import types

    seen: set[int] = set()
    total = 0
    stack = [obj]
    while stack:
        o = stack.pop()
        if isinstance(o, np.ndarray):
            root = o
            while isinstance(root.base, np.ndarray):
                root = root.base
            if id(root) not in seen:
                seen.add(id(root))
                total += (
                    root.nbytes + sys.getsizeof(root) - (root.nbytes if root.flags.owndata else 0)
                )
            continue
        if id(o) in seen or isinstance(o, type | types.ModuleType | types.FunctionType):
            continue
        seen.add(id(o))
        total += sys.getsizeof(o)
        if isinstance(o, dict):
            stack.extend(o.keys())
            stack.extend(o.values())
        elif isinstance(o, list | tuple | set | frozenset):
            stack.extend(o)
        else:
            if hasattr(o, "__dict__"):
                stack.append(vars(o))
            for slot in getattr(type(o), "__slots__", ()):
                if hasattr(o, slot):
                    stack.append(getattr(o, slot))
    return total


def rss_kb() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def window_stats(
    t_s: np.ndarray, dt_s: np.ndarray, wall: np.ndarray, rss: np.ndarray, lo: float, hi: float
) -> dict[str, float]:
    sel = (t_s >= lo) & (t_s < hi)
    d = dt_s[sel] * 1e3
    w = wall[sel]
    return {
        "updates": int(sel.sum()),
        "peak_rss_mb": float(rss[sel].max()) / 1024.0,
        "update_mean_ms": float(np.mean(d)),
        "update_p99_ms": float(np.percentile(d, 99)),
        "update_max_ms": float(d.max()),
        "wall_ms_per_bag_s": float((w[-1] - w[0]) / max(t_s[sel][-1] - t_s[sel][0], 1e-9)) * 1e3,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="shift length (min)")
    ap.add_argument("--keep", type=Path, default=None, help="keep the bag in this folder")
    ap.add_argument("--write-only", type=Path, default=None, help=argparse.SUPPRESS)
    args, _ = ap.parse_known_args(argv)  # benchmarks/run.py leaves its own arguments
    if args.write_only is not None:  # the child process
        counts = write_bag(args.write_only, args.minutes)
        print(json.dumps(counts))
        return 0

    folder = Path(tempfile.mkdtemp(prefix="bench_soak_")) if args.keep is None else args.keep
    folder.mkdir(parents=True, exist_ok=True)
    bag = folder / "shift.mcap"
    try:
        t0 = time.perf_counter()
        if bag.exists():
            bag.unlink()
        child = subprocess.run(
            [sys.executable, __file__, "--minutes", str(args.minutes), "--write-only", str(bag)],
            capture_output=True,
            text=True,
            check=True,
        )
        written: dict[str, int] = json.loads(child.stdout.strip().splitlines()[-1])
        t_sim = time.perf_counter() - t0

        from disk_flutter_ros.monitor import Monitor
        from disk_flutter_ros.replay import run as replay_run
        from disk_flutter_ros.solver.analysis import compute_map
        from disk_flutter_ros.solver.diskfile import load_disk

        fmap = compute_map(load_disk())
        stamps: list[int] = []
        durations: list[float] = []
        walls: list[float] = []
        rss: list[int] = []
        state_bytes: dict[str, int] = {}

        class TimedMonitor(Monitor):
            def update(self, now_ns):  # type: ignore[no-untyped-def]
                t = time.perf_counter()
                a = super().update(now_ns)
                done = time.perf_counter()
                stamps.append(int(now_ns))
                durations.append(done - t)
                walls.append(done)
                rss.append(rss_kb() if len(stamps) % 10 == 1 else rss[-1])
                t_bag = (stamps[-1] - stamps[0]) / NS
                if "first" not in state_bytes and t_bag >= WINDOW_S:
                    state_bytes["first"] = deep_size(self)
                state_bytes["monitor"] = id(self)
                monitors[id(self)] = self
                return a

        monitors: dict[int, Monitor] = {}
        replay_run.Monitor = TimedMonitor  # type: ignore[misc]
        rss_before = rss_kb()
        t1 = time.perf_counter()
        result = replay_run.replay([bag], fmap)
        t_replay = time.perf_counter() - t1
        peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        monitor_first = state_bytes.get("first", 0)
        monitor_last = deep_size(monitors[state_bytes["monitor"]])
        collected = deep_size(result)  # the replay's findings: timeline, spectrogram (bounded)

        t_s = (np.array(stamps) - stamps[0]) / NS
        dt = np.array(durations)
        wall = np.array(walls)
        mem = np.array(rss, dtype=float)
        end = float(t_s[-1])
        first = window_stats(t_s, dt, wall, mem, 0.0, WINDOW_S)
        last = window_stats(t_s, dt, wall, mem, end - WINDOW_S, end + 1.0)
        # The same 5 minutes of the shift cycle as the first window, in the last cycle: the
        # same work (the last 5 minutes are another part of the cycle).
        cyc0 = math.floor((end - 1.0) / CYCLE_S) * CYCLE_S
        same = window_stats(t_s, dt, wall, mem, cyc0, cyc0 + WINDOW_S) if cyc0 > 0 else None

        size_mb = bag.stat().st_size / 1e6
        print(
            f"soak: {result.duration_s / 60:.1f} min shift of the default disk, {PROBES} probes "
            f"at {RATE_HZ / 1e3:g} kHz (1000-sample frames), speed at 50 Hz, updates every 0.1 s"
        )
        print(
            f"  simulated + written in {t_sim:.0f} s ({size_mb:.0f} MB bag); replayed in "
            f"{t_replay:.0f} s ({result.duration_s / t_replay:.0f}x real time), "
            f"{len(stamps)} updates"
        )
        print(f"  RSS before the replay {rss_before / 1024:.0f} MB, process peak {peak_mb:.0f} MB")
        print(
            f"  Monitor state (deep size, map included): {monitor_first / 1e6:.2f} MB after "
            f"5 min, {monitor_last / 1e6:.2f} MB at the end; the replay's collected findings "
            f"(timeline + spectrogram for the report): {collected / 1e6:.1f} MB at the end"
        )
        rows = [("first 5 min", first), ("last 5 min ", last)]
        if same is not None:
            rows.append((f"{cyc0 / 60:.0f}-{(cyc0 + WINDOW_S) / 60:.0f} min", same))
        for name, w in rows:
            print(
                f"  {name}: peak RSS {w['peak_rss_mb']:.1f} MB, update mean "
                f"{w['update_mean_ms']:.2f} ms, p99 {w['update_p99_ms']:.2f} ms, max "
                f"{w['update_max_ms']:.1f} ms, replay {w['wall_ms_per_bag_s']:.1f} ms per bag s "
                f"({w['updates']} updates)"
            )
        print(
            f"  last / first: peak RSS {last['peak_rss_mb'] / first['peak_rss_mb']:.3f}, "
            f"mean update {last['update_mean_ms'] / first['update_mean_ms']:.2f}, "
            f"replay time {last['wall_ms_per_bag_s'] / first['wall_ms_per_bag_s']:.2f} "
            "(flat: 1.0)"
        )
        if same is not None:
            print(
                f"  same part of the last cycle / first: mean update "
                f"{same['update_mean_ms'] / first['update_mean_ms']:.2f}, p99 "
                f"{same['update_p99_ms'] / first['update_p99_ms']:.2f}, replay time "
                f"{same['wall_ms_per_bag_s'] / first['wall_ms_per_bag_s']:.2f}; load average "
                f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (timings are wall clock)"
            )
        ok = True
        for topic in sorted(set(written) | set(result.message_counts)):
            c = result.message_counts.get(topic, {"present": 0, "analysed": 0})
            w_n = written.get(topic, 0)
            same = w_n == c["present"] == c["analysed"]
            ok = ok and same
            print(
                f"  {topic}: written {w_n}, present {c['present']}, analysed {c['analysed']}"
                + ("" if same else "  <-- MISMATCH")
            )
        states: dict[str, float] = {}
        tl = result.timeline
        for s, merged in zip(tl.state, tl.merged, strict=True):  # updates 0.1 s apart
            states[s] = states.get(s, 0.0) + 0.1 * merged
        print(
            "  time per state (s): "
            + ", ".join(f"{k} {v:.0f}" for k, v in sorted(states.items(), key=lambda kv: -kv[1]))
        )
        episodes = []
        for e, nxt in zip(result.events, [*result.events[1:], None], strict=True):
            if e.state not in ("OK", "STALE"):
                t_end = nxt.t_s if nxt is not None else result.duration_s
                rpm = e.speed_rpm if e.speed_rpm is not None else float("nan")
                episodes.append(f"{e.state.value} {e.t_s:.0f}+{t_end - e.t_s:.0f} s @{rpm:.0f}")
        print(f"  not-OK episodes ({len(episodes)}): " + "; ".join(episodes[:12]))
        print(f"  damages: {result.errors or 'none'}")
        ok = ok and not result.errors
        print("  all messages accounted for" if ok else "  MESSAGES NOT ACCOUNTED FOR")
        return 0 if ok else 1
    finally:
        if args.keep is None:
            shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    code = main()
    if code:  # not sys.exit(0): benchmarks/run.py runs this file in its own process
        sys.exit(code)
