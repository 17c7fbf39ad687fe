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

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from numpy.polynomial import legendre

from .basis import PlateBasis, angular_factor, build_basis, membrane_stiffness
from .correction import (
    StaticCorrection,
    bases,
    membrane_blocks,
    project_blocks,
    project_diagonal,
    project_rotation,
    static_correction,
)
from .model import DiskModel, Guide, TensioningBand, Thermal
from .prestress import eigenstrain_stress, knots
from .stress import centrifugal_stress, edge_load_stress

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Gauss points per direction used to integrate an area guide pad.
PAD_QUADRATURE_POINTS = 5


#: ``DofTable.kind`` of a guide pad's static correction vector (n = s = -1).
CORRECTION = 2


@dataclass(frozen=True)
class DofTable:
    """What each modal coordinate is: nodal diameters n, nodal circles s, 0=cos / 1=sin, or
    CORRECTION for a guide pad's static correction vector (n = s = -1, after the plate
    modes)."""

    n: IntArray
    s: IntArray
    kind: IntArray

    @property
    def size(self) -> int:
        return int(self.n.size)

    @property
    def plate(self) -> npt.NDArray[np.bool_]:
        """Mask of the plate-mode coordinates (not correction vectors)."""
        return self.kind != CORRECTION

    def plate_keys(self) -> IntArray:
        """n (S + 1) + s of each plate-mode coordinate (S the largest s); -1 for a
        correction vector."""
        s_max = int(self.s.max())
        return np.where(self.plate, self.n * (s_max + 1) + self.s, -1)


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
    #: Circulatory stiffness of rotating damping per rad/s (C_modal T, projected).
    k_circulatory: FloatArray | None = None
    #: The guide pads' static correction vectors (None: plate modes only).
    correction: StaticCorrection | None = None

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

    @property
    def circulatory(self) -> FloatArray:
        """Circulatory stiffness of rotating damping per rad/s of speed (C_modal T, projected
        with the correction vectors): Omega times it enters K."""
        if self.k_circulatory is not None:
            return self.k_circulatory
        return self.c_modal @ self.theta_derivative

    def stiffness(self, omega: float) -> FloatArray:
        """Full K(Omega), including the circulatory part of rotating damping."""
        return self.conservative_stiffness(omega) + omega * self.circulatory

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
        vander = self.basis.radial.values(np.array([r]), derivative)[0]
        for n in range(self.basis.nodal_diameters + 1):
            R = vander @ self.basis.modes[n].coefficients
            sel = (self.dofs.n == n) & self.dofs.plate
            kinds = self.dofs.kind[sel]
            out[sel] = R[self.dofs.s[sel]] * np.where(
                kinds == 0, np.cos(n * theta), np.sin(n * theta)
            )
        if self.correction is not None:
            out[~self.dofs.plate] = self.correction.values(r, theta, derivative)
        return out

    def displacement(self, q: npt.ArrayLike, r: float, theta: float) -> complex:
        """w(r, theta) for modal coordinates q (real or complex)."""
        return complex(np.dot(self.shape_vector(r, theta), np.asarray(q)))


def plate_modes_only(system: DiskSystem) -> DiskSystem:
    """``system`` restricted to its plate modes (the guide pads' correction vectors dropped,
    guides kept): what the disk without guides needs, axisymmetric like the disk."""
    if system.correction is None:
        return system
    idx = np.flatnonzero(system.dofs.plate)
    ix = np.ix_(idx, idx)
    parts: dict[str, Any] = {}
    for name, value in system.__dict__.items():
        if isinstance(value, np.ndarray):
            parts[name] = value[ix] if value.ndim == 2 else value[idx]
        else:
            parts[name] = value
    d = system.dofs
    parts["dofs"] = DofTable(d.n[idx], d.s[idx], d.kind[idx])
    parts["correction"] = None
    return DiskSystem(**parts)


def prestress_stiffness(
    system: DiskSystem, thermal: Thermal | None, tensioning: tuple[TensioningBand, ...]
) -> FloatArray:
    """K_pre of ``system``'s disk with another eigenstrain (a thermal profile, rolled
    bands) in ``system``'s coordinates. The guides are kept: the guide pads' correction
    vectors depend on them (not on any stress), so the coordinates are the same."""
    model = dataclasses.replace(system.model, thermal=thermal, tensioning=tensioning)
    return assemble(model, basis=system.basis).k_prestress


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
    """Assemble every modal matrix of ``model``.

    ``basis``: the plate modes to use (default: computed); with the guide pads' static
    correction on (and a pad loading the plate) the modes and the correction vectors come
    from :func:`.correction.bases` and ``basis`` is ignored.
    """
    corr = None
    if model.discretisation.guide_static_correction and any(
        g.stiffness_n_m > 0 or g.damping_n_s_m > 0 for g in model.guides
    ):
        own, space = bases(model)
        corr = static_correction(model, space)
        if corr is not None:
            basis = own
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
    c_modal = np.diag(2.0 * zeta * np.sqrt(omega2))
    parts: dict[str, Any] = {
        "dofs": dofs,
        "plate_omega2": omega2,
        "k_plate": np.diag(omega2),
        "k_centrifugal": blocks["cent"],
        "k_edge_inner": blocks["inner"],
        "k_edge_outer": blocks["outer"],
        "k_prestress": blocks["pre"],
        "n_squared": np.diag(dofs.n.astype(float) ** 2),
        "theta_derivative": T,
        "c_modal": c_modal,
        "k_circulatory": c_modal @ T,
    }
    if corr is not None:
        parts = _with_correction(
            parts, corr, (sc, si, so), pre_quadrature, zeta, g.thickness_m, N, S
        )
    size = parts["dofs"].size
    partial = DiskSystem(
        model=model,
        basis=basis,
        k_guides=np.zeros((size, size)),
        c_guides=np.zeros((size, size)),
        correction=corr,
        **parts,
    )
    kg, cg = _guide_matrices(partial)
    return DiskSystem(**{**partial.__dict__, "k_guides": kg, "c_guides": cg})


def _with_correction(
    parts: dict[str, Any],
    corr: StaticCorrection,
    stresses: tuple[tuple[FloatArray, FloatArray], ...],
    pre_quadrature: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None,
    zeta: float,
    h: float,
    N: int,
    S: int,
) -> dict[str, Any]:
    """The plate-mode matrices extended by the correction vectors: each the projection of
    the rich space's matrix (block-diagonal per n there, so projected block by block)."""
    rich = corr.rich
    dofs: DofTable = parts["dofs"]
    m, p = dofs.size, corr.count
    size = m + p
    grow = np.zeros((size, size))
    out = dict(parts)

    def extend(plate: FloatArray, cross: FloatArray | None, inner: FloatArray) -> FloatArray:
        X = grow.copy()
        X[:m, :m] = plate
        X[m:, m:] = inner
        if cross is not None:
            for n in range(N + 1):
                for kind in (0,) if n == 0 else (0, 1):
                    idx = np.flatnonzero((dofs.n == n) & (dofs.kind == kind))
                    X[idx, m:] = cross[n, kind]
                    X[m:, idx] = cross[n, kind].T
        return X

    sc, si, so = stresses
    n_rich = len(rich.modes)
    for key, stress in (("k_centrifugal", sc), ("k_edge_inner", si), ("k_edge_outer", so)):
        rich_blocks = membrane_blocks(corr, *stress, h)
        cross, inner = project_blocks(corr, rich_blocks, S, N)
        out[key] = extend(parts[key], cross, inner)
    if pre_quadrature is None:
        out["k_prestress"] = extend(parts["k_prestress"], None, np.zeros((p, p)))
    else:
        rich_blocks = [_prestress_stiffness(rich, n, h, pre_quadrature) for n in range(n_rich)]
        cross, inner = project_blocks(corr, rich_blocks, S, N)
        out["k_prestress"] = extend(parts["k_prestress"], cross, inner)
    omega2_rich = np.stack([mo.omega2 for mo in rich.modes])
    n2 = np.arange(n_rich, dtype=float)[:, None] ** 2 * np.ones_like(omega2_rich)
    damping = 2.0 * zeta * np.sqrt(omega2_rich)
    ones = np.ones_like(omega2_rich)
    out["plate_omega2"] = np.concatenate([parts["plate_omega2"], corr.omega2])
    # The plate modes are Ritz modes of fewer polynomials than the rich space: they couple
    # (slightly) to the correction vectors through the plate stiffness.
    cross, _ = project_blocks(corr, list(corr.bending), S, N)
    out["k_plate"] = extend(parts["k_plate"], cross, np.diag(corr.omega2))
    out["n_squared"] = extend(parts["n_squared"], None, project_diagonal(corr, n2))
    out["theta_derivative"] = extend(parts["theta_derivative"], None, project_rotation(corr, ones))
    out["c_modal"] = extend(parts["c_modal"], None, project_diagonal(corr, damping))
    out["k_circulatory"] = extend(parts["k_circulatory"], None, project_rotation(corr, damping))
    out["dofs"] = DofTable(
        np.concatenate([dofs.n, np.full(p, -1)]),
        np.concatenate([dofs.s, np.full(p, -1)]),
        np.concatenate([dofs.kind, np.full(p, CORRECTION)]),
    )
    return out
