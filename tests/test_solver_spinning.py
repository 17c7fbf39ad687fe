"""The spinning guided disk: physical checks against limits and independent references."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.critical import critical_speeds, interlacing_check
from disk_flutter_ros.solver.eigen import eigenvalues, mode_set, rad_s_from_rpm
from disk_flutter_ros.solver.model import Guide
from disk_flutter_ros.solver.system import assemble
from disk_flutter_ros.vocabulary import Wave

from solver_helpers import four_guides, plate


def rotating_frame_frequencies(system, n, omega):
    """omega_ns(Omega) of the unguided disk in the rotating frame (no gyroscopic terms):
    the stressed plate's symmetric eigenproblem for one n."""
    idx = np.flatnonzero((system.dofs.n == n) & (system.dofs.kind == 0))
    K = system.k_plate + omega**2 * system.k_centrifugal
    w2 = scipy.linalg.eigvalsh(K[np.ix_(idx, idx)])
    return np.sqrt(np.clip(w2, 0, None))


@pytest.mark.parametrize("rpm", [500.0, 1800.0, 2600.0])
def test_unguided_space_fixed_lines_are_rotating_frequencies_plus_minus_n_omega(rpm):
    system = assemble(plate(N=5, S=2))
    om = rad_s_from_rpm(rpm)
    ms = mode_set(system, om)
    got = np.sort(ms.freq_hz[~ms.zero_mode])
    expected = []
    for n in range(6):
        for w in rotating_frame_frequencies(system, n, om):
            if n == 0:
                expected.append(w)
            else:
                expected += [w + n * om, abs(w - n * om)]
    expected = np.sort(np.array(expected) / (2 * np.pi))
    expected = expected[expected > 1e-3]
    np.testing.assert_allclose(got, expected, rtol=1e-7, atol=1e-6)


@pytest.mark.parametrize("rpm", [300.0, 1500.0, 2900.0])
def test_free_tilt_backward_wave_sits_at_zero_and_forward_at_two_omega(rpm):
    """A free disk's tilt turns at exactly Omega in the rotating frame."""
    system = assemble(plate(N=3, S=1))
    om = rad_s_from_rpm(rpm)
    # Exact in the continuum; the Ritz basis reproduces it to quadrature accuracy.
    assert rotating_frame_frequencies(system, 1, om)[0] == pytest.approx(om, rel=1e-6)
    lam = eigenvalues(system, om)
    assert np.min(np.abs(lam)) < 1e-5 * om
    assert np.min(np.abs(np.abs(lam.imag) - 2 * om)) < 1e-6 * om


def test_wave_labels_follow_the_unguided_frequencies():
    system = assemble(plate(N=4, S=1))
    om = rad_s_from_rpm(1800.0)  # past the (2,0) critical speed, below (3,0)'s
    ms = mode_set(system, om)
    labels = dict(zip(ms.labels(), ms.freq_hz, strict=False))
    w20 = rotating_frame_frequencies(system, 2, om)[0]
    w30 = rotating_frame_frequencies(system, 3, om)[0]
    assert labels["FW(2,0)"] == pytest.approx((w20 + 2 * om) / (2 * np.pi), rel=1e-8)
    assert labels["RW(2,0)"] == pytest.approx((2 * om - w20) / (2 * np.pi), rel=1e-8)
    assert labels["BW(3,0)"] == pytest.approx((w30 - 3 * om) / (2 * np.pi), rel=1e-8)
    assert "BW(2,0)" not in labels and "RW(3,0)" not in labels


@pytest.mark.parametrize("rpm", [0.0, 1200.0, 2500.0])
def test_undamped_gyroscopic_spectrum_is_symmetric_about_the_imaginary_axis(rpm):
    system = assemble(plate(guides=four_guides(), N=6, S=2))
    lam = eigenvalues(system, rad_s_from_rpm(rpm))
    scale = np.max(np.abs(lam))
    # Hamiltonian symmetry: with lambda, also -conj(lambda) and conj(lambda).
    for mirror in (-lam.conj(), lam.conj()):
        d = np.min(np.abs(lam[:, None] - mirror[None, :]), axis=1)
        assert np.max(d) < 1e-7 * scale


def test_no_flutter_without_guides_and_the_rigid_motions_are_reported():
    fmap = compute_map(plate(N=6, S=2, zeta=0.0, max_rpm=3000))
    assert fmap.zones == ()
    assert any("rigid-body motion" in w and "translation" in w for w in fmap.warnings)
    assert any("tilt" in w for w in fmap.warnings)


def test_collinear_guides_leave_one_tilt_free_and_say_so():
    guides = (Guide(0.26, 30.0, 1e5), Guide(0.2, 30.0, 1e5), Guide(0.12, 210.0, 1e5))
    fmap = compute_map(plate(guides=guides, N=4, S=1, max_rpm=2000))
    (warning,) = [w for w in fmap.warnings if "rigid-body" in w]
    assert "tilt about the diameter at 30 deg" in warning
    assert fmap.interlacing.first_critical_rpm == 0.0


def test_critical_speeds_of_unguided_disk_are_where_the_backward_wave_stops():
    system = assemble(plate(N=5, S=2))
    for c in critical_speeds(system, rad_s_from_rpm(4000.0), guided=False):
        w = rotating_frame_frequencies(system, c.n, c.speed_rad_s)[c.s]
        assert w == pytest.approx(c.n * c.speed_rad_s, rel=1e-9)


def test_guided_critical_speeds_are_zero_eigenvalues_of_the_sweep():
    system = assemble(plate(guides=four_guides(k=2e5), N=6, S=2))
    crit = critical_speeds(system, rad_s_from_rpm(3000.0))
    assert len(crit) >= 2
    scale = np.sqrt(np.max(system.plate_omega2))
    for c in crit:
        at = np.min(np.abs(eigenvalues(system, c.speed_rad_s)))
        away = np.min(np.abs(eigenvalues(system, c.speed_rad_s * 0.99)))
        assert at < 1e-6 * scale
        assert away > 100 * at


@pytest.mark.parametrize("k", [0.0, 1e2, 1e4, 1e6, 1e8, 1e10])
@pytest.mark.parametrize("count", [3, 4, 5])
def test_interlacing_bound_holds_from_no_to_very_stiff_guides(k, count):
    angles = np.linspace(-40.0, 40.0, count)
    guides = tuple(Guide(0.26 - 0.02 * (i % 2), float(a), k) for i, a in enumerate(angles))
    system = assemble(plate(guides=guides, N=6, S=2))
    check = interlacing_check(system, rad_s_from_rpm(6000.0))
    assert check.constraints == (count if k > 0 else 0)
    assert check.holds
    assert check.bound_rpm is not None and check.first_critical_rpm is not None
    assert check.first_critical_rpm <= check.bound_rpm * (1 + 1e-9)


def test_first_critical_speed_is_the_unguided_n2_one_until_five_constraints():
    """Below the unguided (2,0) critical speed K_eff > 0 whenever the guides hold the rigid
    motions; at it, 3 rigid + 2 flexible null vectors meet m <= 4 constraints, so the first
    critical speed is exactly the bound. Five or more stiff points can raise it above (2,0)
    but never above the (1+m)-th unguided critical speed."""
    top = rad_s_from_rpm(5000.0)
    unguided = critical_speeds(assemble(plate(N=6, S=2)), top, guided=False)
    w20 = unguided[0].rpm
    for k in (1e3, 1e9):
        three = assemble(
            plate(guides=tuple(Guide(0.26, a, k) for a in (-40.0, 0.0, 40.0)), N=6, S=2)
        )
        c = interlacing_check(three, top)
        assert c.first_critical_rpm == pytest.approx(w20, rel=1e-7)
        assert c.bound_rpm == pytest.approx(w20, rel=1e-9)
    six = tuple(
        Guide(0.26 - 0.05 * (i % 2), a, 1e9)
        for i, a in enumerate((-100.0, -60.0, -20.0, 20.0, 60.0, 100.0))
    )
    c = interlacing_check(assemble(plate(guides=six, N=6, S=2)), top)
    assert c.constraints == 6
    assert c.first_critical_rpm > 1.01 * w20
    assert c.first_critical_rpm <= c.bound_rpm * (1 + 1e-9)
    assert c.bound_rpm == pytest.approx(unguided[2].rpm, rel=1e-9)  # the (3,0) one


def test_wave_type_of_guided_critical_mode_flips_bw_to_rw():
    model = plate(N=4, S=1)
    system = assemble(model)
    (c20, *_) = critical_speeds(system, rad_s_from_rpm(4000.0), guided=False)
    before = mode_set(system, c20.speed_rad_s * 0.97)
    after = mode_set(system, c20.speed_rad_s * 1.03)
    assert "BW(2,0)" in before.labels() and "RW(2,0)" not in before.labels()
    assert "RW(2,0)" in after.labels() and "BW(2,0)" not in after.labels()
    assert all(w != Wave.RW for w, n in zip(before.wave, before.n, strict=True) if n >= 2)
