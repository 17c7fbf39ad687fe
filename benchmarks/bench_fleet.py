"""Fleet throughput: the same bags serial (one process, no Dask) vs ``disk-flutter fleet``'s
driver on a LocalCluster of 1 and of 2 worker processes.

The fleet: ``--saws`` x ``--shifts`` bags (default 4 x 2 = 8) of ``--duration-s`` (default
60 s) each, the default disk held at its steady-stable speed, two probes at 10 kHz
(``disk_flutter_ros.fleet.demo.simulate_fleet``, no drift, no damage), generated once and
cached in the temporary directory; one precomputed map for all (``--map``), so the runs time
the bags, not the map.

Timed (wall clock): serial = ``task.analyse_bag`` on each bag in this process; 1 and 2
workers = ``driver.run_fleet`` into a fresh output folder, both in total (cluster start-up
included) and from the moment the cluster is up (the part that scales). Printed: bag time
analysed per wall second, the speed-up of 2 workers over serial (goal >= 1.8x for these
CPU-bound bags: met / NOT met), the overhead per bag of going through Dask (1 worker minus
serial, per bag), and the projected time of a mill-day (20 saws x 24 h of bags) per worker
core.

The machine's cores may be shared with other work: the figures are what this run measured;
the CPU time (this process for serial, inside the tasks for the workers) shows how much
of a core each got. The mill-day projection uses the workers' CPU time per bag.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_fleet.py [--duration-s 60]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from disk_flutter_ros.fleet.demo import simulate_fleet  # noqa: E402
from disk_flutter_ros.fleet.driver import run_fleet  # noqa: E402
from disk_flutter_ros.fleet.task import analyse_bag  # noqa: E402
from disk_flutter_ros.solver.analysis import compute_map  # noqa: E402
from disk_flutter_ros.solver.diskfile import load_disk  # noqa: E402
from disk_flutter_ros.threads import limit_process  # noqa: E402

CACHE_VERSION = 2  # 2: map files carry content_sha256 (issue 18)
GOAL = 1.8
MILL_DAY_H = 20 * 24.0


def fleet_bags(saws: int, shifts: int, duration_s: float) -> tuple[list[Path], Path]:
    key = json.dumps(
        {"v": CACHE_VERSION, "disk": load_disk().to_dict(), "n": [saws, shifts, duration_s]},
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


def timed_fleet(bags: list[Path], map_file: Path, workers: int) -> tuple[float, float, list[dict]]:
    """(total wall s, wall s once the cluster is up, per-bag results) of a fresh run."""
    out = Path(tempfile.mkdtemp(prefix="bench_fleet_out_"))
    up: list[float] = []
    try:
        t0 = time.perf_counter()
        run = run_fleet(
            [str(b) for b in bags],
            out,
            workers=workers,
            map_file=str(map_file),
            on_cluster=lambda *_: up.append(time.perf_counter()),
        )
        t1 = time.perf_counter()
    finally:
        shutil.rmtree(out, ignore_errors=True)
    assert not any(r["errors"] for r in run.results), [r["errors"] for r in run.results]
    return t1 - t0, t1 - up[0], run.results


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--saws", type=int, default=4)
    ap.add_argument("--shifts", type=int, default=2)
    ap.add_argument("--duration-s", type=float, default=60.0)
    args = ap.parse_args()
    limit_process()
    bags, map_file = fleet_bags(args.saws, args.shifts, args.duration_s)
    n = len(bags)
    bag_time = n * args.duration_s
    print(
        f"fleet: {n} bags x {args.duration_s:g} s = {bag_time:g} s of bag time; "
        f"{os.cpu_count()} CPUs"
    )
    analyse_bag(str(bags[0]), str(map_file))  # warm-up: imports, map load
    t0, c0 = time.perf_counter(), time.process_time()
    for b in bags:
        analyse_bag(str(b), str(map_file))
    serial = time.perf_counter() - t0
    serial_cpu = time.process_time() - c0
    print(f"serial (this process, no Dask): {serial:7.2f} s  ({bag_time / serial:6.1f}x real time)")
    print(f"  CPU {serial_cpu:.2f} s: {serial_cpu / serial:.2f} of a core was ours (shared)")
    rows = {}
    for workers in (1, 2):
        total, running, results = timed_fleet(bags, map_file, workers)
        assert len(results) == n
        rows[workers] = (total, running)
        task_wall = sum(r["analysis_wall_s"] for r in results)
        task_cpu = sum(r["analysis_cpu_s"] for r in results)
        rows[workers] += (task_wall, task_cpu)
        print(
            f"fleet, {workers} worker{'s' if workers > 1 else ' '}: {total:7.2f} s total, "
            f"{running:7.2f} s once the cluster is up ({bag_time / running:6.1f}x real time)"
        )
        print(
            f"  in the tasks: {task_wall:.2f} s wall, {task_cpu:.2f} s CPU; outside them "
            f"{1e3 * (running * workers - task_wall) / n:.0f} ms per bag per worker slot"
        )
    speedup = serial / rows[2][1]
    speedup_total = serial / rows[2][0]
    print(
        f"2 workers vs serial: {speedup:.2f}x once up, {speedup_total:.2f}x with the start-up "
        f"(goal >= {GOAL}x once up: {'met' if speedup >= GOAL else 'NOT met'})"
    )
    print(f"2 workers vs 1 worker: {rows[1][1] / rows[2][1]:.2f}x once up")
    overhead = (rows[1][1] - serial) / n
    print(
        f"CPU per bag: serial {serial_cpu / n:.2f} s, in a worker {rows[1][3] / n:.2f} s "
        f"(1 worker), {rows[2][3] / n:.2f} s (2 workers); the wall figures depend on the CPU "
        "the machine's other work leaves"
    )
    print(
        f"overhead of Dask per bag (1 worker - serial): {1e3 * overhead:+.0f} ms; "
        f"cluster start-up {rows[1][0] - rows[1][1]:.1f} s (1 worker), "
        f"{rows[2][0] - rows[2][1]:.1f} s (2 workers)"
    )
    per_core = bag_time / rows[1][3]  # bag seconds per CPU second of one worker
    print(
        f"mill-day (20 saws x 24 h = {MILL_DAY_H:g} h of bags, from the workers' CPU time): "
        f"{MILL_DAY_H / per_core:.1f} h on one worker core, {MILL_DAY_H / per_core / 8:.2f} h "
        "on 8 (if it scales)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
