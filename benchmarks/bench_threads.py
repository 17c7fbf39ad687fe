"""The CLI from a plain shell next to the Makefile's environment, and 1 BLAS thread vs all.

Runs ``disk-flutter map``, ``sim --out`` and ``replay --json`` as a user would, as
subprocesses, in three environments, interleaved (round-robin, best of ``--repeat``):

- ``plain``: no OPENBLAS/OMP/MKL thread variables at all (a user's shell, a ROS launch);
- ``make``: what the Makefile exports (OPENBLAS_NUM_THREADS=1, OMP_NUM_THREADS=1);
- ``cores``: the package told to use every core (DISK_FLUTTER_BLAS_THREADS = os.cpu_count()).

Prints wall and CPU seconds of each, the ratio plain / make (goal <= 1.2 x: the package limits
its own threads, so a plain shell is as fast as make) and cores / one thread, which is the
measurement behind the package's default of one thread (``disk_flutter_ros.threads``).

    .venv/bin/python benchmarks/bench_threads.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CLI = str(Path(sys.executable).with_name("disk-flutter"))
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "GOTO_NUM_THREADS")
GOAL_PLAIN_OVER_MAKE = 1.2


def environments(log_dir: str) -> dict[str, dict[str, str]]:
    base = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    base.pop("DISK_FLUTTER_BLAS_THREADS", None)
    base.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_LOG_DIR=log_dir)
    return {
        "plain": dict(base),
        "make": dict(base, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1"),
        "cores": dict(base, DISK_FLUTTER_BLAS_THREADS=str(os.cpu_count() or 1)),
    }


def timed(args: list[str], env: dict[str, str]) -> tuple[float, float]:
    """(wall s, CPU s of the child) of one CLI run; raises if it fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([CLI, *args], env=env, cwd=REPO, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed ({proc.returncode}): {proc.stderr[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    opts = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_threads_") as tmp:
        bag = str(Path(tmp) / "sim.mcap")
        jobs = {
            "map": ["map", "--quiet", "--json"],
            "sim --out": [
                "sim",
                "--scenario",
                "runup-through-zone",
                "--probes",
                "2",
                "--sample-rate-hz",
                "10000",
                "--seed",
                "1",
                "--out",
                bag,
                "--force",
            ],
            "replay": ["replay", str(REPO / "bags" / "steady-stable.mcap"), "--json"],
        }
        envs = environments(str(Path(tmp) / "roslog"))
        best: dict[tuple[str, str], tuple[float, float]] = {}
        for _ in range(opts.repeat):
            for job, args in jobs.items():
                for name, env in envs.items():
                    wall, cpu = timed(args, env)
                    old = best.get((job, name))
                    best[(job, name)] = (
                        (wall, cpu) if old is None else (min(old[0], wall), min(old[1], cpu))
                    )
    cores = os.cpu_count() or 1
    print(f"CLI from a plain shell vs the Makefile environment (best of {opts.repeat}, wall / CPU)")
    print(f"  {'job':10s} {'plain':>16s} {'make':>16s} {f'{cores} threads':>16s}  plain/make")
    worst = 0.0
    for job in jobs:
        cells = [best[(job, name)] for name in envs]
        ratio = cells[0][0] / cells[1][0]
        worst = max(worst, ratio)
        text = "  ".join(f"{w:6.2f} s/{c:6.2f} s" for w, c in cells)
        print(
            f"  {job:10s} {text}  {ratio:5.2f} x  ({f'{cells[2][0] / cells[1][0]:.2f}'} x"
            f" wall with {cores} threads)"
        )
    met = "met" if worst <= GOAL_PLAIN_OVER_MAKE else "NOT met"
    print(
        f"  goal: plain shell within {GOAL_PLAIN_OVER_MAKE} x of make on every job: {met}"
        f" (worst {worst:.2f} x)"
    )


if __name__ == "__main__":
    main()
