"""Static correction vectors of the guide pads: what the truncated plate modes add.

A guide pad presses on the plate at a point (or a small area). The plate's compliance
there is the modal series sum_ns R_ns(r_g)^2 / omega_ns^2, which converges slowly in the
number of nodal diameters (terms fall off like n^-4 only, and guides a few degrees apart
couple strongly to n of 10-20): on the default disk, the guided critical speeds move
0.27 % and the edges of the zones of the guided translation 0.4 % from N = 8 to a basis of
every mode below 5 kHz. Adding, for each pad, the static deflection of the modes LEFT OUT
of the basis under that pad's load (modal truncation augmentation: the residual
flexibility of the truncated modes, as in component mode synthesis) captures that
compliance with one vector per pad; the zone frequencies are far below the truncated
modes, so their quasi-static response is what matters.

The vectors live in a rich plate-mode space (n = 0..STATIC_CORRECTION_DIAMETERS, every
radial Ritz mode of each n): each is orthogonal to the retained modes in mass and plate
stiffness, they are mass-orthonormal among themselves and diagonalise the plate stiffness,
so the extended Galerkin model keeps M = I. Every modal matrix of the extended basis is the
projection of the rich space's matrix (the rich matrices are block-diagonal per n, so no
rich matrix is ever formed); the guides act through the extended shape functions.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg

from .basis import (
    RIGID_LAMBDA2,
    LegendreRadialBasis,
    PlateBasis,
    RadialModes,
    RadialQuadrature,
    angular_factor,
    build_basis,
    radial_quadrature,
)
from .model import DiskModel, Guide

FloatArray = npt.NDArray[np.float64]

#: Nodal diameters of the rich space the correction vectors are made of.
STATIC_CORRECTION_DIAMETERS = 40
#: Legendre polynomials of the rich space's radial functions (at least the model's).
RICH_RADIAL_SIZE = 30
#: A correction direction whose Gram eigenvalue is below this fraction of the largest is
#: dependent on the others (two pads at one point) and dropped.
DEPENDENT_FRACTION = 1e-10


@dataclass(frozen=True)
class StaticCorrection:
    """The correction vectors of one basis, in the rich plate-mode space.

    ``rich``: free-free modes for n = 0..N_rich with S_rich + 1 radial modes each;
    ``coefficients[n, kind, s, j]``: vector j's coordinate on rich mode (n, s, cos/sin)
    (zero on the retained modes, and for n = 0, kind = 1); ``omega2[j]``: its plate
    stiffness (rad^2/s^2, the diagonal the vectors are rotated to).
    """

    rich: PlateBasis
    coefficients: FloatArray
    omega2: FloatArray
    #: Plate stiffness of the rich coordinates per n (see :class:`StaticBasis`).
    bending: tuple[FloatArray, ...] = ()

    @property
    def count(self) -> int:
        return int(self.omega2.size)

    def radial_values(self, r: float, derivative: int = 0) -> FloatArray:
        """R_ns^(derivative)(r) of every rich mode: array [n, s]."""
        vander = self.rich.radial.values(np.array([r]), derivative)[0]
        return np.matmul(vander, _stacked(self.rich))

    def values(self, r: float, theta: float, derivative: int = 0) -> FloatArray:
        """Each correction vector's deflection (or r-derivative) at (r, theta): [count]."""
        R = self.radial_values(r, derivative)
        n = np.arange(R.shape[0])[:, None]
        trig = np.stack([R * np.cos(n * theta), R * np.sin(n * theta)], axis=1)  # [n, kind, s]
        return trig.reshape(-1) @ self.coefficients.reshape(-1, self.count)


def correction_loads(guide: Guide) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Quadrature points (r, theta) and weights of a pad's load (imported late: system.py
    imports this module)."""
    from .system import pad_points

    return pad_points(guide)


def bases(model: DiskModel) -> tuple[PlateBasis, StaticBasis]:
    """The model's own plate modes (:func:`.basis.build_basis`) and the rich space the
    correction vectors are made of.

    The rich space: for n = 0..max(N, STATIC_CORRECTION_DIAMETERS), the Legendre
    polynomials up to degree RICH_RADIAL_SIZE - 1 (a pad's load is, per n, a ring load
    whose static deflection has a jump in its third derivative at the pad's radius:
    polynomials resolve it slowly, so more than the plate modes need). Its coordinates are
    the model's own modes of that n (exactly, so they stay the model's coordinates) and an
    M-orthonormal basis of their M-orthogonal complement that diagonalises the plate
    stiffness there (the modes left out). The plate stiffness of the whole space is kept
    per n (``bending``): the model's modes are Ritz modes of the smaller polynomial space,
    so they couple (slightly) to the complement.
    """
    d = model.discretisation
    own = build_basis(model)
    g, mat = model.geometry, model.material
    size = max(RICH_RADIAL_SIZE, d.radial_basis_size)
    space = _legendre_space(
        g.inner_radius_m,
        g.outer_radius_m,
        model.flexural_rigidity,
        model.mass_per_area,
        mat.poisson_ratio,
        size,
        max(d.nodal_diameters, STATIC_CORRECTION_DIAMETERS),
    )
    D, rho_h = model.flexural_rigidity, model.mass_per_area
    modes, bending = [], []
    for n in range(len(space.omega2)):
        if n > d.nodal_diameters:  # nothing kept: the Ritz modes of the whole space
            modes.append(RadialModes(n=n, omega2=space.omega2[n], coefficients=space.vectors[n]))
            bending.append(np.diag(space.omega2[n]))
            continue
        cn = angular_factor(n)
        K = D * cn * (space.B0 + n * n * space.B1 + n**4 * space.B2)
        L = np.sqrt(cn) * space.L1  # M = L L^T; x = L^T u has |x| = |u|_M
        R = np.zeros((size, d.nodal_circles + 1))
        R[: d.radial_basis_size] = own.modes[n].coefficients
        # The complement of the model's modes: orthonormal in x, back to coefficients.
        Qx, _ = np.linalg.qr(L.T @ R, mode="complete")
        Z = scipy.linalg.solve_triangular(L.T, Qx[:, R.shape[1] :], lower=False)
        KZ = Z.T @ K @ Z
        w2, Y = np.linalg.eigh(0.5 * (KZ + KZ.T))
        lambda2 = np.sqrt(np.abs(w2) * rho_h / D) * g.outer_radius_m**2
        w2 = np.where(lambda2 < RIGID_LAMBDA2, 0.0, w2)  # round-off of a rigid motion
        H = np.hstack([R, Z @ Y])
        omega2 = np.concatenate([own.modes[n].omega2, w2])
        modes.append(RadialModes(n=n, omega2=omega2, coefficients=H))
        KH = H.T @ K @ H
        bending.append(0.5 * (KH + KH.T))
    rich = PlateBasis(
        model=model,
        radial=space.radial,
        quadrature=space.quadrature,
        modes=tuple(modes),
        tabulated=space.tabulated,
    )
    return own, StaticBasis(rich, tuple(bending), d.nodal_diameters, d.nodal_circles)


@dataclass(frozen=True)
class _LegendreSpace:
    """What the rich space of one plate needs whatever is kept: the Legendre polynomials,
    their quadrature, the bending form's parts, the mass matrix' Cholesky factor (per unit
    c_n) and, for every n, the Ritz modes of the whole space (mass-normalised)."""

    radial: LegendreRadialBasis
    quadrature: RadialQuadrature
    tabulated: tuple[FloatArray, FloatArray, FloatArray]
    B0: FloatArray
    B1: FloatArray
    B2: FloatArray
    L1: FloatArray
    omega2: tuple[FloatArray, ...]
    vectors: tuple[FloatArray, ...]


@functools.lru_cache(maxsize=8)
def _legendre_space(
    a: float, b: float, D: float, rho_h: float, nu: float, size: int, diameters: int
) -> _LegendreSpace:
    """The :class:`_LegendreSpace` of a plate (cached: a map assembles the model and its
    richer convergence check, the simulator the model again, all on one plate)."""
    radial = LegendreRadialBasis(a, b, size)
    q = radial_quadrature(a, b)
    P, P1, P2 = (radial.values(q.r, k) for k in (0, 1, 2))
    B0, B1, B2 = _bending_parts(P, P1, P2, q.r, q.w, nu)
    M1 = rho_h * (P * q.w[:, None]).T @ P
    L1 = np.asarray(np.linalg.cholesky(0.5 * (M1 + M1.T)), dtype=np.float64)
    n = np.arange(diameters + 1, dtype=float)
    cn = np.where(n == 0, 2.0 * np.pi, np.pi)
    K = D * (B0[None] + (n * n)[:, None, None] * B1[None] + (n**4)[:, None, None] * B2[None])
    # Ritz modes of every n at once: x = L^T u, L^-1 K L^-T x = omega^2 x (c_n cancels).
    Linv = scipy.linalg.solve_triangular(L1, np.eye(size), lower=True)
    Kx = Linv[None] @ K @ Linv.T[None]
    w2, X = np.linalg.eigh(0.5 * (Kx + np.swapaxes(Kx, 1, 2)))
    U = (Linv.T[None] @ X) / np.sqrt(cn)[:, None, None]
    lambda2 = np.sqrt(np.abs(w2) * rho_h / D) * b**2
    w2 = np.asarray(np.where(lambda2 < RIGID_LAMBDA2, 0.0, w2), dtype=np.float64)
    for arr in (P, P1, P2, B0, B1, B2, L1, w2, U):
        arr.setflags(write=False)
    return _LegendreSpace(radial, q, (P, P1, P2), B0, B1, B2, L1, tuple(w2), tuple(U))


def _bending_parts(
    P: FloatArray, P1: FloatArray, P2: FloatArray, r: FloatArray, w: FloatArray, nu: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The bending form of :func:`.basis.bending_stiffness` as B0 + n^2 B1 + n^4 B2 (per
    unit D and c_n), so that every n costs a sum, not a quadrature."""
    rr, ww = r[:, None], w[:, None]
    L0 = P2 + P1 / rr
    L2 = P / rr**2
    A0 = P1 / rr
    tw = P1 / rr - P / rr**2

    def form(X: FloatArray, Y: FloatArray) -> FloatArray:
        return (X * ww).T @ Y

    B0 = form(L0, L0) - (1.0 - nu) * (form(P2, A0) + form(A0, P2))
    B1 = -(form(L0, L2) + form(L2, L0)) + (1.0 - nu) * (form(P2, L2) + form(L2, P2))
    B1 = B1 + 2.0 * (1.0 - nu) * form(tw, tw)
    B2 = form(L2, L2)
    return tuple(0.5 * (B + B.T) for B in (B0, B1, B2))  # type: ignore[return-value]


def _stacked(basis: PlateBasis) -> FloatArray:
    """Radial mode coefficients of every n of ``basis``: [n, size, s]."""
    return np.stack([m.coefficients for m in basis.modes])


def membrane_blocks(
    corr: StaticCorrection, sigma_r: FloatArray, sigma_t: FloatArray, h: float
) -> list[FloatArray]:
    """:func:`.basis.membrane_stiffness` of a stress field at the rich quadrature nodes, for
    every n of the rich space at once (the two forms in the Legendre polynomials first)."""
    rich = corr.rich
    q = rich.quadrature
    P, P1 = rich.tabulated[0], rich.tabulated[1]
    G_r = (P1 * (h * q.w * sigma_r)[:, None]).T @ P1
    G_t = (P * (h * q.w * sigma_t / q.r**2)[:, None]).T @ P
    C = _stacked(rich)  # [n, size, s]
    n = np.arange(C.shape[0], dtype=float)
    cn = np.where(n == 0, 2.0 * np.pi, np.pi)[:, None, None]
    Ct = np.swapaxes(C, 1, 2)
    K = cn * (Ct @ G_r[None] @ C + (n * n)[:, None, None] * (Ct @ G_t[None] @ C))
    return list(0.5 * (K + np.swapaxes(K, 1, 2)))


@dataclass(frozen=True)
class StaticBasis:
    """The rich space of :func:`bases`: ``plate`` its coordinates per n (the first
    ``circles + 1`` of n <= ``diameters`` are the model's own modes), ``bending[n]`` the
    plate stiffness in them (rad^2/s^2, per unit modal mass)."""

    plate: PlateBasis
    bending: tuple[FloatArray, ...]
    diameters: int
    circles: int


def static_correction(model: DiskModel, space: StaticBasis) -> StaticCorrection | None:
    """The correction vectors of ``model``'s guide pads (None: no pad loads the plate)."""
    pads = [g for g in model.guides if g.stiffness_n_m > 0 or g.damping_n_s_m > 0]
    if not pads:
        return None
    rich = space.plate
    n_rich = len(rich.modes)
    s_rich = rich.modes[0].omega2.size
    omega2 = np.stack([m.omega2 for m in rich.modes])  # [n, s]
    left_out = omega2 > 0
    left_out[: space.diameters + 1, : space.circles + 1] = False
    inv = np.where(left_out, 1.0 / np.where(omega2 > 0, omega2, 1.0), 0.0)
    n = np.arange(n_rich)[:, None]
    coefficients = _stacked(rich)  # [n, size, s]
    cols = []
    for g in pads:
        r, t, w = correction_loads(g)
        R = np.matmul(rich.radial.values(r), coefficients)  # [n, points, s]
        load_c = np.sum(R * (w * np.cos(n * t[None, :]))[:, :, None], axis=1)
        load_s = np.sum(R * (w * np.sin(n * t[None, :]))[:, :, None], axis=1)
        load_s[0] = 0.0
        # The static deflection of the left-out modes: each is K-orthogonal to the others.
        cols.append(np.stack([load_c * inv, load_s * inv], axis=1))  # [n, kind, s]
    C = np.stack(cols, axis=-1)  # [n, kind, s, pads]
    flat = C.reshape(-1, len(pads))
    gram = flat.T @ flat  # the rich coordinates are M-orthonormal
    vals, vecs = np.linalg.eigh(gram)
    keep = vals > DEPENDENT_FRACTION * float(np.max(vals, initial=0.0))
    if not np.any(keep):
        return None
    Q = (flat @ (vecs[:, keep] / np.sqrt(vals[keep]))).reshape(n_rich, 2, s_rich, -1)
    k_q = _inner(Q, space.bending)
    lam, U = np.linalg.eigh(0.5 * (k_q + k_q.T))
    Q = Q @ U
    # A sign convention, for reproducible vectors: the largest coordinate positive.
    flatq = Q.reshape(-1, Q.shape[-1])
    big = np.argmax(np.abs(flatq), axis=0)
    Q = Q * np.where(flatq[big, np.arange(flatq.shape[1])] < 0, -1.0, 1.0)
    return StaticCorrection(rich=rich, coefficients=Q, omega2=lam, bending=space.bending)


def _inner(c: FloatArray, blocks: list[FloatArray] | tuple[FloatArray, ...]) -> FloatArray:
    """sum over n and cos/sin of c[n, kind]^T X_n c[n, kind]: [count, count]."""
    X = np.stack(blocks)  # [n, s, s]
    Xc = np.matmul(X[:, None], c)  # [n, kind, s, j]
    return np.einsum("nksi,nksj->ij", c, Xc, optimize=True)


def project_blocks(
    corr: StaticCorrection,
    blocks: list[FloatArray] | tuple[FloatArray, ...],
    retained_circles: int,
    retained_n: int,
) -> tuple[FloatArray, FloatArray]:
    """A matrix that is block-diagonal per n in the rich space (the same block X_n for cos
    and sin, not coupling them), projected: the retained-by-correction part
    [n <= N, kind, s <= S, j] and the correction-by-correction part [j, j']."""
    c = corr.coefficients
    X = np.stack(blocks[: retained_n + 1])[:, None, : retained_circles + 1, :]
    cross = np.matmul(X, c[: retained_n + 1])  # [n, kind, s, j]
    inner = _inner(c, blocks)
    return cross, 0.5 * (inner + inner.T)


def project_diagonal(corr: StaticCorrection, diag: FloatArray) -> FloatArray:
    """sum over rich modes of diag[n, s] c_i c_j (a matrix diagonal in the rich space,
    equal for cos and sin)."""
    c = corr.coefficients
    flat = c.reshape(-1, corr.count)
    weight = np.broadcast_to(diag[:, None, :], c.shape[:3]).reshape(-1)
    return (flat * weight[:, None]).T @ flat


def project_rotation(corr: StaticCorrection, weight: FloatArray) -> FloatArray:
    """The theta-derivative-like coupling T[c, s] = n w, T[s, c] = -n w (weight w[n, s])
    between correction vectors."""
    c = corr.coefficients
    nw = (np.arange(c.shape[0])[:, None] * weight).reshape(-1)
    cos = c[:, 0].reshape(-1, corr.count)
    sin = c[:, 1].reshape(-1, corr.count)
    a = (cos * nw[:, None]).T @ sin
    return a - a.T
