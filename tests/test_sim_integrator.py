"""The exact block integrator against independent references.

References: the matrix exponential of the full augmented system [[A, B], [0, 0]] (the
textbook zero-order-hold discretisation, stepped sample by sample, no eigenvectors), the
solver's own assembly with an edge load, and the closed-form Landau solution.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from disk_flutter_ros.sim.integrator import (
    BlockPropagator,
    modal_basis,
    rim_matrix,
    shape_matrix,
    state_matrix,
)
from disk_flutter_ros.sim.simulator import landau_decay_1_s
from disk_flutter_ros.solver.eigen import rad_s_from_rpm
from disk_flutter_ros.solver.model import DiskModel, EdgeLoads
from disk_flutter_ros.solver.system import assemble

FS = 10_000.0
DT = 1.0 / FS


def _zoh_reference(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n, p = B.shape
    aug = np.zeros((n + p, n + p))
    aug[:n, :n] = A
    aug[:n, n:] = B
    e = scipy.linalg.expm(aug * dt)
    return e[:n, :n], e[:n, n:]


@pytest.mark.parametrize("hold", [1, 3])
def test_blocks_match_expm_reference_across_speed_changes(system, hold):
    m = system.size
    force_pts = [(0.2, 0.3), (0.25, 2.0), (0.27, 4.4)]
    probe_pts = [(0.266, 0.7), (0.15, 3.0)]
    Fi = shape_matrix(system, force_pts)
    Co = shape_matrix(system, probe_pts)
    rim = rim_matrix(system)
    B = np.zeros((2 * m, len(force_pts)))
    B[m:] = Fi.T
    rng = np.random.default_rng(11)
    # speeds across a stable region, a flutter zone and a cut (traction), 61-sample blocks
    # plus a short last block (not a whole number of holds)
    plan = [(1500.0, 0.0, 60), (2445.0, 0.0, 60), (2450.0, -3e6, 60), (2800.0, 0.0, 40)]
    x_ref = np.zeros(2 * m)
    basis = None
    z = np.zeros(0, dtype=complex)
    got, want = [], []
    for rpm, traction, n in plan:
        A = state_matrix(system, rad_s_from_rpm(rpm), traction)
        new = modal_basis(A, Fi, Co, rim, np.inf)
        z = np.zeros(new.size, complex) if basis is None else new.from_state(basis.to_state(z))
        basis = new
        holds = -(-n // hold)
        u = rng.standard_normal((holds, len(force_pts)))
        prop = BlockPropagator(basis, DT, hold, holds)
        y, z = prop.advance(z, u, n)
        got.append(y)
        Phi, Gam = _zoh_reference(A, B, DT)
        yb = np.empty((len(probe_pts), n))
        for k in range(n):
            yb[:, k] = Co @ x_ref[:m]
            x_ref = Phi @ x_ref + Gam @ u[k // hold]
        want.append(yb)
    got_y, want_y = np.hstack(got), np.hstack(want)
    scale = np.abs(want_y).max()
    assert scale > 0
    np.testing.assert_allclose(got_y, want_y, rtol=0, atol=1e-9 * scale)
    x_end = basis.to_state(z)
    np.testing.assert_allclose(x_end, x_ref, rtol=0, atol=1e-9 * np.abs(x_ref).max())


def test_traction_adds_the_solvers_edge_load_stiffness(default_model, system):
    """state_matrix(traction) equals the solver's assembly of the same disk with that load."""
    traction = -2.5e6
    loaded = DiskModel(
        geometry=default_model.geometry,
        material=default_model.material,
        speed=default_model.speed,
        guides=default_model.guides,
        edge_loads=EdgeLoads(
            default_model.edge_loads.inner_traction_pa,
            default_model.edge_loads.outer_traction_pa + traction,
        ),
        damping=default_model.damping,
        discretisation=default_model.discretisation,
    )
    omega = rad_s_from_rpm(2000.0)
    want = assemble(loaded).state_matrix(omega)
    got = state_matrix(system, omega, traction)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9 * np.abs(want).max())
    assert not np.allclose(got, state_matrix(system, omega, 0.0))


def test_modal_state_round_trip_and_cutoff(system):
    A = state_matrix(system, rad_s_from_rpm(1000.0))
    full = modal_basis(
        A, np.zeros((0, system.size)), np.zeros((0, system.size)), rim_matrix(system), np.inf
    )
    x = np.random.default_rng(3).standard_normal(2 * system.size)
    # exact up to rounding times cond(V) ~ 1e5 (q and q' differ in scale by omega)
    np.testing.assert_allclose(full.to_state(full.from_state(x)), x, atol=1e-8 * np.abs(x).max())
    assert full.dropped == 0 and full.size == system.size  # all modes complex here
    cut = modal_basis(
        A, np.zeros((0, system.size)), np.zeros((0, system.size)), rim_matrix(system), 500.0
    )
    assert cut.dropped > 0 and cut.size + cut.dropped == full.size
    assert np.all(cut.eigenvalues.imag <= 2 * np.pi * 500.0)


def _oscillator(sigma: float, omega: float) -> np.ndarray:
    # q'' - 2 sigma q' + (omega^2 + sigma^2) q = 0: eigenvalues sigma +- i omega
    return np.array([[0.0, 1.0], [-(omega**2 + sigma**2), 2.0 * sigma]])


@pytest.mark.parametrize(("sigma", "block"), [(2.0, 100), (-0.5, 500), (30.0, 1000)])
def test_amplitude_dependent_damping_follows_landau_solution(sigma, block):
    """Landau: da/dt = (sigma - beta a^2) a, so u = 1/a^2 = u0 E + (beta/sigma)(1 - E),
    E = exp(-2 sigma t).

    The simulator's per-block decay, applied by the propagator, must land on it at every
    block end, also for blocks far longer than 1/sigma (no overshoot)."""
    omega, beta, fs = 2 * np.pi * 40.0, 1.0 / (1e-3) ** 2, 10_000.0
    A = _oscillator(sigma, omega)
    one = np.ones((1, 1))
    basis = modal_basis(A, np.zeros((1, 1)), one, one, np.inf)
    assert basis.size == 1
    np.testing.assert_allclose(basis.eigenvalues[0], sigma + 1j * omega, rtol=1e-12)
    prop = BlockPropagator(basis, 1 / fs, 1, block)
    a0 = 1e-5 if sigma > 0 else 3e-3
    z = np.array([a0 / basis.rim_gain[0]], dtype=complex)
    amps, times = [], []
    for i in range(int(6.0 * fs / block)):  # 6 s
        a = basis.amplitudes_m(z)
        amps.append(float(a[0]))
        times.append(i * block / fs)
        decay = landau_decay_1_s(basis.eigenvalues.real, a, beta, block / fs)
        _, z = prop.advance(z, np.zeros((block, 1)), block, decay)
    t = np.array(times)
    e = np.exp(-2 * sigma * t)
    want = 1 / np.sqrt(e / a0**2 + (beta / sigma) * (1 - e))
    np.testing.assert_allclose(amps, want, rtol=1e-6)
    if sigma > 0:
        assert amps[-1] == pytest.approx(np.sqrt(sigma / beta), rel=1e-6)  # the limit cycle


def test_real_and_zero_eigenvalues_match_expm_reference():
    """An axially free, damped disk mode: q'' = -c q' + F has the real eigenvalues 0 and
    -c (weight 1, and the lambda -> 0 limit of the hold gain)."""
    A = np.array([[0.0, 1.0], [0.0, -0.5]])
    B = np.array([[0.0], [1.0]])
    basis = modal_basis(A, np.ones((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.inf)
    assert basis.size == 2 and np.all(basis.weight == 1.0)
    assert np.min(np.abs(basis.eigenvalues)) == 0.0
    prop = BlockPropagator(basis, 1e-3, 2, 50)
    u = np.random.default_rng(5).standard_normal((50, 1))
    y, _ = prop.advance(np.zeros(basis.size, complex), u, 100)
    Phi, Gam = _zoh_reference(A, B, 1e-3)
    x = np.zeros(2)
    want = []
    for k in range(100):
        want.append(x[0])
        x = Phi @ x + Gam @ u[k // 2]
    np.testing.assert_allclose(y[0], want, atol=1e-9 * np.abs(want).max())
