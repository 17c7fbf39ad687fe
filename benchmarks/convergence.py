"""Convergence of frequencies, critical speeds and zone edges with N and S (a report)."""

from __future__ import annotations

import dataclasses
import time

from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.diskfile import load_disk


def main() -> None:
    base = load_disk()
    print("default disk: first critical speeds and zone edges vs discretisation")
    print(
        f"{'N':>3} {'S':>3} {'f(2,0) Hz':>10} {'crit1':>8} {'crit2':>8} "
        f"{'zone1 start':>12} {'zone1 end':>10} {'zone2 start':>12} {'time s':>7}"
    )
    for N, S in ((6, 3), (7, 3), (8, 3), (9, 3), (10, 3), (8, 1), (8, 2), (8, 4)):
        disc = dataclasses.replace(base.discretisation, nodal_diameters=N, nodal_circles=S)
        model = dataclasses.replace(base, discretisation=disc)
        t0 = time.perf_counter()
        fmap = compute_map(model)
        dt = time.perf_counter() - t0
        z = [zz for zz in fmap.zones if not zz.open_end]
        crit = fmap.critical_speeds
        print(
            f"{N:3d} {S:3d} {fmap.natural_frequencies_hz['2,0']:10.4f} "
            f"{crit[0].rpm:8.1f} {crit[1].rpm:8.1f} {z[0].start_rpm:12.1f} "
            f"{z[0].end_rpm:10.1f} {z[1].start_rpm:12.1f} {dt:7.2f}"
        )


if __name__ == "__main__":
    main()
