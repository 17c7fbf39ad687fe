"""Exhaustive zone finding (issue 11), checked against an independent reference.

The reference (tests/reference_plates.ReferenceSpinningDisk) is a separate Galerkin model
of the spinning guided disk (Chebyshev Ritz radial modes, its own assembly, Lame stresses
with dead edge tractions); its unstable intervals come from a plain dense scan with every
change bisected. The project's map must report the same intervals, zone kind by zone
kind: each edge within max(3 rpm, 0.2 %) (the issue's tolerance).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.eigen import rad_s_from_rpm, zero_mode_tolerance
from disk_flutter_ros.solver.model import (
    Damping,
    Discretisation,
    DiskModel,
    EdgeLoads,
    Geometry,
    Guide,
    Material,
    SpeedRange,
)
from disk_flutter_ros.solver.system import assemble

from reference_plates import ReferenceSpinningDisk, reference_unstable_intervals


def disk(a, b, h, guides, N, S, rpm, E=2.0e11, rho=7850.0, zeta=0.0, inner=0.0, outer=0.0):
    return DiskModel(
        geometry=Geometry(a, b, h),
        material=Material(E, 0.3, rho),
        speed=SpeedRange(rpm),
        guides=tuple(guides),
        edge_loads=EdgeLoads(inner, outer),
        damping=Damping(zeta),
        discretisation=Discretisation(N, S, 18),
    )


def reference(model: DiskModel) -> ReferenceSpinningDisk:
    g, m, d = model.geometry, model.material, model.discretisation
    return ReferenceSpinningDisk(
        g.inner_radius_m,
        g.outer_radius_m,
        g.thickness_m,
        m.youngs_modulus_pa,
        m.poisson_ratio,
        m.density_kg_m3,
        [(q.radius_m, q.angle_deg, q.stiffness_n_m, q.damping_n_s_m) for q in model.guides],
        d.nodal_diameters,
        d.nodal_circles,
        model.damping.modal_damping_ratio,
        model.edge_loads.inner_traction_pa,
        model.edge_loads.outer_traction_pa,
        # The correction is a ring load's static deflection per n: resolved like the
        # project's (30 radial polynomials; 20 leave 4e-4 of the eigenvalues).
        terms=30 if d.guide_static_correction else 20,
        static_correction=d.guide_static_correction,
    )


def union(zones, kind, lo, hi, gap=0.1):
    """Merged [start, end] intervals of the map's zones of ``kind`` clipped to [lo, hi].

    Zones less than ``gap`` (the edge tolerance) apart are merged: the reference's 1 rpm
    scan cannot see a stable gap that narrow (the near-spline disk has one of 0.06 rpm at
    2732.75 rpm, where one mode pair hands over to another).
    """
    ivs = sorted((max(z.start_rpm, lo), min(z.end_rpm, hi)) for z in zones if z.kind == kind)
    out: list[list[float]] = []
    for s, e in ivs:
        if e < lo or s > hi:
            continue
        if out and s <= out[-1][1] + gap:
            out[-1][1] = max(out[-1][1], e)
        else:
            out.append([s, e])
    return [tuple(x) for x in out]


def tolerance(x):
    return max(3.0, 0.002 * x)


def assert_same_intervals(fmap, ref, lo, hi):
    for kind in ("flutter", "divergence"):
        got = union(fmap.zones, kind, lo, hi)
        want = ref[kind]
        assert len(got) == len(want), (kind, got, want)
        for (s0, e0), (s1, e1) in zip(got, want, strict=True):
            assert abs(s0 - s1) <= tolerance(s1), (kind, got, want)
            assert abs(e0 - e1) <= tolerance(e1), (kind, got, want)


# The large thin saw (two guides 8 deg apart at the rim, undamped), on a basis
# small enough for a unit test: divergence next to flutter with stable gaps between.
LARGE_THIN = disk(
    0.08, 0.4, 0.0015, [Guide(0.385, -4.0, 8e5), Guide(0.385, 4.0, 8e5)], 5, 1, 1100.0,
    E=2.1e11, rho=7800.0,
)  # fmt: skip
# A guide 6 mm from the spline and two at the rim: narrow zones (3 rpm) among wide ones.
NEAR_SPLINE = disk(
    0.075, 0.28, 0.0017,
    [Guide(0.081, 0.0, 5e5), Guide(0.265, -10.0, 5e5), Guide(0.265, 10.0, 5e5)],
    6, 1, 3000.0,
)  # fmt: skip
# The small thick disk: zones at 9000-16000 rpm, edges far from any grid point.
SMALL_THICK = disk(
    0.03, 0.15, 0.003, [Guide(0.14, -10.0, 1e6), Guide(0.14, 10.0, 1e6), Guide(0.10, 0.0, 1e6)],
    4, 1, 14500.0,
)  # fmt: skip


@pytest.mark.parametrize(
    ("model", "lo", "step"),
    [(LARGE_THIN, 0.0, 1.0), (NEAR_SPLINE, 1500.0, 0.5), (SMALL_THICK, 12000.0, 1.0)],
    ids=["large-thin-saw", "guide-near-spline", "small-thick-disk"],
)
def test_zones_match_the_independent_reference(model, lo, step):
    hi = model.speed.max_speed_rpm
    ref = reference_unstable_intervals(reference(model), lo, hi, step_rpm=step)
    fmap = compute_map(model)
    assert_same_intervals(fmap, ref, lo, hi)
    # Flutter is the meeting of two waves of opposite Krein sign: one of the pair is a
    # reflected (negative-energy) wave, unless it is a guided n = 0 motion (ST: no
    # travelling direction to name); never two reflected or two positive waves.
    for z in fmap.flutter_zones:
        rw = sum(m.startswith("RW") for m in z.modes)
        st_ = sum(m.startswith("ST") for m in z.modes)
        assert len(z.modes) == 2 and (rw == 1 or (rw == 0 and st_ >= 1)), z
    for z in fmap.divergence_zones:
        assert z.frequency_hz == 0.0


def test_large_thin_saw_splits_flutter_from_divergence_at_the_stable_gaps():
    fmap = compute_map(LARGE_THIN)
    kinds = [
        (z.kind, round(z.start_rpm), round(z.end_rpm)) for z in fmap.zones if z.start_rpm < 1050
    ]
    # Independent reference (dense scan of the Chebyshev model, with its own static
    # correction of the two guides): divergence 608.5-684.1, flutter 749.3-813.6,
    # divergence 828.5-901.7, flutter 904.5-1013.2, divergence from 1024.25 (the kinds
    # alternate, with stable gaps 813.6-828.5, 901.7-904.5 and 1013.2-1024.25 between).
    assert [k[0] for k in kinds] == [
        "divergence", "flutter", "divergence", "flutter", "divergence"
    ]  # fmt: skip
    d = fmap.to_dict()
    assert all(z["kind"] == "flutter" for z in d["flutter_zones"])
    assert all(z["kind"] == "divergence" for z in d["divergence_zones"])
    for speed in (820.0, 903.0, 1018.0):
        assert fmap.zone_at(speed) is None, speed


def test_rim_compression_beyond_buckling_is_covered_with_the_right_kinds():
    """-20 MPa at the rim buckles the default-size disk at rest: real unstable eigenvalues
    from 0 rpm, complex ones turning up as soon as it spins. Every speed the reference
    finds unstable must lie in a map zone of the same kind (a budget-limited search may
    only be conservative, and then says so)."""
    guides = [Guide(r, ang, 5e5, 20.0) for ang in (-10.0, 10.0) for r in (0.265, 0.2)]
    model = disk(0.075, 0.28, 0.0017, guides, 4, 1, 7000.0, zeta=0.01, outer=-20e6)
    ref_disk = reference(model)
    fmap = compute_map(model)
    for x in np.arange(0.0, 7000.0, 25.0):
        flutter, divergence = ref_disk.unstable(float(x))
        kinds = {z.kind for z in fmap.zones if z.contains(float(x))}
        assert not flutter or "flutter" in kinds, x
        assert not divergence or "divergence" in kinds, x
    # Where the reference's divergence ends (with the guides' static correction it runs
    # past 7000 rpm; the plain N = 4, S = 1 basis ended it at 6422.76 rpm).
    end = reference_unstable_intervals(ref_disk, 6000.0, 7000.0)["divergence"][-1][1]
    div = union(fmap.zones, "divergence", 0.0, 7000.0)
    assert div[0][0] == 0.0 and abs(div[-1][1] - end) <= tolerance(end)
    if any(abs(s - e) > 0 for s, e in div[1:]):
        pytest.fail(f"a stable gap inside the buckled range: {div}")
    assert any("solve budget" in w for w in fmap.warnings) or len(div) == 1


# -- property test: the solver's own eigenvalues, dense, vs the map --------------------


def unstable_kinds(system, rpm, tol=1e-6):
    zero = zero_mode_tolerance(system)
    lam = scipy.linalg.eigvals(system.state_matrix(rad_s_from_rpm(rpm)), check_finite=False)
    lam = lam[(lam.imag >= -zero) & (np.abs(lam) > zero) & (lam.real > tol)]
    cplx = lam.imag > zero
    return bool(np.any(cplx)), bool(np.any(~cplx))


guide_st = st.tuples(
    st.floats(0.09, 0.275),
    st.floats(-60.0, 60.0),
    st.floats(5e4, 1e6),
    st.sampled_from([0.0, 20.0]),
)


@settings(
    max_examples=4,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    guides=st.lists(guide_st, min_size=2, max_size=4),
    zeta=st.sampled_from([0.0, 0.01]),
)
def test_every_unstable_point_of_a_dense_scan_is_in_a_reported_zone(guides, zeta):
    model = disk(0.075, 0.28, 0.0017, [Guide(*g) for g in guides], 3, 1, 3000.0, zeta=zeta)
    fmap = compute_map(model)
    system = assemble(model)
    slack = 0.1  # edges are bracketed to 0.1 rpm
    for x in np.arange(0.0, 3000.0 + 1e-9, 2.0):
        flutter, divergence = unstable_kinds(system, float(x))
        for kind, bad in (("flutter", flutter), ("divergence", divergence)):
            inside = [z for z in fmap.zones if z.kind == kind and z.contains(float(x))]
            near = [
                z
                for z in fmap.zones
                if z.kind == kind and z.start_rpm - slack <= x <= z.end_rpm + slack
            ]
            if bad:
                assert near, (kind, x, fmap.zones)
            elif inside:
                # Inside a zone but stable here: only within the bracket of an edge.
                assert any(
                    min(abs(x - z.start_rpm), abs(x - z.end_rpm)) <= slack for z in inside
                ), (kind, x, inside)
    for z in fmap.zones:
        flutter, divergence = unstable_kinds(system, z.peak_rpm)
        assert flutter if z.kind == "flutter" else divergence, z


def test_a_divergence_residue_between_damped_critical_speeds_is_in_a_zone():
    """Found by the property test above (a Hypothesis example): damping moved the two
    roots of det K between the critical speeds 1410 and 1460 rpm to 1433-1437 rpm, where
    a real eigenvalue of at most 5e-3 1/s is left. The map used to step over it (grid,
    root scan about the critical speeds). Reference: dense eigenvalues every 0.25 rpm."""
    guides = [
        (0.1538012476622077, -1.0, 217424.97448751944, 0.0),
        (0.20447187117181465, 15.066397455150351, 161742.21876819426, 0.0),
        (0.1, -47.52976091208936, 872231.0, 0.0),
        (0.109375, -1.0, 672493.0, 0.0),
    ]
    model = disk(0.075, 0.28, 0.0017, [Guide(*g) for g in guides], 3, 1, 3000.0, zeta=0.01)
    system = assemble(model)
    xs = np.arange(1400.0, 1470.0, 0.25)
    bad = [float(x) for x in xs if unstable_kinds(system, float(x))[1]]
    assert bad and max(bad) - min(bad) < 10.0, bad  # the residue exists, and is narrow
    zones = [z for z in compute_map(model).zones if z.kind == "divergence"]
    slack = 0.1
    for x in bad:
        assert any(z.start_rpm - slack <= x <= z.end_rpm + slack for z in zones), (x, zones)
    for z in zones:
        if z.start_rpm < 1470.0 and z.end_rpm > 1400.0:
            assert min(bad) - 0.25 - slack <= z.start_rpm and z.end_rpm <= max(bad) + 0.25 + slack


# -- loaded rigid-body modes -------------------------------------------------------------


def tilt_omega2(model):
    """Independent: the rigid tilt w = r cos(theta) under dead edge tractions,
    omega^2 = 4 A / (rho (a^2 + b^2)), A = (sigma_b b^2 - sigma_a a^2) / (b^2 - a^2)."""
    g, e = model.geometry, model.edge_loads
    a, b = g.inner_radius_m, g.outer_radius_m
    A = (e.outer_traction_pa * b * b - e.inner_traction_pa * a * a) / (b * b - a * a)
    return 4.0 * A / (model.material.density_kg_m3 * (a * a + b * b))


@pytest.mark.parametrize(("inner", "outer"), [(0.0, -2e6), (2e6, 2e6), (1e6, 0.0)])
def test_edge_loads_give_the_tilt_its_exact_stiffness_and_it_is_not_free(inner, outer):
    from disk_flutter_ros.solver.critical import free_rigid_motions, loaded_rigid_motions

    model = disk(0.075, 0.28, 0.0017, [], 4, 2, 3000.0, inner=inner, outer=outer)
    system = assemble(model)
    loaded = dict(loaded_rigid_motions(system))
    assert loaded["tilt (cos)"] == pytest.approx(tilt_omega2(model), rel=1e-7)
    assert loaded["tilt (sin)"] == pytest.approx(tilt_omega2(model), rel=1e-7)
    # Only the translation (no gradient: edge loads do no work on it) stays free.
    free = free_rigid_motions(system)
    assert free.shape[1] == 1
    d = system.dofs
    assert np.allclose(np.abs(free[(d.n == 0) & (d.s == 0), 0]), 1.0)
    fmap = compute_map(model)
    assert any("edge loads" in w and "tilt" in w for w in fmap.warnings)


def test_loaded_tilt_critical_speeds_are_where_the_full_stiffness_changes_index():
    """Independent reference: the inertia (count of negative eigenvalues) of the full
    space-fixed stiffness K_eff(Omega) on a fine scan; it changes exactly at the critical
    speeds. Two guides leave the tilt free of guide stiffness, -2 MPa at the rim softens
    it: the old treatment (tilt excluded as 'rigid, zero stiffness') put a spurious
    critical speed at 982 rpm and missed three (688, 702, 998 rpm)."""
    from disk_flutter_ros.solver.critical import critical_speeds

    model = disk(
        0.08, 0.4, 0.0015, [Guide(0.385, -4.0, 8e5), Guide(0.385, 4.0, 8e5)], 8, 2, 1100.0,
        E=2.1e11, rho=7800.0, outer=-2e6,
    )  # fmt: skip
    system = assemble(model)
    crit = [c.rpm for c in critical_speeds(system, rad_s_from_rpm(1100.0))]
    xs = np.arange(0.0, 1100.0, 0.25)
    neg = [
        int(np.sum(np.linalg.eigvalsh(system.conservative_stiffness(rad_s_from_rpm(x))) < 0))
        for x in xs
    ]
    changes = [float(xs[i + 1]) for i in range(xs.size - 1) if neg[i] != neg[i + 1]]
    assert len(crit) == len(changes), (crit, changes)
    for c, x in zip(crit, changes, strict=True):
        assert x - 0.25 <= c <= x, (crit, changes)


def test_tension_at_both_edges_keeps_the_interlacing_bound_with_the_30_critical_speed():
    """+2 MPa at both edges stiffens the tilt (never critical): the unguided sequence
    counts only the free translation as critical-at-every-speed, so with four guides
    (m = 4) the bound is the 4th flexible unguided critical speed, the (3,0) one."""
    from disk_flutter_ros.solver.critical import critical_speeds, interlacing_check

    guides = [Guide(r, ang, 5e5) for ang in (-10.0, 10.0) for r in (0.265, 0.2)]
    model = disk(0.075, 0.28, 0.0017, guides, 8, 3, 3000.0, inner=2e6, outer=2e6)
    system = assemble(model)
    top = rad_s_from_rpm(3000.0)
    check = interlacing_check(system, top)
    unguided = critical_speeds(system, top, guided=False)
    assert check.constraints == 4 and check.holds
    assert [(c.n, c.s) for c in unguided[:4]] == [(2, 0), (2, 0), (3, 0), (3, 0)]
    assert check.bound_rpm == pytest.approx(unguided[3].rpm, rel=1e-12)
    assert check.first_critical_rpm <= check.bound_rpm


# -- robustness of the radial basis -------------------------------------------------------


def test_every_allowed_radial_basis_size_gives_finite_accurate_modes_or_a_clear_refusal():
    """radial_basis_size up to its allowed maximum (60) on the small thick disk: either the
    free-plate modes match the exact Bessel solution (tests/reference_plates) and every
    matrix is finite, or the basis is refused naming the setting (never NaN)."""
    from disk_flutter_ros.errors import ConfigError

    from reference_plates import annular_free_free_lambda2

    refused = []
    for size in range(7, 61, 3):
        model = DiskModel(
            geometry=Geometry(0.03, 0.15, 0.003),
            material=Material(2.0e11, 0.3, 7850.0),
            speed=SpeedRange(16000.0),
            guides=(Guide(0.14, -10.0, 1e6), Guide(0.14, 10.0, 1e6), Guide(0.10, 0.0, 1e6)),
            damping=Damping(0.01),
            discretisation=Discretisation(3, 3, size),
        )
        try:
            system = assemble(model)
        except ConfigError as exc:
            assert exc.field == "discretisation.radial_basis_size" and exc.value == size
            assert "ill-conditioned" in str(exc) or "smaller" in str(exc)
            refused.append(size)
            continue
        for mat in (system.state_matrix(1000.0), system.damping(), system.k_guides):
            assert np.all(np.isfinite(mat)), size
        if size >= 16:
            scale = model.geometry.outer_radius_m**2 * np.sqrt(
                model.mass_per_area / model.flexural_rigidity
            )
            for n in (0, 2, 3):
                exact = annular_free_free_lambda2(n, 0.2, 0.3, 2)
                got = np.sqrt(system.basis.modes[n].omega2) * scale
                got = got[got > 0][:2]
                np.testing.assert_allclose(got, exact, rtol=1e-6, err_msg=f"size {size}")
    assert refused and min(refused) > 30, refused  # the default (18) and its neighbours work


# -- convergence you can see ----------------------------------------------------------------


def test_the_map_reports_its_convergence_and_warns_above_a_tenth_of_a_percent(default_model):
    """Without the guides' static correction the default disk's guided critical speeds are
    0.27 % off a much richer basis (N = 16, S = 7): the map's own estimate (one richer
    basis) must be of the same order and above the 0.1 % warning level."""
    import dataclasses

    from disk_flutter_ros.solver.critical import critical_speeds

    plain = Discretisation(8, 3, 18, guide_static_correction=False)
    model = dataclasses.replace(default_model, discretisation=plain)
    fmap = compute_map(model)
    conv = fmap.convergence
    assert conv is not None
    richer = Discretisation(16, 7, 18, guide_static_correction=False)
    rich = assemble(dataclasses.replace(default_model, discretisation=richer))
    ref = np.array([c.rpm for c in critical_speeds(rich, rad_s_from_rpm(3100.0))])
    got = np.array([c.rpm for c in fmap.critical_speeds])
    true = float(np.max(np.abs(got - ref[: got.size]) / ref[: got.size]))
    assert true > 1e-3
    assert true / 3 <= conv.critical_speed_error <= true
    assert any("not converged: the critical speeds" in w for w in fmap.warnings)
    assert np.isfinite(conv.zone_edge_error) and conv.unchecked_edges == 0


def _edge(system, lo, hi, f_hz, tol_rpm=0.01, divergence=False):
    """A zone edge of ``system`` in [lo, hi] (rpm) by bisection of the growth rate of its
    eigenvalues within 3 Hz of ``f_hz`` (of its real eigenvalues with ``divergence``; dense
    solves)."""

    def unstable(x):
        lam = scipy.linalg.eigvals(system.state_matrix(rad_s_from_rpm(x)), check_finite=False)
        if divergence:
            sel = (np.abs(lam.imag) <= 1e-6 * np.abs(lam).max()) & (np.abs(lam) > 1e-3)
        else:
            sel = (lam.imag > 1.0) & (np.abs(lam.imag / (2 * np.pi) - f_hz) <= 3.0)
        return bool(np.any(lam.real[sel] > 1e-6))

    u_lo = unstable(lo)
    assert unstable(hi) != u_lo, (lo, hi)
    while hi - lo > tol_rpm:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if unstable(mid) == u_lo else (lo, mid)
    return 0.5 * (lo + hi)


def test_the_default_map_is_converged_and_says_so(default_map, default_model, tmp_path):
    """With the guides' static correction (the default) N = 8, S = 3 is converged: its
    critical speeds and the edges of its first zone agree within 0.01 % with a richer
    corrected basis (N = 12, S = 4), its critical speeds within 0.1 % with the plain plate
    modes of N = 20, S = 3 (which converge slowly, from above), its own estimate says so
    and it does not warn."""
    import dataclasses

    from disk_flutter_ros.solver.critical import critical_speeds
    from disk_flutter_ros.solver.flutter_map import FlutterMap

    conv = default_map.convergence
    assert conv is not None and conv.unchecked_edges == 0
    assert conv.critical_speed_error <= 1e-3 and conv.zone_edge_error <= 1e-3
    assert not any("not converged" in w for w in default_map.warnings)
    got = np.array([c.rpm for c in default_map.critical_speeds])
    first = default_map.zones[0]
    for disc, crit_tol, edge_tol in (
        (Discretisation(12, 4, 18), 1e-4, 1e-4),
        (Discretisation(20, 3, 18, guide_static_correction=False), 1e-3, 1e-3),
    ):
        rich = assemble(dataclasses.replace(default_model, discretisation=disc))
        ref = np.array([c.rpm for c in critical_speeds(rich, rad_s_from_rpm(3100.0))])
        assert ref.size == got.size
        np.testing.assert_allclose(got, ref, rtol=crit_tol, err_msg=str(disc))
        if disc.guide_static_correction:
            for edge, f in (
                (first.start_rpm, first.start_frequency_hz),
                (first.end_rpm, first.end_frequency_hz),
            ):
                width = 0.004 * edge
                ref_edge = _edge(rich, edge - width, edge + width, f)
                assert abs(ref_edge - edge) <= edge_tol * edge, (disc, edge, ref_edge)
    path = tmp_path / "map.json"
    default_map.save(path)
    assert FlutterMap.load(path).convergence == conv


def test_a_divergence_edge_flagged_by_the_secant_is_located_on_the_richer_model(default_model):
    """The default disk under +2 MPa at both edges has a divergence zone (about 2720-2807
    rpm) where a real pair grows like the square root of the distance to the edge: the
    one-solve secant estimate put its end 4.8 % off (a false 'not converged'). The map
    locates the flagged edge on the richer model and says converged, and a much richer
    basis (N = 12, S = 6, edges bisected on its own eigenvalues) agrees within 0.1 %."""
    import dataclasses

    model = dataclasses.replace(default_model, edge_loads=EdgeLoads(2e6, 2e6))
    fmap = compute_map(model)
    conv = fmap.convergence
    assert conv is not None and conv.unchecked_edges == 0
    assert conv.zone_edge_error <= 1e-3
    assert not any("not converged" in w for w in fmap.warnings)
    assert any(d.get("method") == "located" for d in conv.details)
    div = [z for z in fmap.zones if z.kind == "divergence" and not z.open_end]
    assert div
    rich = assemble(dataclasses.replace(model, discretisation=Discretisation(12, 6, 18)))
    for edge in (div[0].start_rpm, div[0].end_rpm):
        ref = _edge(rich, 0.995 * edge, 1.005 * edge, 0.0, divergence=True)
        assert abs(ref - edge) <= 1e-3 * edge, (edge, ref)
