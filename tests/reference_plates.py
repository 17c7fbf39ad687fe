"""Independent exact reference solutions for free vibration of thin plates.

This module is a self-contained physics reference used by the test-suite.  It
deliberately does **not** import ``disk_flutter_ros``; it only relies on
:mod:`numpy` and :mod:`scipy`.

Theory
------
Classical (Kirchhoff) plate, flexural rigidity ``D``, mass per unit area
``rho*h``.  Harmonic motion ``w(r, theta, t) = W(r) cos(n theta) exp(i omega t)``
of the plate equation ``D nabla^4 w + rho h w_tt = 0`` gives

    (nabla_n^2 - k^2)(nabla_n^2 + k^2) W = 0,   k^4 = rho h omega^2 / D,

with ``nabla_n^2 = d^2/dr^2 + (1/r) d/dr - n^2/r^2``, so that

    W(r) = A J_n(kr) + B Y_n(kr) + C I_n(kr) + D K_n(kr).

The nondimensional frequency parameter returned by the functions below is

    lambda^2 = (k b)^2 = omega b^2 sqrt(rho h / D),

``b`` being the outer radius.

Free-edge conditions (derived here, used in the determinants)
-------------------------------------------------------------
With ``Q_r = -D d/dr(nabla^2 w)`` and
``M_rtheta = -D (1 - nu) d/dr((1/r) dw/dtheta)``, i.e. for ``W cos(n theta)``
``M_rtheta = D (1-nu) n (W'/r - W/r^2) sin(n theta)``, the Kirchhoff
effective shear ``V_r = Q_r + (1/r) dM_rtheta/dtheta`` becomes

    V_r = -D [ (nabla_n^2 W)' + (1 - nu) n^2 (W/r^3 - W'/r^2) ] cos(n theta)
        = -D [ W''' + W''/r - (1 + (2 - nu) n^2) W'/r^2
               + (3 - nu) n^2 W/r^3 ] cos(n theta),

and the radial bending moment is

    M_r = -D [ W'' + nu (W'/r - n^2 W/r^2) ] cos(n theta).

(Cartesian check: near a straight edge normal to ``x`` these reduce to
``V_x = -D (w_xxx + (2 - nu) w_xyy)`` and ``M_x = -D (w_xx + nu w_yy)``.)

For a basis function ``Z_n(kr)`` with ``nabla_n^2 Z_n = s k^2 Z_n``
(``s = -1`` for ``J_n, Y_n``; ``s = +1`` for ``I_n, K_n``) and ``x = k r``,
using ``W'' = nabla_n^2 W - W'/r + n^2 W/r^2`` the conditions read, after
multiplying by ``r^2/D`` and ``r^3/D`` respectively,

    m(Z, x) = s x^2 Z(x) - (1 - nu) (x Z'(x) - n^2 Z(x))           = 0,
    v(Z, x) = s x^3 Z'(x) + (1 - nu) n^2 (Z(x) - x Z'(x))         = 0.

Rigid-body modes
----------------
For ``n = 0`` (``W = 1``, translation) and ``n = 1`` (``W = r``, tilt) both
free-edge conditions are satisfied identically with ``omega = 0``.  These
``lambda = 0`` roots are **not** returned: the root scan starts at
``k b = 0.3`` (``lambda^2 = 0.09``).  Elastic free-free modes of any annulus or
disc lie far above that: the lowest one, ``n = 2``, tends to the thin-ring
value ``lambda^2 ~ 2.6`` as ``a/b -> 1`` and increases for wider plates.

Numerics
--------
The characteristic matrix is evaluated with exponentially scaled modified
Bessel functions (``ive``, ``kve``), then every column and every row is
divided by its Euclidean norm.  All scalings are positive and continuous in
``lambda``, so the sign of the determinant is unchanged and no poles are
introduced; sign changes on a fine grid bracket the roots, which are refined
with :func:`scipy.optimize.brentq`.  Every accepted root is verified by the
ratio of the smallest to the largest singular value of the normalised matrix
(must be below ``_SVD_TOL``); brackets that fail the check are rejected.
Where ``|det|`` has a local minimum without a sign change and a parabola
through the three grid values nearly reaches zero, the neighbourhood is
re-scanned on a 100x finer grid, so that pairs of close roots are not lost.

References
----------
A. W. Leissa, *Vibration of Plates*, NASA SP-160, 1969, sections 2.1 - 2.4.
K. Itao and S. H. Crandall, "Natural modes and natural frequencies of uniform,
circular, free-edge plates", J. Appl. Mech. 46 (1979) 448-453.
S. M. Vogel and D. W. Skinner, "Natural frequencies of transversely vibrating
uniform annular plates", J. Appl. Mech. 32 (1965) 926-931.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import special
from scipy.optimize import brentq

__all__ = [
    "LEISSA_FREE_CIRCULAR_PLATE_NU033",
    "annular_free_free_lambda2",
    "annular_free_free_matrix",
    "complete_free_lambda2",
    "complete_free_matrix",
    "singular_value_ratio",
]

# Published frequency parameters lambda^2 = omega a^2 sqrt(rho h / D) of the
# completely free solid circular plate, Poisson's ratio nu = 0.33, keyed by
# (n nodal diameters, s nodal circles).  Source: A. W. Leissa, "Vibration of
# Plates", NASA SP-160 (1969), Table 2.5, which was compiled from older
# approximate/numerical work (so it is accurate to roughly 0.1-0.4 %, not to
# every printed digit).  The table itself could not be retrieved from the
# stored copies available while this file was written (only the first page of
# the NASA SP-160 scan was reachable); the values below are the ones
# commonly quoted from that table, and (2,0), (0,1), (3,0), (1,1), (4,0) are
# the values given in the brief for this module.  Modern exact values
# (Itao & Crandall 1979) are e.g. 5.2620, 9.0689, 12.2439, 20.5131, 21.5272;
# they are reproduced by complete_free_lambda2(n, 0.33, ...) and by the
# independent computation in the public repository
# kauewerner/circular-plate-free-edge, file results/lambda_results_v=0.33.dat.
LEISSA_FREE_CIRCULAR_PLATE_NU033: dict[tuple[int, int], float] = {
    (2, 0): 5.253,
    (0, 1): 9.084,
    (3, 0): 12.23,
    (1, 1): 20.52,
    (4, 0): 21.6,
    (5, 0): 33.1,
    (2, 1): 35.25,
    (0, 2): 38.55,
    (3, 1): 52.91,
    (1, 2): 59.86,
    (0, 3): 87.80,
    (1, 3): 119.0,
}

_LAMBDA_MIN = 0.3  # smallest k*b scanned (excludes the rigid-body lambda = 0)
_GRID_ABS = 0.01  # grid spacing in k*b: _GRID_ABS + _GRID_REL * k*b ...
_GRID_REL = 0.01  # ... capped at (pi / (1 - a/b)) / _GRID_PER_SPACING
_GRID_PER_SPACING = 16
_SVD_TOL = 1e-6  # accepted sigma_min / sigma_max at a root
_DIP_FRACTION = 0.25  # parabola through a |det| minimum dipping below this
#                       fraction of the grid value triggers a fine re-scan


def _edge_rows(n: int, nu: float, x: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """Free-edge moment and shear entries for one Bessel basis function.

    Parameters
    ----------
    n : int
        Number of nodal diameters.
    nu : float
        Poisson's ratio.
    x : numpy.ndarray
        Argument ``k r`` at the edge.
    kind : {'J', 'Y', 'I', 'K'}
        Basis function.  ``'I'`` and ``'K'`` are returned exponentially
        scaled, i.e. multiplied by ``exp(-x)`` and ``exp(+x)`` respectively.

    Returns
    -------
    m, v : numpy.ndarray
        ``r^2 M_r / (-D)`` and ``r^3 V_r / (-D)`` per unit coefficient
        (see module docstring), same shape as ``x``.
    """
    x = np.asarray(x, dtype=float)
    if kind == "J":
        z = special.jv(n, x)
        zp = 0.5 * (special.jv(n - 1, x) - special.jv(n + 1, x))
        s = -1.0
    elif kind == "Y":
        z = special.yv(n, x)
        zp = 0.5 * (special.yv(n - 1, x) - special.yv(n + 1, x))
        s = -1.0
    elif kind == "I":
        z = special.ive(n, x)
        zp = 0.5 * (special.ive(n - 1, x) + special.ive(n + 1, x))
        s = 1.0
    elif kind == "K":
        z = special.kve(n, x)
        zp = -0.5 * (special.kve(n - 1, x) + special.kve(n + 1, x))
        s = 1.0
    else:  # pragma: no cover - internal misuse
        raise ValueError(f"unknown Bessel kind {kind!r}")
    n2 = float(n * n)
    c = 1.0 - nu
    m = s * x**2 * z - c * (x * zp - n2 * z)
    v = s * x**3 * zp + c * n2 * (z - x * zp)
    return m, v


def _normalise(a: np.ndarray) -> np.ndarray:
    """Divide every column, then every row, of (stacked) matrices by its norm.

    Parameters
    ----------
    a : numpy.ndarray
        Array of shape ``(..., m, m)``.

    Returns
    -------
    numpy.ndarray
        Normalised copy.  Only positive factors are applied, so the sign of
        the determinant is preserved.
    """
    a = a / np.linalg.norm(a, axis=-2, keepdims=True)
    return a / np.linalg.norm(a, axis=-1, keepdims=True)


def _check_common(n: int, nu: float, count: int) -> None:
    """Validate the arguments shared by the public root finders."""
    if int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    if not (-1.0 < nu < 0.5):
        raise ValueError(f"Poisson's ratio must lie in (-1, 0.5), got {nu!r}")
    if int(count) != count or count < 1:
        raise ValueError(f"count must be a positive integer, got {count!r}")


def annular_free_free_matrix(
    n: int, ratio: float, nu: float, lam: np.ndarray | float
) -> np.ndarray:
    """Normalised characteristic matrix of the free-free annular plate.

    Parameters
    ----------
    n : int
        Number of nodal diameters.
    ratio : float
        Inner-to-outer radius ratio ``a/b`` in ``(0, 1)``.
    nu : float
        Poisson's ratio.
    lam : float or array_like
        Nondimensional wavenumber ``lambda = k b`` (NOT squared), ``> 0``.

    Returns
    -------
    numpy.ndarray
        Shape ``(..., 4, 4)``.  Rows: ``M_r(a), V_r(a), M_r(b), V_r(b)``;
        columns: ``J_n, Y_n, I_n, K_n``.  Columns and rows are scaled to unit
        norm with positive factors, so ``det`` keeps the sign of the exact
        frequency determinant and vanishes exactly at the eigenvalues.
    """
    lam = np.asarray(lam, dtype=float)
    xa, xb = lam * ratio, lam
    out = np.empty((*lam.shape, 4, 4))
    # Extra positive factors: I column * exp(-xb) overall (ive already gives
    # exp(-x) at each edge), K column * exp(+xa) overall.
    shift = np.exp(xa - xb)
    for j, kind in enumerate("JYIK"):
        ma, va = _edge_rows(n, nu, xa, kind)
        mb, vb = _edge_rows(n, nu, xb, kind)
        if kind == "I":
            ma, va = ma * shift, va * shift
        elif kind == "K":
            mb, vb = mb * shift, vb * shift
        out[..., 0, j] = ma
        out[..., 1, j] = va
        out[..., 2, j] = mb
        out[..., 3, j] = vb
    return _normalise(out)


def complete_free_matrix(n: int, nu: float, lam: np.ndarray | float) -> np.ndarray:
    """Normalised characteristic matrix of the free solid circular plate.

    Parameters
    ----------
    n : int
        Number of nodal diameters.
    nu : float
        Poisson's ratio.
    lam : float or array_like
        Nondimensional wavenumber ``lambda = k a`` (NOT squared), ``> 0``.

    Returns
    -------
    numpy.ndarray
        Shape ``(..., 2, 2)``; rows ``M_r(a), V_r(a)``, columns ``J_n, I_n``
        (only the solutions regular at ``r = 0``), normalised like
        :func:`annular_free_free_matrix`.
    """
    lam = np.asarray(lam, dtype=float)
    out = np.empty((*lam.shape, 2, 2))
    for j, kind in enumerate("JI"):
        m, v = _edge_rows(n, nu, lam, kind)
        out[..., 0, j] = m
        out[..., 1, j] = v
    return _normalise(out)


def singular_value_ratio(matrix: np.ndarray) -> np.ndarray:
    """Ratio ``sigma_min / sigma_max`` of (stacked) matrices.

    Parameters
    ----------
    matrix : numpy.ndarray
        Shape ``(..., m, m)``.

    Returns
    -------
    numpy.ndarray
        Shape ``(...)``; ~0 at a genuine eigenvalue of the plate.
    """
    s = np.linalg.svd(matrix, compute_uv=False)
    return s[..., -1] / s[..., 0]


def _grid(lo: float, hi: float, spacing: float) -> np.ndarray:
    """Scan grid on ``[lo, hi]`` with spacing ``0.01 + 0.01 lambda``.

    Parameters
    ----------
    lo, hi : float
        Ends of the scan interval in ``lambda = k b``.
    spacing : float
        Asymptotic distance between successive roots of one ``n``
        (``pi / (1 - a/b)``); the grid step never exceeds ``spacing / 16``.

    Returns
    -------
    numpy.ndarray
        Increasing grid including both ends.
    """
    cap = spacing / _GRID_PER_SPACING
    pts = [lo]
    x = lo
    while x < hi:
        x = min(hi, x + min(_GRID_ABS + _GRID_REL * x, cap))
        pts.append(x)
    return np.array(pts)


def _roots(
    mat: Callable[[np.ndarray], np.ndarray], count: int, lam_hi: float, spacing: float
) -> np.ndarray:
    """Find the first ``count`` roots ``lambda > _LAMBDA_MIN`` of ``det(mat)``.

    Parameters
    ----------
    mat : callable
        ``mat(lam)`` returns the normalised characteristic matrices for an
        array of ``lambda`` values.
    count : int
        Number of roots wanted.
    lam_hi : float
        Initial upper end of the scan; extended geometrically if needed.
    spacing : float
        Asymptotic root spacing in ``lambda`` (controls the grid step).

    Returns
    -------
    numpy.ndarray
        Sorted roots ``lambda`` (not squared), length ``count``.

    Raises
    ------
    RuntimeError
        If fewer than ``count`` verified roots are found below
        ``lambda = 1e4``.
    """

    def det_scalar(x: float) -> float:
        return float(np.linalg.det(mat(np.array([x]))[0]))

    def accept(x: float) -> bool:
        return bool(singular_value_ratio(mat(np.array([x])))[0] < _SVD_TOL)

    def scan(grid: np.ndarray, found: list[float], fine: bool) -> None:
        d = np.linalg.det(mat(grid))
        for i in range(len(grid) - 1):
            if d[i] == 0.0:
                if accept(grid[i]):
                    found.append(float(grid[i]))
                continue
            if d[i] * d[i + 1] < 0.0:
                r = brentq(det_scalar, grid[i], grid[i + 1], xtol=1e-14, rtol=1e-15, maxiter=200)
                if accept(r):
                    found.append(r)
        if fine:
            return
        # Two roots closer than the grid step give no sign change.  At every
        # local minimum of |det| fit a parabola through the three grid values;
        # if it (nearly) reaches zero, re-scan that neighbourhood finely.
        ad = np.abs(d)
        for i in range(1, len(grid) - 1):
            if not (ad[i] <= ad[i - 1] and ad[i] <= ad[i + 1]):
                continue
            if d[i - 1] * d[i] <= 0.0 or d[i] * d[i + 1] <= 0.0:
                continue
            x0, x1, x2 = grid[i - 1], grid[i], grid[i + 1]
            y0, y1, y2 = ad[i - 1], ad[i], ad[i + 1]
            c2 = ((y2 - y1) / (x2 - x1) - (y1 - y0) / (x1 - x0)) / (x2 - x0)
            if c2 <= 0.0:
                continue
            c1 = (y1 - y0) / (x1 - x0) - c2 * (x0 + x1)
            xm = -c1 / (2.0 * c2)
            ymin = y1 + c1 * (xm - x1) + c2 * (xm * xm - x1 * x1)
            if ymin < _DIP_FRACTION * y1:
                scan(np.linspace(x0, x2, 201), found, fine=True)

    found: list[float] = []
    lo, hi = _LAMBDA_MIN, lam_hi
    while True:
        scan(_grid(lo, hi, spacing), found, fine=False)
        roots = np.unique(np.round(np.array(found, dtype=float), 11))
        if roots.size >= count:
            return roots[:count]
        if hi > 1e4:
            raise RuntimeError(f"only {roots.size} roots found below lambda={hi:g}")
        lo, hi = hi, hi * 1.6


def annular_free_free_lambda2(n: int, ratio: float, nu: float, count: int) -> np.ndarray:
    """Exact frequency parameters of a thin annular plate free on both edges.

    Parameters
    ----------
    n : int
        Number of nodal diameters (``n >= 0``; tested for ``0..8``).
    ratio : float
        Inner radius over outer radius, ``a/b`` in ``(0, 1)``.
    nu : float
        Poisson's ratio, in ``(-1, 0.5)``.
    count : int
        Number of frequency parameters wanted.

    Returns
    -------
    numpy.ndarray
        The first ``count`` nonzero values of
        ``lambda^2 = omega b^2 sqrt(rho h / D)`` (``b`` = outer radius) in
        ascending order, for mode shapes ``W(r) cos(n theta)``.  The
        rigid-body roots ``lambda = 0`` (translation for ``n = 0``, tilt for
        ``n = 1``) are excluded.

    Notes
    -----
    Exact Kirchhoff-plate solution ``W = A J_n + B Y_n + C I_n + D K_n`` of
    argument ``k r``, with ``M_r = 0`` and ``V_r = Q_r + (1/r) dM_rtheta/dtheta
    = 0`` at ``r = a`` and ``r = b``; see the module docstring for the
    derivation, scaling and root verification.

    Examples
    --------
    >>> annular_free_free_lambda2(2, 0.001, 0.33, 1)  # doctest: +SKIP
    array([5.262...])
    """
    _check_common(n, nu, count)
    if not (0.0 < ratio < 1.0):
        raise ValueError(f"ratio must lie in (0, 1), got {ratio!r}")
    n = int(n)
    spacing = np.pi / (1.0 - ratio)
    lam_hi = 4.0 + 0.8 * n + (count + 1.0) * spacing
    roots = _roots(
        lambda lam: annular_free_free_matrix(n, ratio, nu, lam), int(count), lam_hi, spacing
    )
    return roots**2


def complete_free_lambda2(n: int, nu: float, count: int) -> np.ndarray:
    """Exact frequency parameters of a thin solid circular plate with free edge.

    Parameters
    ----------
    n : int
        Number of nodal diameters (``n >= 0``).
    nu : float
        Poisson's ratio, in ``(-1, 0.5)``.
    count : int
        Number of frequency parameters wanted.

    Returns
    -------
    numpy.ndarray
        The first ``count`` nonzero values of
        ``lambda^2 = omega a^2 sqrt(rho h / D)`` (``a`` = plate radius),
        ascending.  Entry ``s`` (0-based) is the mode with ``n`` nodal
        diameters and ``s`` nodal circles for ``n >= 2``, and ``s + 1``
        nodal circles for ``n = 0, 1`` (whose ``lambda = 0`` rigid-body
        roots are excluded).

    Notes
    -----
    ``W = A J_n(kr) + C I_n(kr)`` with the free-edge conditions of the module
    docstring at ``r = a``.  With ``nu = 0.33`` this reproduces
    :data:`LEISSA_FREE_CIRCULAR_PLATE_NU033` to within the accuracy of that
    table (<= 0.35 %) and the exact values of Itao & Crandall (1979).
    """
    _check_common(n, nu, count)
    n = int(n)
    lam_hi = 4.0 + 0.8 * n + (count + 1.0) * np.pi
    roots = _roots(lambda lam: complete_free_matrix(n, nu, lam), int(count), lam_hi, np.pi)
    return roots**2


# ---------------------------------------------------------------------------------------
# Spinning guided annular plate with in-plane edge loads: an independent Galerkin model
# ---------------------------------------------------------------------------------------
#
# A second, independent implementation of the space-fixed equations of motion
#
#   rho h (w_tt + 2 Omega w_t,theta + Omega^2 w_theta,theta) + D del^4 w
#     - (h/r) (r sigma_r w_r)_r - (h/r^2) sigma_theta w_theta,theta
#     = - sum_i k_i w(r_i, theta_i) delta_i
#
# with both edges free, sigma = centrifugal (Lame, traction-free) + uniform edge tractions
# (sigma_r(a) = p_a, sigma_r(b) = p_b: dead loads). Radial shapes: free-free plate modes
# computed here by Ritz on CHEBYSHEV polynomials (the project uses Legendre), integrals by
# Gauss-Legendre of a different order; modal coordinates q_c, q_s per (n, s); structural
# damping zeta in the rotating frame. Nothing is taken from the project: only the physics.
# Zone edges are found here by a plain dense scan of the eigenvalues and bisection of
# every change, the brute-force way the project's zone finder must reproduce.


def _lame(
    r: np.ndarray, a: float, b: float, nu: float, rho: float, omega: float, p_a: float, p_b: float
) -> tuple[np.ndarray, np.ndarray]:
    """sigma_r, sigma_theta (Pa): rotation (free edges) plus edge tractions p_a, p_b."""
    c = (3.0 + nu) / 8.0 * rho * omega**2
    sr = c * (a * a + b * b - a * a * b * b / r**2 - r**2)
    st = c * (a * a + b * b + a * a * b * b / r**2 - (1.0 + 3.0 * nu) / (3.0 + nu) * r**2)
    # Edge loads: sigma_r = A - B/r^2, sigma_t = A + B/r^2 through (a, p_a) and (b, p_b).
    B = (p_b - p_a) * a * a * b * b / (b * b - a * a)
    A = p_b + B / b**2
    return sr + A - B / r**2, st + A + B / r**2


class ReferenceSpinningDisk:
    """Independent modal model of a spinning annular plate with point guides.

    Parameters
    ----------
    a, b, h : float
        Inner (spline) radius, outer radius and thickness (m).
    E, nu, rho : float
        Young's modulus (Pa), Poisson's ratio, density (kg/m^3).
    guides : sequence of (r_m, angle_deg, k_n_m, c_n_s_m)
        Space-fixed point springs and dashpots.
    N, S : int
        Nodal diameters 0..N and nodal circles 0..S kept.
    zeta : float
        Modal damping ratio (rotating frame).
    p_a, p_b : float
        Radial edge tractions at r = a and r = b (Pa, tension > 0).
    terms : int
        Chebyshev polynomials used for the radial Ritz problem.
    static_correction : bool
        Add, per guide, the static deflection of every mode left out (n up to
        ``correction_diameters``, all ``terms`` radial modes) under a unit load at the guide,
        mass-orthonormalised and orthogonal to the kept modes; every matrix is then the
        projection of that rich model's (modal truncation augmentation: the physics of the
        project's ``guide_static_correction``, built here from a dense rich model).
    """

    def __init__(
        self,
        a,
        b,
        h,
        E,
        nu,
        rho,
        guides,
        N,
        S,
        zeta=0.0,
        p_a=0.0,
        p_b=0.0,
        terms=20,
        static_correction=False,
        correction_diameters=40,
    ):
        from numpy.polynomial import chebyshev as cheb

        self.N, self.S = N, S
        D = E * h**3 / (12.0 * (1.0 - nu * nu))
        rho_h = rho * h
        x, wx = np.polynomial.legendre.leggauss(80)
        r = 0.5 * (b - a) * x + 0.5 * (a + b)
        w = 0.5 * (b - a) * wx * r  # int f r dr
        V = cheb.chebvander(x, terms - 1)
        dx = 2.0 / (b - a)
        eye = np.eye(terms)
        V1 = np.stack([cheb.chebval(x, cheb.chebder(eye[j], 1)) for j in range(terms)], 1) * dx
        V2 = np.stack([cheb.chebval(x, cheb.chebder(eye[j], 2)) for j in range(terms)], 1) * dx**2
        rr = r[:, None]
        sc_r, sc_t = _lame(r, a, b, nu, rho, 1.0, 0.0, 0.0)
        se_r, se_t = _lame(r, a, b, nu, rho, 0.0, p_a, p_b)
        self._blocks = []
        for n in range(N + 1):
            cn = 2.0 * np.pi if n == 0 else np.pi
            lap = V2 + V1 / rr - n * n * V / rr**2
            # Kirchhoff energy: (del^2 w)^2 - 2 (1-nu) [w_rr (w_r/r + w_tt/r^2) - (d/dr(w_t/r))^2]
            A1 = V1 / rr - n * n * V / rr**2
            tw = V1 / rr - V / rr**2
            ww = w[:, None]
            Kb = (lap * ww).T @ lap - (1 - nu) * ((V2 * ww).T @ A1 + (A1 * ww).T @ V2)
            Kb += 2 * (1 - nu) * n * n * (tw * ww).T @ tw
            Kb = D * cn * 0.5 * (Kb + Kb.T)
            Mb = rho_h * cn * (V * ww).T @ V
            lam2, vec = np.linalg.eigh(
                np.linalg.solve(np.linalg.cholesky(Mb), np.eye(terms))
                @ Kb
                @ np.linalg.solve(np.linalg.cholesky(Mb), np.eye(terms)).T
            )
            Linv = np.linalg.solve(np.linalg.cholesky(Mb), np.eye(terms))
            vec = Linv.T @ vec[:, : S + 1]
            lam2 = lam2[: S + 1]
            scale = np.sqrt(np.abs(lam2) * rho_h / D) * b * b
            lam2 = np.where(scale < 1e-2, 0.0, lam2)
            R, R1 = V @ vec, V1 @ vec

            def membrane(sr, st, R=R, R1=R1, n=n, cn=cn):
                Km = (R1 * (h * cn * w * sr)[:, None]).T @ R1
                Km += (R * (h * cn * w * st * n * n / r**2)[:, None]).T @ R
                return 0.5 * (Km + Km.T)

            self._blocks.append(
                dict(n=n, lam2=lam2, coef=vec, kc=membrane(sc_r, sc_t), ke=membrane(se_r, se_t))
            )
        self._cheb = (a, b, terms)
        # Modal coordinates: n = 0 (cos only), then cos and sin of n = 1..N.
        dofs = [(n, k) for n in range(N + 1) for k in ((0,) if n == 0 else (0, 1))]
        m = len(dofs) * (S + 1)
        self.size = m
        self.n_of = np.repeat([n for n, _ in dofs], S + 1)
        self.s_of = np.tile(np.arange(S + 1), len(dofs))
        self.K0 = np.zeros((m, m))
        self.Kc = np.zeros((m, m))
        self.T = np.zeros((m, m))
        lam2_all = np.zeros(m)
        for i, (n, k) in enumerate(dofs):
            sl = slice(i * (S + 1), (i + 1) * (S + 1))
            blk = self._blocks[n]
            lam2_all[sl] = blk["lam2"]
            self.K0[sl, sl] = np.diag(blk["lam2"]) + blk["ke"]
            self.Kc[sl, sl] = blk["kc"] - n * n * np.eye(S + 1)
            if k == 0 and n > 0:
                sl_s = slice((i + 1) * (S + 1), (i + 2) * (S + 1))
                self.T[sl, sl_s] = n * np.eye(S + 1)
                self.T[sl_s, sl] = -n * np.eye(S + 1)
        self.plate_omega2 = lam2_all
        self.Cm = np.diag(2.0 * zeta * np.sqrt(lam2_all))
        self.Ccirc = self.Cm @ self.T
        self._dofs = dofs
        self.Kg = np.zeros((m, m))
        self.Cg = np.zeros((m, m))
        for rg, ang, k, c in guides:
            phi = self.shape(rg, np.radians(ang), dofs)
            self.Kg += k * np.outer(phi, phi)
            self.Cg += c * np.outer(phi, phi)
        if static_correction and any(k > 0 or c > 0 for _, _, k, c in guides):
            rich = ReferenceSpinningDisk(
                a, b, h, E, nu, rho, guides, max(N, correction_diameters), terms - 1,
                zeta, p_a, p_b, terms,
            )  # fmt: skip
            kept = (rich.n_of <= N) & (rich.s_of <= S)
            # The rich coordinates are ordered (n, cos/sin, s) like these: the kept ones in
            # order are exactly this model's coordinates.
            retained = np.flatnonzero(kept)
            left_out = np.flatnonzero(~kept & (rich.plate_omega2 > 0))
            cols = []
            for rg, ang, k, c in guides:
                if k > 0 or c > 0:
                    phi = rich.shape(rg, np.radians(ang), rich._dofs)
                    col = np.zeros(rich.size)
                    col[left_out] = phi[left_out] / rich.plate_omega2[left_out]
                    cols.append(col)
            Q, R = np.linalg.qr(np.array(cols).T)
            Q = Q[:, np.abs(np.diag(R)) > 1e-10 * np.abs(np.diag(R)).max()]
            B = np.zeros((rich.size, retained.size + Q.shape[1]))
            B[retained, np.arange(retained.size)] = 1.0
            B[:, retained.size :] = Q

            def project(X):
                return B.T @ (X @ B)

            self.K0, self.Kc, self.T = project(rich.K0), project(rich.Kc), project(rich.T)
            self.Cm, self.Ccirc = project(rich.Cm), B.T @ (rich.Cm @ (rich.T @ B))
            self.Kg, self.Cg = project(rich.Kg), project(rich.Cg)
            self.size = B.shape[1]

    def shape(self, r, theta, dofs):
        from numpy.polynomial import chebyshev as cheb

        a, b, terms = self._cheb
        x = (2.0 * r - a - b) / (b - a)
        v = cheb.chebvander(np.array([x]), terms - 1)[0]
        out = []
        for n, k in dofs:
            R = v @ self._blocks[n]["coef"]
            out.append(R * (np.cos(n * theta) if k == 0 else np.sin(n * theta)))
        return np.concatenate(out)

    def stiffness(self, omega):
        """Full K(Omega) (with the circulatory part of rotating damping)."""
        return self.K0 + omega**2 * self.Kc + self.Kg + omega * self.Ccirc

    def eigenvalues(self, omega):
        """All eigenvalues (rad/s) of q'' + (2 Omega T + C) q' + K q = 0."""
        m = self.size
        A = np.zeros((2 * m, 2 * m))
        A[:m, m:] = np.eye(m)
        A[m:, :m] = -self.stiffness(omega)
        A[m:, m:] = -(2 * omega * self.T + self.Cm + self.Cg)
        return np.linalg.eigvals(A)

    def unstable(self, rpm, tol=1e-6, zero=1e-3):
        """(flutter, divergence): is any complex / real eigenvalue's sigma above tol?"""
        lam = self.eigenvalues(rpm * np.pi / 30.0)
        lam = lam[np.abs(lam) > zero]
        bad = lam.real > tol
        cplx = np.abs(lam.imag) > zero
        return bool(np.any(bad & cplx)), bool(np.any(bad & ~cplx))


def reference_unstable_intervals(disk, lo_rpm, hi_rpm, step_rpm=1.0, tol_rpm=0.01, **kw):
    """Intervals (rpm) where any complex (``flutter``) or real (``divergence``) eigenvalue
    of ``disk`` is unstable: a dense scan, each change bisected to ``tol_rpm``.

    Returns ``{"flutter": [(start, end), ...], "divergence": [...]}``; an interval that
    reaches ``lo_rpm`` / ``hi_rpm`` ends there.
    """
    xs = np.arange(lo_rpm, hi_rpm + 0.5 * step_rpm, step_rpm)
    xs[-1] = min(xs[-1], hi_rpm)
    states = [disk.unstable(float(x), **kw) for x in xs]
    out = {}
    for kind, i in (("flutter", 0), ("divergence", 1)):
        edges = []
        for (x0, s0), (x1, s1) in zip(
            zip(xs, states, strict=True), zip(xs[1:], states[1:], strict=True), strict=False
        ):
            if s0[i] != s1[i]:
                u, v = float(x0), float(x1)
                while v - u > tol_rpm:
                    m = 0.5 * (u + v)
                    if disk.unstable(m, **kw)[i] == s0[i]:
                        u = m
                    else:
                        v = m
                edges.append((0.5 * (u + v), s1[i]))
        ivs = []
        start = float(lo_rpm) if states[0][i] else None
        for x, up in edges:
            if up:
                start = x
            elif start is not None:
                ivs.append((start, x))
                start = None
        if start is not None:
            ivs.append((start, float(hi_rpm)))
        out[kind] = ivs
    return out
