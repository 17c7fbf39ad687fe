"""Convergence of critical speeds and zone edges with N and S, and what each costs.

For the default disk (and the default disk with -5 MPa at the rim, where the free-plate
basis converges slowly in S): the map at several discretisations, with and without the
guide pads' static correction (``discretisation.guide_static_correction``), its own
convergence estimate (one richer basis checked at the critical speeds and zone edges, as
every map reports it), the true error against a much richer reference basis, and the CPU
time. True errors: critical speeds from the reference's own pencil; zone edges (every
closed edge of the map) bisected to 0.01 rpm on the reference's eigenvalues near the
edge's frequency.

    .venv/bin/python benchmarks/convergence.py [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np
import scipy.linalg

from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.critical import critical_speeds
from disk_flutter_ros.solver.diskfile import load_disk
from disk_flutter_ros.solver.eigen import rad_s_from_rpm
from disk_flutter_ros.solver.model import Discretisation, EdgeLoads
from disk_flutter_ros.solver.system import assemble


def with_disc(model, n, s, corrected=True):
    disc = Discretisation(n, s, max(18, s + 4), guide_static_correction=corrected)
    return dataclasses.replace(model, discretisation=disc)


def crit(system, top_rpm):
    return np.array([c.rpm for c in critical_speeds(system, rad_s_from_rpm(top_rpm))])


def growth(system, rpm, f_hz, kind):
    lam = scipy.linalg.eigvals(system.state_matrix(rad_s_from_rpm(rpm)), check_finite=False)
    if kind == "divergence":
        sel = np.abs(lam.imag) <= 1e-3
    else:
        sel = (lam.imag > 1.0) & (np.abs(lam.imag / (2 * np.pi) - f_hz) <= max(3.0, 0.25 * f_hz))
    return float(np.max(lam.real[sel], initial=-np.inf))


def reference_edge(system, edge, f_hz, kind, unstable_above):
    """The reference's edge near ``edge`` (rpm), or NaN if none within 3 %."""
    for frac in (0.002, 0.006, 0.015, 0.03):
        lo, hi = edge * (1 - frac), edge * (1 + frac)
        u_lo = growth(system, lo, f_hz, kind) > 1e-6
        u_hi = growth(system, hi, f_hz, kind) > 1e-6
        if u_lo != u_hi and u_hi == unstable_above:
            while hi - lo > 0.01:
                mid = 0.5 * (lo + hi)
                if (growth(system, mid, f_hz, kind) > 1e-6) == u_lo:
                    lo = mid
                else:
                    hi = mid
            return 0.5 * (lo + hi)
    return math.nan


def edge_errors(fmap, ref_system):
    errs = []
    for z in fmap.zones:
        for edge, f, closed, above in (
            (z.start_rpm, z.start_frequency_hz, not z.open_start, True),
            (z.end_rpm, z.end_frequency_hz, not z.open_end, False),
        ):
            if closed:
                r = reference_edge(ref_system, edge, f, z.kind, above)
                errs.append(abs(r - edge) / r if r == r else math.nan)
    return errs


def pct(x):
    return "     -" if not math.isfinite(x) else f"{100 * x:6.3f}"


def table(name, base, cases, ref_ns, edges=True):
    top = base.speed.max_speed_rpm
    ref_model = with_disc(base, *ref_ns)
    ref_system = assemble(ref_model)
    ref = crit(ref_system, top)
    corr = "with" if ref_model.discretisation.guide_static_correction else "without"
    print(f"{name}: reference N = {ref_ns[0]}, S = {ref_ns[1]} {corr} the static correction")
    print(
        f"{'N':>3} {'S':>3} {'corr':>5} {'crit1 rpm':>10} {'true crit %':>11} "
        f"{'true edge %':>11} {'est. crit %':>11} {'est. edge %':>11} {'zones':>6} "
        f"{'solves':>11} {'cpu s':>6}"
    )
    for n, s, corrected in cases:
        model = with_disc(base, n, s, corrected)
        t0 = time.process_time()
        fmap = compute_map(model)
        cpu = time.process_time() - t0
        c = np.array([x.rpm for x in fmap.critical_speeds])
        k = min(c.size, ref.size)
        true = float(np.max(np.abs(c[:k] - ref[:k]) / ref[:k])) if k else float("nan")
        errs = edge_errors(fmap, ref_system) if edges else []
        true_edge = max((e for e in errs if e == e), default=float("nan"))
        missing = sum(1 for e in errs if e != e)
        conv = fmap.convergence
        assert conv is not None
        solves = f"{fmap.eigen_solves}+{fmap.local_eigen_solves}"
        print(
            f"{n:3d} {s:3d} {'yes' if corrected else 'no':>5} "
            f"{c[0] if c.size else float('nan'):10.2f} {pct(true):>11} {pct(true_edge):>11} "
            f"{pct(conv.critical_speed_error):>11} {pct(conv.zone_edge_error):>11} "
            f"{len(fmap.zones):6d} {solves:>11} {cpu:6.2f}"
            + (f"  ({missing} edge(s) not found on the reference)" if missing else "")
        )
    print()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer cases, no loaded disk")
    args = p.parse_args()
    base = load_disk()
    cases = [(8, 3, True), (8, 3, False), (6, 2, True), (10, 3, True), (12, 3, False)]
    if not args.quick:
        cases += [(12, 4, True), (16, 3, False)]
    print("(solves: dense + partial eigen-solves; edges bisected on the reference)\n")
    table("default disk, 0-3000 rpm", base, cases, (14, 5))
    table(
        "default disk, plain plate modes as the reference",
        base,
        [(8, 3, True), (8, 3, False)],
        (20, 3, False),
        edges=not args.quick,
    )
    if not args.quick:
        loaded = dataclasses.replace(base, edge_loads=EdgeLoads(0.0, -5e6))
        table(
            "default disk, -5 MPa at the rim",
            loaded,
            [(8, 2, True), (8, 3, True), (8, 5, True), (12, 6, True)],
            (16, 9),
            edges=False,
        )


if __name__ == "__main__":
    main()
