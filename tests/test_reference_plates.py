"""Self-checks of the exact plate-vibration reference in ``reference_plates``.

The reference is checked against (i) published values (Leissa 1969), (ii) an
independent implementation's exact free-plate values, (iii) limits
(tiny hole -> solid disc, narrow ring -> curved-beam theory), (iv) an
independent Rayleigh-Ritz solution in which the free-edge conditions are
natural boundary conditions (so it does not reuse the derived ``M_r`` and
``V_r`` expressions), and (v) a direct re-evaluation of the smallest singular
value of an independently assembled, unscaled frequency matrix.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from numpy.polynomial import legendre
from scipy import linalg, special

try:  # ``tests`` may or may not be a package
    from . import reference_plates as rp
except ImportError:  # pragma: no cover - depends on pytest import mode
    import reference_plates as rp


# --------------------------------------------------------------------------
# independent helpers (deliberately not shared with reference_plates)
# --------------------------------------------------------------------------


def _raw_sigma_ratio(n: int, ratio: float, nu: float, lam2: float) -> float:
    """sigma_min/sigma_max of the unscaled free-free matrix, expanded form.

    Uses ``M_r r^2 / D = x^2 Z'' + nu (x Z' - n^2 Z)`` and
    ``V_r r^3 / D = x^3 Z''' + x^2 Z'' - (1 + (2 - nu) n^2) x Z'
    + (3 - nu) n^2 Z`` with SciPy's higher Bessel derivatives, and only
    column-norm scaling.
    """
    lam = np.sqrt(lam2)
    funcs = [
        (special.jv, special.jvp),
        (special.yv, special.yvp),
        (special.iv, special.ivp),
        (special.kv, special.kvp),
    ]
    rows = []
    for x in (lam * ratio, lam):
        m_row, v_row = [], []
        for f, fp in funcs:
            z, z1, z2, z3 = f(n, x), fp(n, x, 1), fp(n, x, 2), fp(n, x, 3)
            m_row.append(x**2 * z2 + nu * (x * z1 - n * n * z))
            v_row.append(
                x**3 * z3 + x**2 * z2 - (1 + (2 - nu) * n * n) * x * z1 + (3 - nu) * n * n * z
            )
        rows += [m_row, v_row]
    a = np.array(rows)
    a = a / np.linalg.norm(a, axis=0)
    s = np.linalg.svd(a, compute_uv=False)
    return float(s[-1] / s[0])


def _ritz_lambda2(n: int, ratio: float, nu: float, deg: int = 16, nq: int = 60) -> np.ndarray:
    """Rayleigh-Ritz lambda^2 of the free-free annulus (Legendre basis).

    Strain energy of ``W(r) cos(n theta)`` (outer radius 1):
    ``int [ (L W)^2 - 2 (1 - nu) (W'' (W'/r - n^2 W/r^2)
    - n^2 (W'/r - W/r^2)^2) ] r dr``, kinetic ``int W^2 r dr``; free edges
    are natural boundary conditions, no constraint is imposed.
    """
    xi, wq = legendre.leggauss(nq)
    h = 0.5 * (1.0 - ratio)
    r = 0.5 * (1.0 + ratio) + h * xi
    eye = np.eye(deg + 1)
    v0 = legendre.legvander(xi, deg)
    v1 = np.stack([legendre.legval(xi, legendre.legder(eye[j], 1)) for j in range(deg + 1)], 1) / h
    v2 = (
        np.stack([legendre.legval(xi, legendre.legder(eye[j], 2)) for j in range(deg + 1)], 1)
        / h**2
    )
    rr = r[:, None]
    lap = v2 + v1 / rr - n * n * v0 / rr**2
    t = v1 / rr - n * n * v0 / rr**2
    tw = v1 / rr - v0 / rr**2
    w = (wq * r * h)[:, None]
    k = (
        lap.T @ (w * lap)
        - (1 - nu) * (v2.T @ (w * t) + t.T @ (w * v2))
        + 2 * (1 - nu) * n * n * tw.T @ (w * tw)
    )
    m = v0.T @ (w * v0)
    mu = linalg.eigh(k, m, eigvals_only=True)
    lam2 = np.sqrt(np.clip(mu, 0.0, None))
    return lam2[lam2 > 0.5]  # drop the rigid-body zero eigenvalues


def _ring_lambda2(n: int, nu: float) -> float:
    """Thin-ring limit (radius R) of the lowest free-free lambda^2 = omega R^2 sqrt(rho h/D).

    Out-of-plane bending of a thin curved strip of width w (no rotary
    inertia): EI = D (1 - nu^2) w, GJ = 2 D (1 - nu) w, m = rho h w,
    omega^2 = EI n^2 (n^2 - 1)^2 / (m R^4 (n^2 + EI/GJ)).
    """
    return float(np.sqrt((1 - nu**2) * n**2 * (n**2 - 1) ** 2 / (n**2 + (1 + nu) / 2)))


# --------------------------------------------------------------------------
# solid free circular plate
# --------------------------------------------------------------------------


@pytest.mark.parametrize("key", sorted(rp.LEISSA_FREE_CIRCULAR_PLATE_NU033))
def test_complete_plate_matches_leissa_table(key):
    n, s = key
    published = rp.LEISSA_FREE_CIRCULAR_PLATE_NU033[key]
    index = s if n >= 2 else s - 1  # n = 0, 1: s = 0 is the rigid-body mode
    exact = rp.complete_free_lambda2(n, 0.33, index + 1)[index]
    # Leissa's table comes from older approximate work: agreement to ~0.1-0.4 %
    assert exact == pytest.approx(published, rel=5e-3)


# Exact values for nu = 0.33 from an independent implementation (public repo
# kauewerner/circular-plate-free-edge, results/lambda_results_v=0.33.dat,
# stated to be validated against Itao & Crandall 1979 and Amabili et al. 1995).
_EXACT_NU033 = {
    (2, 0): 5.262036960295828,
    (0, 1): 9.068898661786182,
    (3, 0): 12.243894257954212,
    (1, 1): 20.513086905676488,
    (4, 0): 21.52721721534074,
    (2, 1): 35.24252060248708,
    (0, 2): 38.50696856419496,
    (1, 2): 59.85906784915697,
    (8, 0): 80.83251121777273,
    (8, 1): 181.2618184273369,
}


@pytest.mark.parametrize("key", sorted(_EXACT_NU033))
def test_complete_plate_matches_independent_exact_values(key):
    n, s = key
    index = s if n >= 2 else s - 1
    exact = rp.complete_free_lambda2(n, 0.33, index + 1)[index]
    assert exact == pytest.approx(_EXACT_NU033[key], rel=1e-8)


@pytest.mark.parametrize("n", [0, 1])
def test_rigid_body_modes_are_excluded(n):
    values = rp.complete_free_lambda2(n, 0.3, 3)
    assert values[0] > 5.0
    annular = rp.annular_free_free_lambda2(n, 0.3, 0.3, 3)
    assert annular[0] > 5.0


# --------------------------------------------------------------------------
# annular free-free plate
# --------------------------------------------------------------------------


@pytest.mark.parametrize("n", range(2, 9))
@pytest.mark.parametrize("nu", [0.3, 0.33])
def test_small_hole_tends_to_complete_plate(n, nu):
    annular = rp.annular_free_free_lambda2(n, 0.001, nu, 3)
    solid = rp.complete_free_lambda2(n, nu, 3)
    np.testing.assert_allclose(annular, solid, rtol=1e-2)
    # in fact the convergence is much faster than the required 1 %
    np.testing.assert_allclose(annular, solid, rtol=1e-4)


@pytest.mark.parametrize("ratio", [0.05, 0.25, 0.6, 0.9])
@pytest.mark.parametrize("n", [0, 1, 2, 4, 8])
def test_roots_make_independent_matrix_singular(n, ratio):
    nu = 0.3
    values = rp.annular_free_free_lambda2(n, ratio, nu, 4)
    assert np.all(np.diff(values) > 0)
    for lam2 in values:
        assert _raw_sigma_ratio(n, ratio, nu, lam2) < 1e-7
        assert (
            rp.singular_value_ratio(rp.annular_free_free_matrix(n, ratio, nu, np.sqrt(lam2))) < 1e-9
        )
    # ... while between consecutive roots the matrix is clearly regular
    for lam2 in 0.5 * (values[:-1] + values[1:]):
        assert _raw_sigma_ratio(n, ratio, nu, lam2) > 1e-5


@pytest.mark.parametrize("ratio", [0.1, 0.25, 0.5, 0.8])
@pytest.mark.parametrize("n", [0, 1, 2, 3, 5, 8])
@pytest.mark.parametrize("nu", [0.0, 0.3, 0.45])
def test_annular_matches_rayleigh_ritz(n, ratio, nu):
    exact = rp.annular_free_free_lambda2(n, ratio, nu, 4)
    ritz = _ritz_lambda2(n, ratio, nu)[:4]
    np.testing.assert_allclose(ritz, exact, rtol=2e-6)
    assert np.all(ritz >= exact * (1 - 1e-7))  # Ritz: upper bounds (up to round-off)


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_narrow_ring_tends_to_curved_beam(n):
    ratio, nu = 0.99, 0.3
    mean_radius = 0.5 * (1 + ratio)  # lambda^2 is referred to the outer radius b = 1
    lam2 = rp.annular_free_free_lambda2(n, ratio, nu, 1)[0] * mean_radius**2
    assert lam2 == pytest.approx(_ring_lambda2(n, nu), rel=1e-3)


def test_annular_values_quarter_hole_table():
    """Regression values, a/b = 0.25, nu = 0.3 (cross-checked by Rayleigh-Ritz)."""
    expected = {
        0: [8.35936, 45.33741, 115.21977],
        2: [5.03496, 33.62376, 79.19577],
        5: [33.49149, 96.60114, 174.28681],
    }
    for n, vals in expected.items():
        np.testing.assert_allclose(rp.annular_free_free_lambda2(n, 0.25, 0.3, 3), vals, rtol=2e-6)


def test_arguments_are_validated():
    with pytest.raises(ValueError):
        rp.annular_free_free_lambda2(2, 0.0, 0.3, 3)
    with pytest.raises(ValueError):
        rp.annular_free_free_lambda2(2, 1.0, 0.3, 3)
    with pytest.raises(ValueError):
        rp.annular_free_free_lambda2(-1, 0.3, 0.3, 3)
    with pytest.raises(ValueError):
        rp.complete_free_lambda2(2, 0.6, 3)
    with pytest.raises(ValueError):
        rp.complete_free_lambda2(2, 0.3, 0)


@pytest.mark.parametrize("ratio", [0.001, 0.25, 0.95, 0.99])
def test_calls_are_fast(ratio):
    best = np.inf
    for _ in range(2):
        t0 = time.perf_counter()
        rp.annular_free_free_lambda2(8, ratio, 0.3, 5)
        rp.complete_free_lambda2(8, 0.3, 5)
        best = min(best, time.perf_counter() - t0)
    assert best < 0.5
