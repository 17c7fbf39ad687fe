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

import dataclasses
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .basis import PlateBasis, build_basis
from .model import Discretisation, DiskModel, Guide

FloatArray = npt.NDArray[np.float64]

#: Nodal diameters of the rich space the correction vectors are made of.
STATIC_CORRECTION_DIAMETERS = 40
#: Radial modes per n of the rich space at most (the model's own limit on nodal circles).
RICH_CIRCLES = 20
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

    @property
    def count(self) -> int:
        return int(self.omega2.size)

    def radial_values(self, r: float, derivative: int = 0) -> FloatArray:
        """R_ns^(derivative)(r) of every rich mode: array [n, s]."""
        vander = self.rich.radial.values(np.array([r]), derivative)[0]
        return np.stack([vander @ modes.coefficients for modes in self.rich.modes])

    def values(self, r: float, theta: float, derivative: int = 0) -> FloatArray:
        """Each correction vector's deflection (or r-derivative) at (r, theta): [count]."""
        R = self.radial_values(r, derivative)
        n = np.arange(R.shape[0])[:, None]
        cos, sin = np.cos(n * theta), np.sin(n * theta)
        c = self.coefficients
        return np.einsum("ns,nsj->j", R * cos, c[:, 0]) + np.einsum("ns,nsj->j", R * sin, c[:, 1])


def correction_loads(guide: Guide) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Quadrature points (r, theta) and weights of a pad's load (imported late: system.py
    imports this module)."""
    from .system import pad_points

    return pad_points(guide)


def bases(model: DiskModel) -> tuple[PlateBasis, PlateBasis]:
    """The model's own plate modes (n <= N, s <= S, as :func:`.basis.build_basis` gives
    them) and the rich basis the correction vectors are made of: n = 0..max(N,
    STATIC_CORRECTION_DIAMETERS), every radial Ritz mode the radial basis size allows (up
    to the largest number of nodal circles a model may have), whose first modes ARE the
    model's own (the eigen-solver's round-off differs with the number of modes asked)."""
    d = model.discretisation
    own = build_basis(model)
    rich_disc = Discretisation(
        max(d.nodal_diameters, STATIC_CORRECTION_DIAMETERS),
        min(d.radial_basis_size - 4, RICH_CIRCLES),
        d.radial_basis_size,
        guide_static_correction=False,
    )
    rich = build_basis(dataclasses.replace(model, discretisation=rich_disc))
    keep = d.nodal_circles + 1
    modes = tuple(
        dataclasses.replace(
            m,
            omega2=np.concatenate([own.modes[m.n].omega2, m.omega2[keep:]]),
            coefficients=np.hstack([own.modes[m.n].coefficients, m.coefficients[:, keep:]]),
        )
        if m.n <= d.nodal_diameters
        else m
        for m in rich.modes
    )
    return own, dataclasses.replace(rich, modes=modes)


def static_correction(model: DiskModel, rich: PlateBasis) -> StaticCorrection | None:
    """The correction vectors of ``model``'s guide pads (None: no pad loads the plate)."""
    d = model.discretisation
    pads = [g for g in model.guides if g.stiffness_n_m > 0 or g.damping_n_s_m > 0]
    if not pads:
        return None
    n_rich = len(rich.modes)
    s_rich = rich.modes[0].omega2.size
    omega2 = np.stack([m.omega2 for m in rich.modes])  # [n, s]
    truncated = omega2 > 0
    truncated[: d.nodal_diameters + 1, : d.nodal_circles + 1] = False
    inv = np.where(truncated, 1.0 / np.where(omega2 > 0, omega2, 1.0), 0.0)
    n = np.arange(n_rich)[:, None]
    cols = []
    for g in pads:
        r, t, w = correction_loads(g)
        vander = rich.radial.values(r)  # [points, size]
        R = np.einsum("pk,nks->nps", vander, np.stack([m.coefficients for m in rich.modes]))
        load_c = np.einsum("nps,p,np->ns", R, w, np.cos(n * t[None, :]))
        load_s = np.einsum("nps,p,np->ns", R, w, np.sin(n * t[None, :]))
        load_s[0] = 0.0
        cols.append(np.stack([load_c * inv, load_s * inv], axis=1))  # [n, kind, s]
    C = np.stack(cols, axis=-1)  # [n, kind, s, pads]
    flat = C.reshape(-1, len(pads))
    gram = flat.T @ flat
    vals, vecs = np.linalg.eigh(gram)
    keep = vals > DEPENDENT_FRACTION * float(np.max(vals, initial=0.0))
    if not np.any(keep):
        return None
    Q = flat @ (vecs[:, keep] / np.sqrt(vals[keep]))  # mass-orthonormal
    w2 = np.repeat(omega2[:, None, :], 2, axis=1).reshape(-1)
    k_q = Q.T @ (w2[:, None] * Q)
    lam, U = np.linalg.eigh(0.5 * (k_q + k_q.T))
    Q = Q @ U
    # A sign convention, for reproducible vectors: the largest coordinate positive.
    big = np.argmax(np.abs(Q), axis=0)
    Q = Q * np.where(Q[big, np.arange(Q.shape[1])] < 0, -1.0, 1.0)
    coef = Q.reshape(n_rich, 2, s_rich, -1)
    return StaticCorrection(rich=rich, coefficients=coef, omega2=lam)


def project_blocks(
    corr: StaticCorrection, blocks: list[FloatArray], retained_circles: int, retained_n: int
) -> tuple[FloatArray, FloatArray]:
    """A matrix that is block-diagonal per n in the rich space (the same block X_n for cos
    and sin, not coupling them), projected: the retained-by-correction part
    [n <= N, kind, s <= S, j] and the correction-by-correction part [j, j']."""
    c = corr.coefficients
    cross = np.stack(
        [np.einsum("as,ksj->kaj", blocks[n][: retained_circles + 1], c[n]) for n in range(retained_n + 1)]
    )
    inner = sum(np.einsum("ksi,st,ktj->ij", c[n], blocks[n], c[n]) for n in range(len(blocks)))
    return cross, 0.5 * (inner + inner.T)


def project_diagonal(corr: StaticCorrection, diag: FloatArray) -> FloatArray:
    """sum over rich modes of diag[n, s] c_i c_j (a matrix diagonal in the rich space,
    equal for cos and sin)."""
    c = corr.coefficients
    return np.einsum("nksi,ns,nksj->ij", c, diag, c)


def project_rotation(corr: StaticCorrection, weight: FloatArray) -> FloatArray:
    """The theta-derivative-like coupling T[c, s] = n w, T[s, c] = -n w (weight w[n, s])
    between correction vectors."""
    c = corr.coefficients
    n = np.arange(c.shape[0])[:, None] * weight
    return np.einsum("nsi,ns,nsj->ij", c[:, 0], n, c[:, 1]) - np.einsum(
        "nsi,ns,nsj->ij", c[:, 1], n, c[:, 0]
    )
