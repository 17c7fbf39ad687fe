"""Convergence of critical speeds and zone edges with N and S, and what each costs.

For the default disk (and the default disk with -20 MPa at the rim, where the free-plate
basis converges slowly in S): the map at several discretisations, its own convergence
estimate (one richer basis checked at the critical speeds and zone edges, as every map
reports it), the true error against a much richer reference basis, and the CPU time.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.critical import critical_speeds
from disk_flutter_ros.solver.diskfile import load_disk
from disk_flutter_ros.solver.eigen import rad_s_from_rpm
from disk_flutter_ros.solver.model import Discretisation, EdgeLoads
from disk_flutter_ros.solver.system import assemble


def with_disc(model, n, s):
    return dataclasses.replace(model, discretisation=Discretisation(n, s, max(18, s + 4)))


def crit(model, top_rpm):
    return np.array([c.rpm for c in critical_speeds(assemble(model), rad_s_from_rpm(top_rpm))])


def table(name, base, cases, ref_ns):
    top = base.speed.max_speed_rpm
    ref = crit(with_disc(base, *ref_ns), top)
    print(f"{name}: reference N = {ref_ns[0]}, S = {ref_ns[1]} (critical speeds by the pencil)")
    print(
        f"{'N':>3} {'S':>3} {'crit1 rpm':>10} {'crit2 rpm':>10} {'true crit err %':>16} "
        f"{'map est. crit %':>16} {'map est. edge %':>16} {'zones':>6} {'cpu s':>7}"
    )
    for n, s in cases:
        model = with_disc(base, n, s)
        t0 = time.process_time()
        fmap = compute_map(model)
        cpu = time.process_time() - t0
        c = np.array([x.rpm for x in fmap.critical_speeds])
        k = min(c.size, ref.size)
        true = float(np.max(np.abs(c[:k] - ref[:k]) / ref[:k])) if k else float("nan")
        conv = fmap.convergence
        assert conv is not None
        print(
            f"{n:3d} {s:3d} {c[0] if c.size else float('nan'):10.2f} "
            f"{c[1] if c.size > 1 else float('nan'):10.2f} {100 * true:16.3f} "
            f"{100 * conv.critical_speed_error:16.3f} {100 * conv.zone_edge_error:16.3f} "
            f"{len(fmap.zones):6d} {cpu:7.2f}"
        )
    print()


def main() -> None:
    base = load_disk()
    table(
        "default disk, 0-3000 rpm",
        base,
        [(8, 3), (10, 3), (12, 3), (8, 5), (12, 4)],
        (16, 7),
    )
    loaded = dataclasses.replace(base, edge_loads=EdgeLoads(0.0, -5e6))
    table("default disk, -5 MPa at the rim", loaded, [(8, 2), (8, 3), (8, 5), (12, 6)], (16, 9))


if __name__ == "__main__":
    main()
