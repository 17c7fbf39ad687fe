"""Free-free annular plate modes: the Galerkin basis of the spinning-disk model.

For every number of nodal diameters n the radial mode shapes R_ns(r) of the non-rotating
annular Kirchhoff plate with BOTH edges free are computed by the Ritz method on Legendre
polynomials in r (free edges are natural boundary conditions, so nothing is imposed).
Polynomials contain w = 1 (n = 0) and w = r (n = 1), so the rigid-body translation and
tilt come out of the basis as zero-frequency modes, not bolted on.

Each R_ns is mass-normalised: rho h c_n int R_ns^2 r dr = 1 with c_n = 2 pi (n = 0) or
pi (n >= 1), so the modal mass matrix of w = sum q R_ns(r) {cos, sin}(n theta) is I.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg
from numpy.polynomial import legendre

from ..errors import ConfigError
from .model import DiskModel

FloatArray = npt.NDArray[np.float64]

#: Gauss-Legendre points used for the radial integrals.
QUADRATURE_POINTS = 64
#: Nondimensional frequency lambda^2 below which a computed mode is a rigid-body mode.
RIGID_LAMBDA2 = 1e-2
#: Round-off allowed in the Ritz problem: the computed rigid-body omega^2 (exactly 0 in the
#: continuum and in the polynomial space) may reach this fraction of the lowest flexible
#: omega^2 of its n; beyond, the Legendre basis is too ill-conditioned and is refused.
RIGID_ROUNDOFF = 1e-7


@dataclass(frozen=True)
class RadialQuadrature:
    """Gauss-Legendre nodes ``r`` (m) and weights ``w`` on [a, b] (already times r)."""

    r: FloatArray
    w: FloatArray


def radial_quadrature(a: float, b: float, points: int = QUADRATURE_POINTS) -> RadialQuadrature:
    """Nodes and weights for int_a^b f(r) r dr."""
    x, wx = legendre.leggauss(points)
    r = 0.5 * (b - a) * x + 0.5 * (b + a)
    return RadialQuadrature(r=r, w=0.5 * (b - a) * wx * r)


class LegendreRadialBasis:
    """Legendre polynomials P_k(x), x = (2 r - a - b) / (b - a), and their r-derivatives."""

    def __init__(self, a: float, b: float, size: int) -> None:
        self.a, self.b, self.size = a, b, size
        scale = 2.0 / (b - a)
        eye = np.eye(size)
        # _derivative[d][:, j]: Legendre coefficients of d^d P_j / dr^d.
        self._derivative = [eye]
        for d in (1, 2):
            # legder along axis 0 differentiates every column P_j at once.
            der = np.zeros((size, size))
            der[: size - d] = legendre.legder(eye, d, axis=0)
            self._derivative.append(der * scale**d)

    def values(self, r: npt.ArrayLike, derivative: int = 0) -> FloatArray:
        """Matrix [len(r), size] of d^k P_j / dr^k at r (k = 0, 1, 2)."""
        x = (2.0 * np.atleast_1d(np.asarray(r, dtype=float)) - self.a - self.b) / (self.b - self.a)
        vander = np.asarray(legendre.legvander(x, self.size - 1), dtype=np.float64)
        return vander if derivative == 0 else vander @ self._derivative[derivative]


@dataclass(frozen=True)
class RadialModes:
    """Mass-normalised free-free radial modes of one nodal-diameter number n.

    ``coefficients[:, s]`` are the Legendre coefficients of R_ns; ``omega2[s]`` is
    omega_ns^2 (rad^2/s^2) of the non-rotating plate (0 for rigid-body modes).
    """

    n: int
    omega2: FloatArray
    coefficients: FloatArray


@dataclass(frozen=True)
class PlateBasis:
    """Free-free plate modes for n = 0..N, s = 0..S, with what assembly needs."""

    model: DiskModel
    radial: LegendreRadialBasis
    quadrature: RadialQuadrature
    modes: tuple[RadialModes, ...]
    #: Legendre values and first two r-derivatives at the quadrature nodes.
    tabulated: tuple[FloatArray, FloatArray, FloatArray]

    @property
    def nodal_diameters(self) -> int:
        return len(self.modes) - 1

    @property
    def nodal_circles(self) -> int:
        return self.modes[0].omega2.size - 1

    def shape(self, n: int, r: npt.ArrayLike, derivative: int = 0) -> FloatArray:
        """R_ns^(derivative)(r) for all s: array [len(r), S+1]."""
        return self.radial.values(r, derivative) @ self.modes[n].coefficients


def angular_factor(n: int) -> float:
    """int_0^{2 pi} cos^2(n theta) d theta."""
    return 2.0 * np.pi if n == 0 else np.pi


def bending_stiffness(
    P: FloatArray, P1: FloatArray, P2: FloatArray, r: FloatArray, w: FloatArray, n: int, nu: float
) -> FloatArray:
    """Bending energy bilinear form per unit D and c_n, in the Legendre basis."""
    rr = r[:, None]
    lap = P2 + P1 / rr - n * n * P / rr**2
    a_term = P1 / rr - n * n * P / rr**2
    twist = P1 / rr - P / rr**2
    ww = w[:, None]
    K = (lap * ww).T @ lap
    mixed = (P2 * ww).T @ a_term
    K -= (1.0 - nu) * (mixed + mixed.T - 2.0 * n * n * (twist * ww).T @ twist)
    return 0.5 * (K + K.T)


def membrane_stiffness(
    basis: PlateBasis, n: int, sigma_r: FloatArray, sigma_t: FloatArray
) -> FloatArray:
    """Modal stiffness of an in-plane stress field for nodal number n.

    ``sigma_r``, ``sigma_t`` (Pa) are given at ``basis.quadrature.r``. Returns the
    (S+1) x (S+1) matrix h c_n int (sigma_r R_i' R_j' + sigma_t n^2 R_i R_j / r^2) r dr.
    """
    q = basis.quadrature
    h = basis.model.geometry.thickness_m
    R = basis.tabulated[0] @ basis.modes[n].coefficients
    R1 = basis.tabulated[1] @ basis.modes[n].coefficients
    weight_r = (h * angular_factor(n) * q.w * sigma_r)[:, None]
    weight_t = (h * angular_factor(n) * q.w * sigma_t * n * n / q.r**2)[:, None]
    K = (R1 * weight_r).T @ R1 + (R * weight_t).T @ R
    return 0.5 * (K + K.T)


def build_basis(model: DiskModel) -> PlateBasis:
    """Compute the free-free plate modes of ``model`` (Ritz on Legendre polynomials)."""
    g = model.geometry
    disc = model.discretisation
    radial = LegendreRadialBasis(g.inner_radius_m, g.outer_radius_m, disc.radial_basis_size)
    q = radial_quadrature(g.inner_radius_m, g.outer_radius_m)
    P, P1, P2 = (radial.values(q.r, d) for d in (0, 1, 2))
    D, rho_h, nu = model.flexural_rigidity, model.mass_per_area, model.material.poisson_ratio
    modes = []
    for n in range(disc.nodal_diameters + 1):
        cn = angular_factor(n)
        K = D * cn * bending_stiffness(P, P1, P2, q.r, q.w, n, nu)
        M = rho_h * cn * (P * q.w[:, None]).T @ P
        M = 0.5 * (M + M.T)
        omega2, vecs = scipy.linalg.eigh(K, M, subset_by_index=(0, disc.nodal_circles + 1))
        if not (np.all(np.isfinite(omega2)) and np.all(np.isfinite(vecs))):
            raise ConfigError(
                "discretisation.radial_basis_size",
                disc.radial_basis_size,
                f"the free-plate Ritz problem (n = {n}) gave non-finite modes; use a smaller"
                " radial_basis_size",
            )
        if n <= 1:
            # The rigid-body mode (w = 1 or w = r) is in the polynomial space exactly: its
            # omega^2 is 0 but for round-off, which measures the basis' conditioning.
            drift = abs(float(omega2[0])) / float(omega2[1])
            if drift > RIGID_ROUNDOFF:
                raise ConfigError(
                    "discretisation.radial_basis_size",
                    disc.radial_basis_size,
                    f"the Legendre Ritz basis is ill-conditioned for this disk: round-off"
                    f" moves the rigid-body mode (n = {n}) by {drift:.1e} of the lowest"
                    f" flexible omega^2 (limit {RIGID_ROUNDOFF:g}); use a smaller"
                    " radial_basis_size (the default 18 converges the plate modes)",
                )
            omega2[0] = 0.0
            rigid = np.zeros(disc.radial_basis_size)
            rigid[0] = 1.0 if n == 0 else 0.5 * (g.outer_radius_m + g.inner_radius_m)
            if n == 1:
                rigid[1] = 0.5 * (g.outer_radius_m - g.inner_radius_m)
            vecs[:, 0] = rigid / np.sqrt(rigid @ M @ rigid)
        omega2, vecs = omega2[: disc.nodal_circles + 1], vecs[:, : disc.nodal_circles + 1]
        # Every flexible free-free mode has lambda^2 = omega b^2 sqrt(rho h / D) > 2.6 (the
        # thin-ring n = 2 limit); a smaller one is round-off of a rigid-body mode.
        lambda2 = np.sqrt(np.abs(omega2) * rho_h / D) * g.outer_radius_m**2
        omega2 = np.where(lambda2 < RIGID_LAMBDA2, 0.0, omega2)
        if np.any(omega2 < 0):
            raise ConfigError(
                "discretisation.radial_basis_size",
                disc.radial_basis_size,
                f"the free-plate Ritz problem (n = {n}) gave a negative omega^2; use a smaller"
                " radial_basis_size",
            )
        # Sign convention: R_ns(b) >= 0 so that labels and plots are reproducible.
        tip = radial.values(np.array([g.outer_radius_m])) @ vecs
        vecs = vecs * np.where(tip[0] < 0, -1.0, 1.0)
        modes.append(RadialModes(n=n, omega2=omega2, coefficients=vecs))
    return PlateBasis(
        model=model, radial=radial, quadrature=q, modes=tuple(modes), tabulated=(P, P1, P2)
    )
