"""Simulated seconds per wall-clock second of the simulated saw, and when writing a bag.

Default: the default disk, its four default probes at 20 kHz, the ``runup-through-zone``
scenario (about 27 simulated seconds), the default SimConfig. The map computation and the
disk assembly are excluded (done once, before timing); the eigen-decompositions are
included (a fresh Simulator has an empty cache), and their solver time is reported
separately (by default they run in the Simulator's prefetch thread, overlapped with the
integration, so the figure "without them" only applies to the one-thread run).

Then the bag case (goal: at least 50x real time when writing a bag): a 20 s run-up (the
scenario's ramp, over 20 s) simulated straight into a bag with ``write_sim_bag`` (as
``disk-flutter sim --out`` does), printed beside the same with the prefetch thread off
(one thread: what a single free CPU gives), and the time to only write the same samples
to a bag (the events generated beforehand into a list, then written by ``write_sim_bag``).
The machine's load matters: on a shared machine compare figures of the same run only.

    PYTHONPATH=. python benchmarks/bench_sim.py [--scenario NAME] [--rate HZ]
        [--speed-resolution RPM] [--block S] [--repeat N] [--no-prefetch]
        [--bag-seconds S | --no-bag]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from disk_flutter_ros.sim import (
    SCENARIOS,
    ProbeFrameData,
    SimConfig,
    SimEvent,
    Simulator,
    build_scenario,
    parse_profile,
)
from disk_flutter_ros.sim.to_bag import write_sim_bag
from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.diskfile import load_disk
from disk_flutter_ros.solver.system import assemble


def _time_eigen_solves(sim: Simulator) -> list[float]:
    """Wrap the simulator's eigen solve to accumulate its wall time (s) in the result."""
    total = [0.0]
    solve = sim._solve

    def timed(*key: float) -> Any:  # (speed rpm, traction Pa, heating K)
        t = time.perf_counter()
        try:
            return solve(*key)
        finally:
            total[0] += time.perf_counter() - t

    sim._solve = timed  # type: ignore[method-assign]
    return total


def run_benchmark(
    scenario: str = "runup-through-zone",
    sample_rate_hz: float = 20_000.0,
    speed_resolution_rpm: float | None = None,
    block_duration_s: float | None = None,
    repeat: int = 1,
    prefetch: bool = True,
) -> dict[str, Any]:
    """Time ``repeat`` fresh runs of ``scenario``; return the best one's figures."""
    model = load_disk()
    fmap = compute_map(model)
    system = assemble(model)
    sc = build_scenario(scenario, fmap)
    changes: dict[str, Any] = {"sample_rate_hz": sample_rate_hz}
    if speed_resolution_rpm is not None:
        changes["speed_resolution_rpm"] = speed_resolution_rpm
    if block_duration_s is not None:
        changes["block_duration_s"] = block_duration_s
    cfg = sc.sim_config(SimConfig(**changes))
    best: dict[str, Any] | None = None
    for _ in range(repeat):
        sim = Simulator(model, config=cfg, seed=1, system=system, prefetch=prefetch)
        eig_s = _time_eigen_solves(sim)
        samples = 0
        t0 = time.perf_counter()
        for ev in sim.run(sc.profile):
            if isinstance(ev, ProbeFrameData):
                samples += ev.samples_m.size
        wall = time.perf_counter() - t0
        figures = {
            "scenario": scenario,
            "simulated_s": sc.profile.duration_s,
            "wall_s": wall,
            "speedup": sc.profile.duration_s / wall,
            "eigen_solves": sim.last_run.eigen_solves,
            "eigen_s": eig_s[0],
            "speedup_without_eigen": sc.profile.duration_s / max(wall - eig_s[0], 1e-9),
            "probes": len(sim.probes),
            "sample_rate_hz": cfg.sample_rate_hz,
            "samples": samples,
            "block_duration_s": cfg.block_duration_s,
            "speed_resolution_rpm": cfg.speed_resolution_rpm,
            "prefetch": sim.prefetch,
        }
        if best is None or figures["wall_s"] < best["wall_s"]:
            best = figures
    assert best is not None
    return best


def run_bag_benchmark(
    seconds: float = 20.0, sample_rate_hz: float = 20_000.0, repeat: int = 1
) -> dict[str, Any]:
    """Time a ``seconds`` run-up simulated into a bag, and writing its events only.

    The run-up is the ``runup-through-zone`` scenario's ramp (through the first flutter
    zone of the default disk) over ``seconds``. Best of ``repeat`` runs each.
    """
    model = load_disk()
    fmap = compute_map(model)
    system = assemble(model)
    sc = build_scenario("runup-through-zone", fmap)
    ramp = next(seg for seg in sc.profile.to_text().split(";") if seg.strip().startswith("ramp"))
    _, lo, hi, _ = ramp.split()
    profile = parse_profile(f"ramp {lo} {hi} {seconds:g}s")
    cfg = sc.sim_config(SimConfig(sample_rate_hz=sample_rate_hz))

    def metadata() -> dict[str, Any]:
        return {"disk_model": model.to_dict(), "profile": profile.to_text()}

    t_bag = t_bag1 = t_sim = t_write = float("inf")
    eig1, solves1 = 0.0, 0
    messages = 0
    samples = 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat):
            sim = Simulator(model, config=cfg, seed=1, system=system)
            t0 = time.perf_counter()
            counts = write_sim_bag(
                Path(tmp) / f"sim{i}", sim.run(profile), "/saw1", "saw1", metadata
            )
            t_bag = min(t_bag, time.perf_counter() - t0)
            messages = sum(counts.values())
            sim = Simulator(model, config=cfg, seed=1, system=system, prefetch=False)
            eig_s = _time_eigen_solves(sim)
            t0 = time.perf_counter()
            write_sim_bag(Path(tmp) / f"one{i}", sim.run(profile), "/saw1", "saw1", metadata)
            wall = time.perf_counter() - t0
            if wall < t_bag1:
                t_bag1, eig1, solves1 = wall, eig_s[0], sim.last_run.eigen_solves
            sim = Simulator(model, config=cfg, seed=1, system=system)
            t0 = time.perf_counter()
            events: list[SimEvent] = list(sim.run(profile))
            t_sim = min(t_sim, time.perf_counter() - t0)
            samples = sum(e.samples_m.size for e in events if isinstance(e, ProbeFrameData))
            t0 = time.perf_counter()
            write_sim_bag(Path(tmp) / f"write{i}", events, "/saw1", "saw1", metadata)
            t_write = min(t_write, time.perf_counter() - t0)
    return {
        "simulated_s": profile.duration_s,
        "profile": profile.to_text(),
        "probes": len(sim.probes),
        "sample_rate_hz": sample_rate_hz,
        "messages": messages,
        "samples": samples,
        "sim_bag_s": t_bag,
        "sim_bag_one_thread_s": t_bag1,
        "one_thread_eigen_s": eig1,
        "one_thread_eigen_solves": solves1,
        "sim_only_s": t_sim,
        "write_only_s": t_write,
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenario", default="runup-through-zone", choices=sorted(SCENARIOS))
    ap.add_argument("--rate", type=float, default=20_000.0, help="probe sample rate, Hz")
    ap.add_argument("--speed-resolution", type=float, default=None, help="rpm (default: config)")
    ap.add_argument("--block", type=float, default=None, help="block duration, s")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--no-prefetch", action="store_true", help="scenario run without the prefetch thread"
    )
    ap.add_argument("--bag-seconds", type=float, default=20.0, help="run-up written to a bag, s")
    ap.add_argument("--no-bag", action="store_true", help="skip the bag-writing comparison")
    args = ap.parse_args(argv)
    f = run_benchmark(
        args.scenario,
        args.rate,
        args.speed_resolution,
        args.block,
        args.repeat,
        prefetch=not args.no_prefetch,
    )
    print(
        f"sim {f['scenario']}: {f['simulated_s']:.1f} simulated s in {f['wall_s']:.2f} wall s "
        f"= {f['speedup']:.1f}x real time ({f['probes']} probes at {f['sample_rate_hz']:g} Hz, "
        f"{f['samples']} samples, block {f['block_duration_s'] * 1e3:g} ms, speed resolution "
        f"{f['speed_resolution_rpm']:g} rpm)"
    )
    if f["prefetch"]:
        print(
            f"  eigen-decompositions: {f['eigen_solves']}, {f['eigen_s']:.2f} s of solver time "
            f"in the prefetch thread (overlapped; {_cpus()} CPUs)"
        )
    else:
        print(
            f"  eigen-decompositions: {f['eigen_solves']} in {f['eigen_s']:.2f} s; "
            f"without them {f['speedup_without_eigen']:.1f}x real time"
        )
    if args.no_bag:
        return
    b = run_bag_benchmark(args.bag_seconds, args.rate, max(1, min(args.repeat, 2)))
    sim_s = b["simulated_s"]
    print(
        f"sim into a bag: {sim_s:.1f} s run-up ({b['profile']}), {b['probes']} probes at "
        f"{b['sample_rate_hz']:g} Hz, {b['messages']} messages, {b['samples']} samples"
    )
    rows = (
        ("simulate + write bag", b["sim_bag_s"], "  (eigen-decompositions prefetched)"),
        ("... in one thread", b["sim_bag_one_thread_s"], "  (prefetch off)"),
        ("write only", b["write_only_s"], "  (the same samples, generated beforehand)"),
        ("simulate only", b["sim_only_s"], ""),
    )
    for what, sec, note in rows:
        print(f"  {what:20s} {sec:6.2f} s = {sim_s / sec:6.1f}x real time{note}")
    one, eig = b["sim_bag_one_thread_s"], b["one_thread_eigen_s"]
    print(
        f"  of the one-thread run: {b['one_thread_eigen_solves']} eigen-decompositions "
        f"{eig:.2f} s, the rest {one - eig:.2f} s (with no other cost, the solves alone "
        f"would allow {sim_s / eig:.0f}x)"
    )
    for label, sec in (
        ("one core (prefetch off)", b["sim_bag_one_thread_s"]),
        (f"{_cpus()} CPUs (prefetch on)", b["sim_bag_s"]),
    ):
        speed = sim_s / sec
        verdict = "met" if speed >= 50 else "NOT met"
        print(f"  goal >= 50x real time into a bag on {label}: {speed:.1f}x, {verdict}")


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


if __name__ == "__main__":
    main()
