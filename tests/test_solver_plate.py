"""Non-rotating free-free plate modes against exact Bessel-function solutions."""

from __future__ import annotations

import numpy as np
import pytest

from disk_flutter_ros.solver.basis import build_basis
from disk_flutter_ros.solver.stress import centrifugal_stress, edge_load_stress

from reference_plates import (
    LEISSA_FREE_CIRCULAR_PLATE_NU033,
    annular_free_free_lambda2,
)
from solver_helpers import plate


def lambda2(model, n):
    """Nondimensional lambda^2 = omega b^2 sqrt(rho h / D) of the Ritz basis, rigid included."""
    basis = build_basis(model)
    b = model.geometry.outer_radius_m
    w = np.sqrt(basis.modes[n].omega2)
    return w * b**2 * np.sqrt(model.mass_per_area / model.flexural_rigidity)


@pytest.mark.parametrize("ratio", [0.1, 0.268, 0.5])
@pytest.mark.parametrize("n", range(7))
def test_annular_free_free_matches_exact_bessel(n, ratio):
    model = plate(a=0.28 * ratio, b=0.28, S=3, basis=20)
    ritz = lambda2(model, n)
    flexible = ritz[ritz > 0]
    exact = annular_free_free_lambda2(n, ratio, 0.3, 3)
    # The first three flexible modes of every n within 0.1 %.
    np.testing.assert_allclose(flexible[:3], exact[:3], rtol=1e-3)


@pytest.mark.parametrize("n", [0, 1])
def test_rigid_body_modes_are_at_zero_frequency(n):
    model = plate()
    basis = build_basis(model)
    assert basis.modes[n].omega2[0] == 0.0
    # ... and they are the rigid motions: R = const (n = 0) or R proportional to r (n = 1).
    r = np.linspace(model.geometry.inner_radius_m, model.geometry.outer_radius_m, 9)
    R = basis.shape(n, r)[:, 0]
    expected = np.ones_like(r) if n == 0 else r
    ratio = R / expected
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-8)
    # The next mode is flexible, far above zero.
    assert basis.modes[n].omega2[1] > 100.0


def test_complete_plate_limit_matches_leissa_table():
    model = plate(a=0.28 * 1e-3, b=0.28, nu=0.33, S=3, basis=22)
    for (n, s), published in LEISSA_FREE_CIRCULAR_PLATE_NU033.items():
        # s counts nodal circles, so for n = 0, 1 index 0 is the rigid-body mode.
        ritz = lambda2(model, n)
        if s >= ritz.size:
            continue
        # Leissa's table has 3-4 digits; a 0.001 hole moves the low modes ~0.01 %.
        assert ritz[s] == pytest.approx(published, rel=5e-3), (n, s)


def test_ritz_frequencies_converge_from_above():
    """Ritz is an upper bound: enlarging the radial basis never raises a frequency."""
    previous = None
    for size in (8, 10, 12, 14, 18):
        f = np.concatenate([lambda2(plate(basis=size, S=3), n)[1:] for n in range(4)])
        if previous is not None:
            assert np.all(f <= previous * (1 + 1e-9))
        previous = f
    assert previous is not None
    # Converged: a larger basis changes nothing beyond round-off (the default is 18).
    f22 = np.concatenate([lambda2(plate(basis=22, S=3), n)[1:] for n in range(4)])
    np.testing.assert_allclose(f22, previous, rtol=1e-8)


def test_centrifugal_stress_satisfies_equilibrium_and_free_edges():
    a, b, nu, rho, om = 0.075, 0.28, 0.3, 7850.0, 300.0
    r = np.linspace(a, b, 2001)
    sr, st = centrifugal_stress(r, a, b, nu, rho, om)
    # d(r sigma_r)/dr - sigma_t + rho omega^2 r^2 = 0 (radial equilibrium).
    lhs = np.gradient(r * sr, r) - st + rho * om**2 * r**2
    assert np.max(np.abs(lhs[5:-5])) < 1e-4 * np.max(np.abs(st))
    assert sr[0] == pytest.approx(0.0, abs=1e-6 * np.max(st))
    assert sr[-1] == pytest.approx(0.0, abs=1e-6 * np.max(st))
    # Compatibility for plane stress: d/dr(sigma_t - nu sigma_r) ... = via strains:
    # eps_t = u / r, eps_r = du/dr  =>  d(r eps_t)/dr = eps_r.
    E = 2e11
    eps_r = (sr - nu * st) / E
    eps_t = (st - nu * sr) / E
    comp = np.gradient(r * eps_t, r) - eps_r
    assert np.max(np.abs(comp[5:-5])) < 1e-4 * np.max(np.abs(eps_t))


def test_edge_load_stress_boundary_values_and_equilibrium():
    a, b = 0.075, 0.28
    r = np.linspace(a, b, 1001)
    sr, st = edge_load_stress(r, a, b, 2e6, -3e6)
    assert sr[0] == pytest.approx(2e6)
    assert sr[-1] == pytest.approx(-3e6)
    lhs = np.gradient(r * sr, r) - st
    assert np.max(np.abs(lhs[5:-5])) < 1e-4 * 3e6
