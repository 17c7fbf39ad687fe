"""Flutter zones, sensitivities and the rate of work of the edge loads."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.critical import critical_speeds
from disk_flutter_ros.solver.eigen import eigenvalues, mode_set, rad_s_from_rpm
from disk_flutter_ros.solver.model import Guide
from disk_flutter_ros.solver.sensitivity import edge_load_power, edge_load_sensitivity
from disk_flutter_ros.solver.system import assemble

from solver_helpers import four_guides, plate


def max_growth(system, rpm, f_hz=None, link_hz=3.0):
    lam = eigenvalues(system, rad_s_from_rpm(rpm))
    lam = lam[(lam.imag >= 0) & (np.abs(lam) > 1e-3)]
    if f_hz is not None:
        lam = lam[np.abs(lam.imag / (2 * np.pi) - f_hz) <= max(link_hz, 0.25 * f_hz)]
    return float(np.max(lam.real, initial=-np.inf))


def test_default_disk_has_zones_whose_edges_hold_to_a_tenth_of_an_rpm(default_map, default_model):
    system = assemble(default_model)
    closed = [z for z in default_map.flutter_zones if not z.open_start and not z.open_end]
    assert closed, "the default disk must have at least one complete flutter zone"
    for z in closed[:3]:
        f = z.frequency_hz
        # Independent check by direct evaluation 0.1 rpm either side of each edge.
        assert max_growth(system, z.start_rpm - 0.1, f) <= 1e-6
        assert max_growth(system, z.start_rpm + 0.1, f) > 1e-6
        assert max_growth(system, z.end_rpm - 0.1, f) > 1e-6
        assert max_growth(system, z.end_rpm + 0.1, f) <= 1e-6
        assert max_growth(system, z.peak_rpm, f) == pytest.approx(z.max_growth_rate_1_s, rel=1e-6)
        assert len(z.modes) == 2


def test_zones_match_a_dense_one_rpm_sweep():
    """Independent reference: a plain 1 rpm sweep with scipy.linalg.eigvals."""
    model = plate(guides=four_guides(5e5, 20.0), zeta=0.01, N=5, S=1, max_rpm=3000)
    fmap = compute_map(model)
    system = assemble(model)
    rpm = np.arange(2000.0, 3001.0, 1.0)
    unstable = np.array([max_growth(system, x) > 1e-6 for x in rpm])
    edges_dense = rpm[1:][np.diff(unstable.astype(int)) != 0]
    edges_map = sorted(
        [z.start_rpm for z in fmap.zones if z.start_rpm > 2000 and not z.open_start]
        + [z.end_rpm for z in fmap.zones if not z.open_end]
    )
    # Overlapping zones hide inner edges from the "any eigenvalue" dense view: every dense
    # edge must be a map edge (within the 1 rpm step).
    assert edges_dense.size >= 2
    for e in edges_dense:
        assert min(abs(e - m) for m in edges_map) <= 1.0, e


def unguided_lines(system, rpm):
    """Signed space-fixed frequencies (Hz) of the unguided disk: FW, BW (>0), RW (<0)."""
    om = rad_s_from_rpm(rpm)
    out = []
    for n in range(system.basis.nodal_diameters + 1):
        idx = np.flatnonzero((system.dofs.n == n) & (system.dofs.kind == 0))
        K = system.k_plate + om**2 * system.k_centrifugal
        w = np.sqrt(np.clip(scipy.linalg.eigvalsh(K[np.ix_(idx, idx)]), 0, None))
        for s, ws in enumerate(w):
            out.append((n, s, (ws - n * om) / (2 * np.pi)))  # BW if > 0, RW if < 0
    return out


def test_soft_guides_make_zones_at_unguided_bw_rw_crossings():
    guides = tuple(Guide(0.26, a, 2e2) for a in (-50.0, 10.0, 70.0))
    model = plate(guides=guides, N=5, S=1, max_rpm=3000)
    fmap = compute_map(model)
    system = assemble(model)
    # Zones between two flexible modes (rigid-body modes have no unguided frequency of their
    # own: the guides give them one).
    rigid = ("(0,0)", "(1,0)")
    flexible = [z for z in fmap.flutter_zones if not any(r in m for m in z.modes for r in rigid)]
    assert len(flexible) >= 2
    for z in flexible:
        # Somewhere in the zone (+-10 rpm) a BW of one mode crosses an RW of another.
        found = False
        for x in np.arange(z.start_rpm - 10, z.end_rpm + 10, 0.5):
            a = unguided_lines(system, x)
            b = unguided_lines(system, x + 0.5)
            for (n1, s1, f1a), (_, _, f1b) in zip(a, b, strict=True):
                for (n2, s2, f2a), (_, _, f2b) in zip(a, b, strict=True):
                    if (n1, s1) == (n2, s2) or f1a <= 0 or f2a >= 0:
                        continue  # need (n1,s1) BW and (n2,s2) RW
                    if (f1a + f2a) * (f1b + f2b) <= 0:  # |BW| = |RW|
                        found = True
        assert found, z


def test_no_zone_below_the_first_critical_speed(default_map):
    first = default_map.critical_speeds[0].rpm
    assert all(z.start_rpm >= first for z in default_map.zones)


@pytest.mark.parametrize("rpm", [800.0, 2200.0])
def test_edge_load_sensitivity_equals_finite_differences(rpm):
    p0, h = -2.0e6, 1.0e2  # central differences: truncation ~h^2 (1e-4 of d at 1e3 Pa)
    om = rad_s_from_rpm(rpm)
    base = assemble(plate(guides=four_guides(2e5, 5.0), zeta=0.005, N=4, S=1, outer_pa=p0))
    sens = edge_load_sensitivity(base, om)
    for edge, field in (("outer", "d_outer"), ("inner", "d_inner")):
        kw_plus = {"outer_pa": p0 + h} if edge == "outer" else {"outer_pa": p0, "inner_pa": h}
        kw_minus = {"outer_pa": p0 - h} if edge == "outer" else {"outer_pa": p0, "inner_pa": -h}
        lp = eigenvalues(
            assemble(plate(guides=four_guides(2e5, 5.0), zeta=0.005, N=4, S=1, **kw_plus)), om
        )
        lm = eigenvalues(
            assemble(plate(guides=four_guides(2e5, 5.0), zeta=0.005, N=4, S=1, **kw_minus)), om
        )
        checked = 0
        for lam, d in zip(sens.eigenvalues, getattr(sens, field), strict=True):
            if lam.imag <= 1.0:
                continue
            gap = np.sort(np.abs(sens.eigenvalues - lam))[1]
            if gap < 1.0:  # nearly repeated: finite differences are ill-posed there
                continue
            fd = (lp[np.argmin(np.abs(lp - lam))] - lm[np.argmin(np.abs(lm - lam))]) / (2 * h)
            assert abs(fd - d) <= 1e-4 * abs(d) + 1e-12, (edge, lam)
            checked += 1
        assert checked >= 10


def test_compressive_rim_load_lowers_the_frequencies():
    om = rad_s_from_rpm(1000.0)
    sens = edge_load_sensitivity(assemble(plate(N=4, S=1)), om)
    osc = sens.eigenvalues.imag > 10.0
    # d omega / d p_outer > 0 for FW (tension stiffens); so compression softens.
    assert np.mean(sens.d_outer[osc].imag * np.sign(sens.eigenvalues[osc].imag) > 0) > 0.9


def brute_force_power(system, lam, q, samples=720, steps=64):
    """Rate of work by direct quadrature in theta and averaging over one period in time."""
    g = system.model.geometry
    h = g.thickness_m
    period = 2 * np.pi / lam.imag
    total = 0.0
    for r_e, p, sign in (
        (g.inner_radius_m, system.model.edge_loads.inner_traction_pa, -1),
        (g.outer_radius_m, system.model.edge_loads.outer_traction_pa, 1),
    ):
        thetas = np.linspace(0, 2 * np.pi, samples, endpoint=False)
        W = np.array([system.displacement(q, r_e, t) for t in thetas])
        Wr = np.array([np.dot(system.shape_vector(r_e, t, 1), q) for t in thetas])
        acc = 0.0
        for tt in np.linspace(0, period, steps, endpoint=False):
            e = np.exp(1j * lam.imag * tt)  # envelope at t = 0: drop sigma
            w_r = np.real(Wr * e)
            w_t = np.real(lam * W * e)
            acc += np.sum(w_r * w_t) * (2 * np.pi / samples)
        total += sign * p * h * r_e * acc / steps
    return total


def test_edge_load_power_matches_brute_force_quadrature():
    system = assemble(plate(guides=four_guides(2e5), N=3, S=1, outer_pa=-3e6, inner_pa=1e6))
    ms = mode_set(system, rad_s_from_rpm(1500.0))
    checked = 0
    for lam, q in zip(ms.eigenvalues, ms.vectors.T, strict=True):
        if lam.imag < 5.0:
            continue
        p = edge_load_power(system, complex(lam), q)
        ref = brute_force_power(system, complex(lam), q)
        assert p == pytest.approx(ref, rel=1e-6, abs=1e-9 * abs(lam) ** 2)
        checked += 1
        if checked == 6:
            break
    assert checked == 6


def test_edge_load_power_vanishes_for_standing_real_modes():
    system = assemble(plate(N=3, S=1, outer_pa=-3e6))
    ms = mode_set(system, 0.0)
    for lam, q, n in zip(ms.eigenvalues, ms.vectors.T, ms.n, strict=True):
        if n == 0 and lam.imag > 1.0:
            assert abs(edge_load_power(system, complex(lam), q)) < 1e-9 * abs(lam)


def test_critical_speed_count_doubles_for_cos_sin_pairs(default_model):
    system = assemble(default_model)
    unguided = critical_speeds(system, rad_s_from_rpm(3000.0), guided=False)
    rpms = np.array([c.rpm for c in unguided])
    assert rpms.size % 2 == 0
    np.testing.assert_allclose(rpms[0::2], rpms[1::2], rtol=1e-9)


def test_zone_edges_do_not_depend_on_the_sweep_grid(default_model, default_map):
    """Edges are bisected, not read off the grid: other grid steps give the same zones."""
    from disk_flutter_ros.solver.analysis import SweepOptions

    ref = [z for z in default_map.zones if not z.open_end][:3]
    assert len(ref) == 3
    for step in (45.0, 75.0):
        other = compute_map(default_model, SweepOptions(grid_step_rpm=step))
        for z in ref:
            match = min(other.zones, key=lambda o: abs(o.start_rpm - z.start_rpm))
            assert match.start_rpm == pytest.approx(z.start_rpm, abs=0.2)
            assert match.end_rpm == pytest.approx(z.end_rpm, abs=0.2)


def test_a_zone_names_two_different_meeting_modes(default_map, default_model):
    """Flutter is two modes meeting: a zone never names one mode twice, even where the
    guided low modes are mixtures that the dominant-mode rule labels alike (the default
    disk's guided translation meets the reflected (2,0) wave at 2417-2474 rpm)."""
    for z in default_map.zones:
        assert len(z.modes) == 2 and z.modes[0] != z.modes[1], z
    first = default_map.flutter_zones[0]
    # Independent check of the renamed mode: at the grid speed below the zone, of the two
    # eigenvectors nearest the zone frequency, one must carry most of its motion in the
    # guided rigid translation (n, s) = (0, 0) and the other more (2,0) than the first.
    system = assemble(default_model)
    ms = mode_set(system, rad_s_from_rpm(first.start_rpm - 20.0))
    idx = np.flatnonzero(~ms.zero_mode)
    pair = idx[np.argsort(np.abs(ms.freq_hz[idx] - first.start_frequency_hz))[:2]]
    d = system.dofs
    power = np.abs(ms.vectors[:, pair]) ** 2
    trans = power[(d.n == 0) & (d.s == 0)].sum(axis=0)
    n2 = power[(d.n == 2) & (d.s == 0)].sum(axis=0)
    assert set(first.modes) == {"RW(2,0)", "ST(0,0)"}
    assert trans.max() > 0.5
    assert n2[np.argmin(trans)] > n2[np.argmax(trans)]
