"""Benchmark: the flutter map of the default disk vs a plain dense 1 rpm eigen sweep.

Range: 0 to 1.2 x the default disk's highest zone edge or critical speed. The map uses
the default disk's discretisation (N = 8, S = 3 and the guide pads' static correction: 72
coordinates) and locates zone edges to 0.1 rpm; the dense sweep calls
scipy.linalg.eigvals on the same state matrix at every rpm. Both run here, one after the
other, on one core (OPENBLAS_NUM_THREADS=1 is set by `make bench`). Goals (issue 14): the
map < 1 s and >= 20 x the dense sweep. ``benchmarks/bench_map_compare.py`` times the map
of this tree next to another tree's (before / after).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg

from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.diskfile import load_disk
from disk_flutter_ros.solver.eigen import rad_s_from_rpm, zero_mode_tolerance
from disk_flutter_ros.solver.system import assemble


def dense_sweep(system, top_rpm: float, tol: float = 1e-6) -> tuple[np.ndarray, float]:
    """Edges (rpm) of the unstable set on a 1 rpm grid, and the time taken."""
    zero = zero_mode_tolerance(system)
    rpm = np.arange(0.0, top_rpm + 0.5, 1.0)
    t0 = time.perf_counter()
    unstable = np.empty(rpm.size, dtype=bool)
    for i, x in enumerate(rpm):
        lam = scipy.linalg.eigvals(
            system.state_matrix(rad_s_from_rpm(x)), overwrite_a=True, check_finite=False
        )
        unstable[i] = np.any((lam.real > tol) & (np.abs(lam) > zero))
    seconds = time.perf_counter() - t0
    change = np.flatnonzero(np.diff(unstable.astype(int)))
    return rpm[change + 1], seconds


def main() -> None:
    model = load_disk()
    probe = compute_map(model)
    top = max([z.end_rpm for z in probe.zones] + [c.rpm for c in probe.critical_speeds])
    top_rpm = 1.2 * top
    times = []
    fmap = None
    for _ in range(3):
        t0 = time.perf_counter()
        fmap = compute_map(model, max_rpm=top_rpm)
        times.append(time.perf_counter() - t0)
    assert fmap is not None
    t_map = min(times)
    edges_dense, t_dense = dense_sweep(assemble(model), top_rpm)
    edges_map = np.array(
        sorted(
            [z.start_rpm for z in fmap.zones if not z.open_start]
            + [z.end_rpm for z in fmap.zones if not z.open_end]
        )
    )
    gaps = [float(np.min(np.abs(edges_map - e))) for e in edges_dense]
    d = model.discretisation
    corr = "with" if d.guide_static_correction else "without"
    print(
        f"flutter map benchmark: default disk, 0-{top_rpm:.0f} rpm, N={d.nodal_diameters}, "
        f"S={d.nodal_circles} {corr} the guides' static correction"
    )
    print(
        f"  map:         {t_map:8.3f} s  (best of 3; {fmap.eigen_solves} dense and "
        f"{fmap.local_eigen_solves} partial eigen solves, {len(fmap.zones)} zones, edges to "
        "0.1 rpm)"
    )
    print(f"  dense sweep: {t_dense:8.3f} s  ({int(top_rpm) + 1} scipy.linalg.eigvals at 1 rpm)")
    ratio = t_dense / t_map
    met = "met" if t_map < 1.0 and ratio >= 20.0 else "NOT met"
    print(f"  ratio:       {ratio:8.1f} x faster  (goal >= 20 x and map < 1 s: {met})")
    conv = fmap.convergence
    if conv is not None:
        print(
            f"  convergence: critical speeds {100 * conv.critical_speed_error:.3f} %, zone edges "
            f"{100 * conv.zone_edge_error:.3f} % on N = {conv.nodal_diameters}, "
            f"S = {conv.nodal_circles} (warns above 0.1 %)"
        )
    print(
        f"  dense edges: {len(edges_dense)}; map edges: {len(edges_map)}; "
        f"max |dense edge - nearest map edge| = {max(gaps, default=0.0):.2f} rpm "
        f"(dense step 1 rpm)"
    )
    missing = [e for e, g in zip(edges_dense, gaps, strict=True) if g > 1.0]
    if missing:
        print(f"  dense edges without a map edge within 1 rpm: {missing}")


if __name__ == "__main__":
    main()
