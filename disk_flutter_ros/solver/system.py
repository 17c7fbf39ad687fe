"""Assembly of the spinning guided disk's modal matrices in the space-fixed frame.

With w(r, theta, t) = sum_ns R_ns(r) (q^c_ns cos n theta + q^s_ns sin n theta) and the
mass-normalised free-free modes of :mod:`.basis`, the equation of motion

    rho h (w_tt + 2 Omega w_t,theta + Omega^2 w_theta,theta) + D del^4 w
      - (h/r) (r sigma_r w_r)_r - (h/r^2) sigma_theta w_theta,theta = -sum guides

becomes  q'' + (G(Omega) + C(Omega)) q' + K(Omega) q = 0  with (M = I):

- G = 2 Omega T, with T the theta-derivative operator (skew: T[c,s] = n, T[s,c] = -n);
- K = Lambda + K_edge + K_pre + Omega^2 (K_cent - n^2 I) + K_guides + Omega C_modal T,
  where Lambda = diag(omega_ns^2) of the free-free plate, K_cent the centrifugal membrane
  stiffness per (rad/s)^2, K_edge the edge-load membrane stiffness, K_pre that of the
  thermal and tensioning eigenstrain stresses (:mod:`.prestress`);
- C = C_modal + C_guides. C_modal = diag(2 zeta omega_ns) acts on the rotating-frame
  velocity w_t + Omega w_theta (structural damping turns with the disk), which is where
  the circulatory term Omega C_modal T comes from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numpy.polynomial import legendre

from .basis import PlateBasis, angular_factor, build_basis, membrane_stiffness
from .model import DiskModel, Guide
from .prestress import eigenstrain_stress, knots
from .stress import centrifugal_stress, edge_load_stress

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Gauss points per direction used to integrate an area guide pad.
PAD_QUADRATURE_POINTS = 5


@dataclass(frozen=True)
class DofTable:
    """What each modal coordinate is: nodal diameters n, nodal circles s, 0=cos / 1=sin."""

    n: IntArray
    s: IntArray
    kind: IntArray

    @property
    def size(self) -> int:
        return int(self.n.size)


def _dof_table(N: int, S: int) -> DofTable:
    n, s, kind = [], [], []
    for nn in range(N + 1):
        for k in (0,) if nn == 0 else (0, 1):
            for ss in range(S + 1):
                n.append(nn)
                s.append(ss)
                kind.append(k)
    return DofTable(np.array(n), np.array(s), np.array(kind))


@dataclass(frozen=True)
class DiskSystem:
    """The assembled modal matrices of one disk model (all SI)."""

    model: DiskModel
    basis: PlateBasis
    dofs: DofTable
    plate_omega2: FloatArray  # omega_ns^2 of each dof, rad^2/s^2
    k_plate: FloatArray
    k_centrifugal: FloatArray  # per (rad/s)^2, includes nothing of -n^2
    k_edge_inner: FloatArray  # per Pa of inner traction
    k_edge_outer: FloatArray  # per Pa of outer traction
    k_prestress: FloatArray  # thermal + tensioning eigenstrain stresses (zero if none)
    n_squared: FloatArray  # diag(n^2)
    theta_derivative: FloatArray  # T
    c_modal: FloatArray
    k_guides: FloatArray
    c_guides: FloatArray

    @property
    def size(self) -> int:
        return self.dofs.size

    @property
    def k_edge(self) -> FloatArray:
        e = self.model.edge_loads
        return e.inner_traction_pa * self.k_edge_inner + e.outer_traction_pa * self.k_edge_outer

    def conservative_stiffness(self, omega: float, guided: bool = True) -> FloatArray:
        """Symmetric K_eff(Omega): plate + stresses - Omega^2 n^2 + (guides)."""
        K = self.k_plate + self.k_edge + self.k_prestress
        K = K + omega**2 * (self.k_centrifugal - self.n_squared)
        return K + self.k_guides if guided else K

    def stiffness(self, omega: float) -> FloatArray:
        """Full K(Omega), including the circulatory part of rotating damping."""
        return self.conservative_stiffness(omega) + omega * self.c_modal @ self.theta_derivative

    def gyroscopic(self, omega: float) -> FloatArray:
        return 2.0 * omega * self.theta_derivative

    def damping(self) -> FloatArray:
        return self.c_modal + self.c_guides

    def state_matrix(self, omega: float) -> FloatArray:
        """First-order form x' = A x, x = [q, q']."""
        m = self.size
        A = np.zeros((2 * m, 2 * m))
        A[:m, m:] = np.eye(m)
        A[m:, :m] = -self.stiffness(omega)
        A[m:, m:] = -(self.gyroscopic(omega) + self.damping())
        return A

    def shape_vector(self, r: float, theta: float, derivative: int = 0) -> FloatArray:
        """Value at (r, theta) of every basis function (or of its r-derivative)."""
        out = np.empty(self.size)
        for n in range(self.basis.nodal_diameters + 1):
            R = self.basis.shape(n, np.array([r]), derivative)[0]
            sel = self.dofs.n == n
            kinds = self.dofs.kind[sel]
            out[sel] = R[self.dofs.s[sel]] * np.where(
                kinds == 0, np.cos(n * theta), np.sin(n * theta)
            )
        return out

    def displacement(self, q: npt.ArrayLike, r: float, theta: float) -> complex:
        """w(r, theta) for modal coordinates q (real or complex)."""
        return complex(np.dot(self.shape_vector(r, theta), np.asarray(q)))


def pad_points(guide: Guide) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Quadrature points (r, theta) and weights summing to 1 over a guide pad's area."""
    if guide.is_point:
        return np.array([guide.radius_m]), np.array([guide.angle_rad]), np.array([1.0])
    x, w = legendre.leggauss(PAD_QUADRATURE_POINTS)
    dr = guide.radial_span_m / 2
    dt = np.radians(guide.angular_span_deg) / 2
    r = guide.radius_m + dr * x if dr > 0 else np.array([guide.radius_m])
    wr = w * r / np.sum(w * r) if dr > 0 else np.array([1.0])
    t = guide.angle_rad + dt * x if dt > 0 else np.array([guide.angle_rad])
    wt = w / np.sum(w) if dt > 0 else np.array([1.0])
    rr, tt = np.meshgrid(r, t, indexing="ij")
    return rr.ravel(), tt.ravel(), np.outer(wr, wt).ravel()


def _guide_matrices(sysm: DiskSystem) -> tuple[FloatArray, FloatArray]:
    m = sysm.size
    K = np.zeros((m, m))
    C = np.zeros((m, m))
    for g in sysm.model.guides:
        for r, t, w in zip(*pad_points(g), strict=True):
            phi = sysm.shape_vector(float(r), float(t))
            outer = w * np.outer(phi, phi)
            K += g.stiffness_n_m * outer
            C += g.damping_n_s_m * outer
    return K, C


#: Gauss points per segment between the eigenstrain's knots.
PRESTRESS_POINTS_PER_SEGMENT = 16


def _prestress_quadrature(
    model: DiskModel,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Gauss points r and weights w (for int f(r) r dr) segment by segment between the
    eigenstrain's knots (band edges, temperature radii), and the eigenstrain stresses
    sigma_r, sigma_theta there: the same for every nodal number.

    The stresses jump at a band's edges; one Gauss rule over the whole annulus would not
    see the jumps and, for example, give the rigid tilt a spurious stiffness (about 1e-4 of
    the flexible modes' on the default disk with one band); within a segment they are
    smooth and the rule is exact to round-off.
    """
    g = model.geometry
    a, b = g.inner_radius_m, g.outer_radius_m
    k = knots(a, b, model.thermal, model.tensioning)
    x, wx = legendre.leggauss(PRESTRESS_POINTS_PER_SEGMENT)
    lo, hi = k[:-1, None], k[1:, None]
    r = (0.5 * (hi - lo) * x + 0.5 * (hi + lo)).ravel()
    w = (0.5 * (hi - lo) * wx).ravel() * r
    sr, st = eigenstrain_stress(
        r, a, b, model.material.youngs_modulus_pa, model.thermal, model.tensioning
    )
    return r, w, sr, st


def _prestress_stiffness(
    basis: PlateBasis,
    n: int,
    h: float,
    quadrature: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
) -> FloatArray:
    """Membrane stiffness of the eigenstrain stresses for nodal number n, on the
    segment-wise rule of :func:`_prestress_quadrature`."""
    r, w, sr, st = quadrature
    R = basis.shape(n, r)
    R1 = basis.shape(n, r, 1)
    c = h * angular_factor(n)
    K = (R1 * (c * w * sr)[:, None]).T @ R1 + (R * (c * w * st * n * n / r**2)[:, None]).T @ R
    return 0.5 * (K + K.T)


def assemble(model: DiskModel, basis: PlateBasis | None = None) -> DiskSystem:
    """Assemble every modal matrix of ``model``."""
    basis = basis if basis is not None else build_basis(model)
    g, mat = model.geometry, model.material
    N, S = basis.nodal_diameters, basis.nodal_circles
    dofs = _dof_table(N, S)
    m = dofs.size
    a, b = g.inner_radius_m, g.outer_radius_m
    r = basis.quadrature.r
    sc = centrifugal_stress(r, a, b, mat.poisson_ratio, mat.density_kg_m3, 1.0)
    si = edge_load_stress(r, a, b, 1.0, 0.0)
    so = edge_load_stress(r, a, b, 0.0, 1.0)
    has_prestress = model.thermal is not None or bool(model.tensioning)
    pre_quadrature = _prestress_quadrature(model) if has_prestress else None

    omega2 = np.empty(m)
    keys = ("cent", "inner", "outer", "pre")
    blocks: dict[str, FloatArray] = {k: np.zeros((m, m)) for k in keys}
    T = np.zeros((m, m))
    for n in range(N + 1):
        kc = membrane_stiffness(basis, n, *sc)
        ki = membrane_stiffness(basis, n, *si)
        ko = membrane_stiffness(basis, n, *so)
        kp = (
            np.zeros_like(ko)
            if pre_quadrature is None
            else _prestress_stiffness(basis, n, g.thickness_m, pre_quadrature)
        )
        for kind in (0,) if n == 0 else (0, 1):
            idx = np.flatnonzero((dofs.n == n) & (dofs.kind == kind))
            omega2[idx] = basis.modes[n].omega2
            for key, mat_n in (("cent", kc), ("inner", ki), ("outer", ko), ("pre", kp)):
                blocks[key][np.ix_(idx, idx)] = mat_n
        if n > 0:
            ic = np.flatnonzero((dofs.n == n) & (dofs.kind == 0))
            is_ = np.flatnonzero((dofs.n == n) & (dofs.kind == 1))
            T[ic, is_] = n
            T[is_, ic] = -n
    zeta = model.damping.modal_damping_ratio
    partial = DiskSystem(
        model=model,
        basis=basis,
        dofs=dofs,
        plate_omega2=omega2,
        k_plate=np.diag(omega2),
        k_centrifugal=blocks["cent"],
        k_edge_inner=blocks["inner"],
        k_edge_outer=blocks["outer"],
        k_prestress=blocks["pre"],
        n_squared=np.diag(dofs.n.astype(float) ** 2),
        theta_derivative=T,
        c_modal=np.diag(2.0 * zeta * np.sqrt(omega2)),
        k_guides=np.zeros((m, m)),
        c_guides=np.zeros((m, m)),
    )
    kg, cg = _guide_matrices(partial)
    return DiskSystem(**{**partial.__dict__, "k_guides": kg, "c_guides": cg})
