"""Fleet throughput: the same bags serial (one process, no Dask), in two plain worker
processes (no Dask), and through ``disk-flutter fleet``'s driver on a LocalCluster of 1 and
of 2 worker processes.

The fleet: ``--saws`` x ``--shifts`` bags (default 4 x 2 = 8) of ``--duration-s`` (default
60 s) each, the default disk held at its steady-stable speed, two probes at 10 kHz
(``disk_flutter_ros.fleet.demo.simulate_fleet``, no drift, no damage), generated once and
cached in the temporary directory; one precomputed map for all (``--map``), so the runs time
the bags, not the map.

Every run calls the same ``task.analyse_bag`` with an output folder (serial: in this
process's main thread; the others: in their worker processes), and each call reports its
own cost: wall time, CPU time of its process and of its thread, and its thread's page
faults. Timed (wall clock): serial; 2 plain processes (``ProcessPoolExecutor``, the
ceiling of two processes on this machine without Dask); 1 and 2 Dask workers
(``driver.run_fleet`` into a fresh output folder), in total (cluster start-up and shutdown
included) and from the moment the cluster is up to the last result (the part that scales;
the goal's figure; start-up and shutdown are printed apart). Printed: bag time analysed per
wall second; the speed-up of 2 workers over serial (goal >= 1.8x for these CPU-bound bags:
met / NOT met); the per-bag CPU side by side (serial vs in a worker: a worker that costs
more CPU per bag than serial cannot scale, whatever the machine's other load); the overhead
per bag of going through Dask; the driver process's CPU (client, scheduler, nannies); and
the projected time of a mill-day (20 saws x 24 h of bags) per worker core.

The machine's cores may be shared with other work: the wall figures are what this run
measured; the CPU figures come from inside the tasks and hold on a shared machine (up to the
slow-down of a core whose neighbour is busy); ``--repeat N`` repeats the timed runs and
prints each run's ratio and their median; ``--before`` adds 2 workers with dask's own
settings (the profiler off), as the fleet ran before ``driver.LOCAL_CLUSTER_CONFIG``.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_fleet.py [--duration-s 60]
        [--repeat N] [--before]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import os
import shutil
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from disk_flutter_ros.fleet import driver  # noqa: E402
from disk_flutter_ros.fleet.demo import simulate_fleet  # noqa: E402
from disk_flutter_ros.fleet.driver import run_fleet  # noqa: E402
from disk_flutter_ros.fleet.task import analyse_bag  # noqa: E402
from disk_flutter_ros.solver.analysis import compute_map  # noqa: E402
from disk_flutter_ros.solver.diskfile import load_disk  # noqa: E402
from disk_flutter_ros.solver.flutter_map import SCHEMA_VERSION  # noqa: E402
from disk_flutter_ros.threads import limit_process  # noqa: E402

CACHE_VERSION = 2  # 2: map files carry content_sha256 (issue 18)
GOAL = 1.8
MILL_DAY_H = 20 * 24.0


def fleet_bags(saws: int, shifts: int, duration_s: float) -> tuple[list[Path], Path]:
    key = json.dumps(
        {
            "v": CACHE_VERSION,
            "map_schema": SCHEMA_VERSION,
            "disk": load_disk().to_dict(),
            "n": [saws, shifts, duration_s],
        },
        sort_keys=True,
    )
    folder = Path(tempfile.gettempdir()) / (
        "disk_flutter_bench_fleet_" + hashlib.sha256(key.encode()).hexdigest()[:12]
    )
    done = folder / "done"
    if not done.exists():
        shutil.rmtree(folder, ignore_errors=True)
        print(f"simulating {saws * shifts} bags of {duration_s:g} s into {folder} ...")
        simulate_fleet(folder / "bags", saws, shifts, duration_s, drift_saw=None, damaged=None)
        compute_map(load_disk()).save(folder / "map.json")
        done.write_text("ok\n")
    return sorted((folder / "bags").glob("*/*.mcap")), folder / "map.json"


def fresh_out() -> Path:
    return Path(tempfile.mkdtemp(prefix="bench_fleet_out_"))


def timed_serial(bags: list[Path], map_file: Path) -> tuple[float, list[dict[str, Any]]]:
    """(wall s, per-bag results) of the bags one after the other in this process."""
    out = fresh_out()
    try:
        t0 = time.perf_counter()
        results = [analyse_bag(str(b), str(map_file), str(out)) for b in bags]
        return time.perf_counter() - t0, results
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _ready() -> int:
    return os.getpid()


def timed_processes(bags: list[Path], map_file: Path, n: int) -> tuple[float, list[dict[str, Any]]]:
    """(wall s once the processes are up, per-bag results) of the bags on ``n`` plain
    worker processes (spawned, BLAS limited, the package imported; no Dask)."""
    out = fresh_out()
    ctx = multiprocessing.get_context("spawn")
    try:
        with ProcessPoolExecutor(n, mp_context=ctx, initializer=limit_process) as pool:
            for f in [pool.submit(_ready) for _ in range(n)]:
                f.result()
            t0 = time.perf_counter()
            futures = [pool.submit(analyse_bag, str(b), str(map_file), str(out)) for b in bags]
            results = [f.result() for f in futures]
            return time.perf_counter() - t0, results
    finally:
        shutil.rmtree(out, ignore_errors=True)


def timed_fleet(bags: list[Path], map_file: Path, workers: int) -> dict[str, Any]:
    """A fresh run's times (s): ``total`` (start-up and shutdown included), ``running``
    (from the moment the cluster is up to the last result), ``shutdown`` (the last result
    to the return), ``driver_cpu`` (CPU of this process while running: client, scheduler,
    nannies), and the per-bag ``results``."""
    out = fresh_out()
    up: list[tuple[float, float]] = []
    last: list[tuple[float, float]] = []

    def progress(done: int, total: int) -> None:
        if done == total:
            last.append((time.perf_counter(), time.process_time()))

    try:
        t0 = time.perf_counter()
        run = run_fleet(
            [str(b) for b in bags],
            out,
            workers=workers,
            map_file=str(map_file),
            progress=progress,
            on_cluster=lambda *_: up.append((time.perf_counter(), time.process_time())),
        )
        t1 = time.perf_counter()
    finally:
        shutil.rmtree(out, ignore_errors=True)
    assert not any(r["errors"] for r in run.results), [r["errors"] for r in run.results]
    return {
        "total": t1 - t0,
        "running": last[-1][0] - up[0][0],
        "shutdown": t1 - last[-1][0],
        "driver_cpu": last[-1][1] - up[0][1],
        "results": run.results,
    }


def per_bag(results: list[dict[str, Any]]) -> dict[str, float]:
    """Means over the bags of what each task reported about itself."""
    n = len(results)

    def mean(key: str) -> float:
        return sum(r[key] for r in results) / n

    wall: dict[int, float] = {}
    cpu: dict[int, float] = {}
    for r in results:
        wall[r["worker_pid"]] = wall.get(r["worker_pid"], 0.0) + r["analysis_wall_s"]
        cpu[r["worker_pid"]] = cpu.get(r["worker_pid"], 0.0) + r["analysis_cpu_s"]
    return {
        "wall": mean("analysis_wall_s"),
        "cpu": mean("analysis_cpu_s"),
        "thread": mean("analysis_thread_cpu_s"),
        "others": max(mean("analysis_cpu_s") - mean("analysis_thread_cpu_s"), 0.0),
        "faults": mean("analysis_page_faults"),
        "busiest_wall": max(wall.values()),
        "busiest_cpu": max(cpu.values()),
        "total_cpu": sum(cpu.values()),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--saws", type=int, default=4)
    ap.add_argument("--shifts", type=int, default=2)
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=1, help="timed runs (each: all the modes)")
    ap.add_argument(
        "--before",
        action="store_true",
        help="also 2 workers with dask's defaults (profiler off), as before fleet/driver.py's "
        "LOCAL_CLUSTER_CONFIG",
    )
    args = ap.parse_args()
    limit_process()
    bags, map_file = fleet_bags(args.saws, args.shifts, args.duration_s)
    n = len(bags)
    bag_time = n * args.duration_s
    print(
        f"fleet: {n} bags x {args.duration_s:g} s = {bag_time:g} s of bag time; "
        f"{os.cpu_count()} CPUs; OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}"
    )
    analyse_bag(str(bags[0]), str(map_file))  # warm-up: imports, map load
    ratios: list[float] = []
    for rep in range(args.repeat):
        if args.repeat > 1:
            print(f"-- run {rep + 1} of {args.repeat}")
        ratios.append(one_run(bags, map_file, bag_time, args.before))
    if args.repeat > 1:
        med = statistics.median(ratios)
        print(
            f"RESULT over {args.repeat} runs: 2 workers vs serial "
            f"{', '.join(f'{r:.2f}x' for r in ratios)}; median {med:.2f}x "
            f"(goal >= {GOAL}x: {'met' if med >= GOAL else 'NOT met'})"
        )
    return 0


def with_dask_defaults(bags: list[Path], map_file: Path, workers: int) -> dict[str, Any]:
    """``timed_fleet`` with dask's own settings but the profiler off (the fleet before
    LOCAL_CLUSTER_CONFIG). The nanny writes its pre-spawn variables (MALLOC_TRIM_THRESHOLD_)
    into this process's environment too: put back as they were, or the later runs' worker
    processes would inherit them."""
    saved_config, saved_env = driver.LOCAL_CLUSTER_CONFIG, dict(os.environ)
    driver.LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False}
    try:
        return timed_fleet(bags, map_file, workers)
    finally:
        driver.LOCAL_CLUSTER_CONFIG = saved_config
        os.environ.clear()
        os.environ.update(saved_env)


def one_run(bags: list[Path], map_file: Path, bag_time: float, before: bool = False) -> float:
    """One timed run of every mode; prints it and returns the 2-worker speed-up."""
    n = len(bags)
    serial, serial_results = timed_serial(bags, map_file)
    cols: dict[str, dict[str, float]] = {"serial": per_bag(serial_results)}
    print(f"serial (this process, no Dask): {serial:7.2f} s  ({bag_time / serial:6.1f}x real time)")
    plain, plain_results = timed_processes(bags, map_file, 2)
    cols["2 processes"] = per_bag(plain_results)
    print(
        f"2 plain processes (no Dask):    {plain:7.2f} s once up ({bag_time / plain:6.1f}x real "
        f"time): {serial / plain:.2f}x serial"
    )
    rows: dict[int, dict[str, Any]] = {}
    for workers in (1, 2):
        row = rows[workers] = timed_fleet(bags, map_file, workers)
        assert len(row["results"]) == n
        cols[f"{workers} worker{'s' if workers > 1 else ''}"] = per_bag(row["results"])
        print(
            f"fleet, {workers} worker{'s' if workers > 1 else ' '}: {row['total']:7.2f} s total, "
            f"{row['running']:7.2f} s from the cluster up to the last result "
            f"({bag_time / row['running']:6.1f}x real time)"
        )
    if before:
        row = rows[0] = with_dask_defaults(bags, map_file, 2)
        cols["2 w, before"] = per_bag(row["results"])
        print(
            f"fleet, 2 workers with dask's defaults (before): {row['total']:7.2f} s total, "
            f"{row['running']:7.2f} s from the cluster up to the last result "
            f"({serial / row['running']:.2f}x serial)"
        )
    names = list(cols)
    print("per bag, as each task measured itself:" + "".join(f"{k:>13s}" for k in names))
    lines = (
        ("  wall (s)", "wall", 1.0, ".3f"),
        ("  CPU of its process (s)", "cpu", 1.0, ".3f"),
        ("  CPU of its thread (s)", "thread", 1.0, ".3f"),
        ("  CPU of the other threads (ms)", "others", 1e3, ".0f"),
        ("  page faults of its thread", "faults", 1.0, ".0f"),
    )
    for label, key, scale, fmt in lines:
        print(f"{label:38s}" + "".join(f"{scale * cols[k][key]:13{fmt}}" for k in names))
    for label, key in (("wall", "busiest_wall"), ("CPU", "busiest_cpu")):
        print(
            f"{'  busiest process, its bags (s ' + label + ')':38s}"
            + "".join(f"{cols[k][key]:13.2f}" for k in names)
        )
    s_cpu = cols["serial"]["cpu"]
    w1, w2, p2 = (cols[k]["cpu"] for k in ("1 worker", "2 workers", "2 processes"))
    print(
        f"CPU per bag in a Dask worker vs serial: {w1:.3f} s vs {s_cpu:.3f} s "
        f"({w1 / s_cpu:.2f}x) on 1 worker, {w2:.3f} s ({w2 / s_cpu:.2f}x) on 2; in 2 plain "
        f"processes {p2:.3f} s ({p2 / s_cpu:.2f}x)"
    )
    print(
        "2 workers vs serial from the tasks' CPU (serial CPU / the busiest worker's CPU: the "
        f"ratio if each process had a core to itself, Dask's gaps left out): "
        f"{cols['serial']['total_cpu'] / cols['2 workers']['busiest_cpu']:.2f}x; 2 plain "
        f"processes {cols['serial']['total_cpu'] / cols['2 processes']['busiest_cpu']:.2f}x"
    )
    print(
        "driver process (client, scheduler, nannies) while running: "
        f"{1e3 * rows[1]['driver_cpu'] / n:.0f} ms CPU per bag (1 worker), "
        f"{1e3 * rows[2]['driver_cpu'] / n:.0f} ms (2)"
        + (f", {1e3 * rows[0]['driver_cpu'] / n:.0f} ms (2, before)" if 0 in rows else "")
    )
    overhead = (rows[1]["running"] - serial) / n
    pair = (rows[1], rows[2])
    starts = ", ".join(f"{r['total'] - r['running'] - r['shutdown']:.1f} s" for r in pair)
    stops = ", ".join(f"{r['shutdown']:.1f} s" for r in pair)
    print(
        f"overhead of Dask per bag (1 worker - serial, wall): {1e3 * overhead:+.0f} ms; "
        f"cluster start-up {starts}, shutdown {stops} (1, 2 workers)"
    )
    per_core = bag_time / n / w1  # bag seconds per CPU second of one worker
    print(
        f"mill-day (20 saws x 24 h = {MILL_DAY_H:g} h of bags, from the workers' CPU time): "
        f"{MILL_DAY_H / per_core:.1f} h on one worker core, {MILL_DAY_H / per_core / 8:.2f} h "
        "on 8 (if it scales)"
    )
    print(f"2 workers vs 1 worker: {rows[1]['running'] / rows[2]['running']:.2f}x while running")
    speedup = serial / rows[2]["running"]
    print(
        f"RESULT: 2 workers vs serial: {speedup:.2f}x from the cluster up to the last result "
        f"({serial / (rows[2]['running'] + rows[2]['shutdown']):.2f}x with the shutdown, "
        f"{serial / rows[2]['total']:.2f}x with start-up and shutdown); goal >= {GOAL}x: "
        f"{'met' if speedup >= GOAL else 'NOT met'}"
    )
    return speedup


if __name__ == "__main__":
    sys.exit(main())
