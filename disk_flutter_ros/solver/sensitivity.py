"""Eigenvalue sensitivity to the in-plane edge loads, and the edge loads' rate of work.

Both after Mohammadpanah & Hutton, J. Vib. Acoust. 138(4) 2016.

Sensitivity: the stiffness is affine in the edge tractions p_a (inner) and p_b (outer),
K = ... + p_a K_a + p_b K_b, so with right and left eigenvectors x, y of the first-order
matrix A (A x = lambda x, y^H A = lambda y^H)

    d lambda / d p = y^H (dA/dp) x / (y^H x),   dA/dp = [[0, 0], [-K_p, 0]].

Rate of work: an edge traction p (Pa) on a plate of thickness h tilted by the slope w_r
has a lateral component p h w_r; its power on the lateral velocity w_t, over both edges
with outward normal sign (+1 at r = b, -1 at r = a), averaged over one period of a mode
w = Re(W e^{lambda t}) at t = 0, is

    P = 1/2 sum_edges n_out p h r_e int_0^{2 pi} Re(W_r conj(lambda W)) d theta.

P > 0 means the edge loads feed energy into the mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg

from ..errors import ConfigError
from ..threads import blas_limited
from .basis import angular_factor
from .system import DiskSystem

ComplexArray = npt.NDArray[np.complex128]

EDGES = ("inner", "outer")


@dataclass(frozen=True)
class EdgeSensitivity:
    """d lambda / d traction (rad/s per Pa) of every eigenvalue at one speed."""

    speed_rad_s: float
    eigenvalues: ComplexArray
    d_inner: ComplexArray
    d_outer: ComplexArray


def _edge_matrix(system: DiskSystem, edge: str) -> npt.NDArray[np.float64]:
    if edge == "inner":
        return system.k_edge_inner
    if edge == "outer":
        return system.k_edge_outer
    raise ConfigError("edge", edge, f"must be one of {EDGES}")


@blas_limited
def edge_load_sensitivity(system: DiskSystem, omega: float) -> EdgeSensitivity:
    """Sensitivities of all eigenvalues at speed ``omega`` (rad/s) to both edge tractions."""
    A = system.state_matrix(omega)
    lam, Y, X = scipy.linalg.eig(A, left=True, right=True)
    m = system.size
    denom = np.einsum("ij,ij->j", Y.conj(), X)
    out = {}
    for edge in EDGES:
        Kp = _edge_matrix(system, edge)
        # y^H dA x with dA = [[0, 0], [-Kp, 0]]: only the lower part of y, upper of x.
        num = -np.einsum("ij,ij->j", Y[m:].conj(), Kp @ X[:m])
        out[edge] = num / denom
    return EdgeSensitivity(omega, lam, out["inner"], out["outer"])


def edge_load_power(system: DiskSystem, eigenvalue: complex, q: ComplexArray) -> float:
    """Period-averaged rate of work (W) of the edge loads' lateral component on a mode.

    ``q`` are the modal coordinates of the mode shape (the upper half of a right
    eigenvector, in the solver's normalisation: modal amplitudes in sqrt(kg) m).
    """
    model = system.model
    g = model.geometry
    h = g.thickness_m
    total = 0.0
    for r_e, p, sign in (
        (g.inner_radius_m, model.edge_loads.inner_traction_pa, -1.0),
        (g.outer_radius_m, model.edge_loads.outer_traction_pa, 1.0),
    ):
        if p == 0.0:
            continue
        W, Wr = _fourier_coefficients(system, q, r_e)
        for n in range(W.shape[0]):
            for kind in (0,) if n == 0 else (0, 1):
                integral = angular_factor(n) * np.real(
                    Wr[n, kind] * np.conj(eigenvalue * W[n, kind])
                )
                total += 0.5 * sign * p * h * r_e * integral
    return float(total)


def _fourier_coefficients(
    system: DiskSystem, q: ComplexArray, r: float
) -> tuple[ComplexArray, ComplexArray]:
    """Coefficients [n, cos/sin] of w(r, theta) and of w_r(r, theta) for modal coordinates q
    (the guide pads' correction vectors included: their rich plate-mode coordinates)."""
    d = system.dofs
    corr = system.correction
    n_max = system.basis.nodal_diameters if corr is None else len(corr.rich.modes) - 1
    out = [np.zeros((n_max + 1, 2), dtype=complex) for _ in range(2)]
    for derivative in (0, 1):
        vander = system.basis.radial.values(np.array([r]), derivative)[0]
        for n in range(system.basis.nodal_diameters + 1):
            R = vander @ system.basis.modes[n].coefficients
            for kind in (0,) if n == 0 else (0, 1):
                sel = (d.n == n) & (d.kind == kind)
                out[derivative][n, kind] += np.dot(R[d.s[sel]], q[sel])
        if corr is not None:
            R_rich = corr.radial_values(r, derivative)  # [n, s]
            q_corr = q[~d.plate]
            out[derivative] += np.einsum("ns,nksj,j->nk", R_rich, corr.coefficients, q_corr)
    return out[0], out[1]
