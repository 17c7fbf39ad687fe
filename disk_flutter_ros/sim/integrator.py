"""Exact block integration of the spinning disk's linear modal dynamics.

Within a block the speed (and any cutting traction) is constant, so x' = A x + B u with
x = [q, q'] (M = I) is linear time-invariant. With A = V diag(lambda) V^-1 and modal
coordinates z = V^-1 x, each mode obeys z' = lambda z + (V^-1 B) u exactly, and with the
forcing held constant over each sample interval dt (zero-order hold):

    z[k+1] = p z[k] + g (V^-1 B) u[k],   p = exp(lambda dt),  g = (p - 1) / lambda.

This is the exact discretisation (no truncation error, only rounding). A block of L
samples is advanced in one vectorised step with the cumulative form

    z[k] = p^k (z[0] + sum_{i<k} p^-(i+1) c[i]),   c[i] = g (V^-1 B) u[i],

whose rounding error stays relative to z (the terms that grow as p^-i are multiplied
back by p^k); blocks are split so that |Re lambda| dt L <= ``MAX_EXPONENT``.

The state is real, so of each complex-conjugate pair only the member with positive
frequency is integrated and counted twice (``weight`` = 2): x = Re(V (weight z)). Real
eigenvalues have weight 1. Modes above a cut-off frequency are dropped from integration
and readout (their state is discarded when the basis changes), unless unstable.

The forces are held over several samples (see :class:`BlockPropagator`), which the
discretisation also treats exactly. Amplitude-dependent damping (the saturating
nonlinearity, see :func:`~disk_flutter_ros.sim.simulator.landau_decay_1_s`) enters as an
extra real decay rate d_j >= 0 per mode, constant over the block, applied exactly on the
hold-to-hold step (inside a hold it is neglected: relative error < d_j hold dt).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt
import scipy.linalg
from scipy.linalg import lapack

from ..errors import SolverError
from ..solver.system import DiskSystem

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

#: Largest |Re lambda| * dt * (samples per vectorised step): bounds exp() in the
#: cumulative form far from overflow.
MAX_EXPONENT = 50.0
_dgetrf = lapack.dgetrf
_dgecon = lapack.dgecon

#: Angles on the rim used to find a mode's peak rim displacement.
RIM_ANGLES = 72


def state_matrix(system: DiskSystem, omega_rad_s: float, traction_pa: float = 0.0) -> FloatArray:
    """A(Omega) of x' = A x with an extra outer-edge traction (K += traction * k_edge_outer)."""
    A = system.state_matrix(omega_rad_s)
    if traction_pa != 0.0:
        m = system.size
        A[m:, :m] -= traction_pa * system.k_edge_outer
    return A


def shape_matrix(system: DiskSystem, points: Sequence[tuple[float, float]]) -> FloatArray:
    """Rows: basis values at points (r_m, theta_rad); w = row . q, shape (len(points), m)."""
    if not points:
        return np.zeros((0, system.size))
    return np.array([system.shape_vector(float(r), float(t)) for r, t in points])


def rim_matrix(system: DiskSystem) -> FloatArray:
    """Basis values on ``RIM_ANGLES`` equally spaced rim points, shape (RIM_ANGLES, m)."""
    b = system.model.geometry.outer_radius_m
    theta = np.linspace(0.0, 2 * np.pi, RIM_ANGLES, endpoint=False)
    return shape_matrix(system, [(b, float(t)) for t in theta])


@dataclass(frozen=True)
class ModalBasis:
    """The kept eigenmodes of A at one speed, with their input, output and rim gains.

    Attributes
    ----------
    eigenvalues : complex array (k,)
        lambda = sigma + i omega, rad/s; omega >= 0.
    weight : float array (k,)
        2 for a complex mode (stands for its conjugate too), 1 for a real one.
    right : complex array (2m, k)
        Right eigenvectors (columns of V) of the kept modes.
    input_gain : complex array (k, n_in)
        V^-1 B for force inputs B = [0; shape rows^T] (N -> modal acceleration).
    output_gain : complex array (n_out, k)
        weight * C V[:m]: the readout is Re(output_gain @ z), m.
    rim_gain : float array (k,)
        weight * max over the rim of |phi(b, theta) . V[:m]|: peak rim displacement (m)
        per unit |z|.
    dropped : int
        Number of positive-frequency modes dropped by the cut-off.
    condition : float
        1-norm condition estimate of the real eigenvector basis R (LAPACK's estimate of
        ||R||_1 ||R^-1||_1 from its LU factors; within a factor 2 of V's).
    lu : (float array (2m, 2m), int array (2m,))
        LU factors (scipy.linalg.lu_factor form) of the real eigenvector basis R: the
        columns Re v, Im v of every complex mode (positive frequency) and v of every real
        one, all 2m physical modes including the dropped ones. V^-1 is applied through
        them, never formed: a real state x = R c has the modal coordinates
        z = (c_re - i (weight - 1) c_im) / weight (see :attr:`left`).
    columns : (int array (k,), int array (k,))
        The columns c_re, c_im of R of each kept mode (the same one for a real mode).
    """

    eigenvalues: ComplexArray
    weight: FloatArray
    right: ComplexArray
    input_gain: ComplexArray
    output_gain: ComplexArray
    rim_gain: FloatArray
    dropped: int
    condition: float
    lu: tuple[FloatArray, npt.NDArray[np.int32]]
    columns: tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]

    @property
    def size(self) -> int:
        return int(self.eigenvalues.size)

    @cached_property
    def left(self) -> ComplexArray:
        """The rows of V^-1 matching the kept modes, complex (k, 2m) (computed on demand)."""
        eye = np.eye(self.lu[0].shape[0])
        return self._combine(scipy.linalg.lu_solve(self.lu, eye, check_finite=False))

    def _combine(self, c: FloatArray) -> ComplexArray:
        """Modal coordinates (rows) of real coefficients c on R (rows)."""
        return _combine(c, self.columns, self.weight)

    def to_state(self, z: ComplexArray) -> FloatArray:
        """Physical state x = [q, q'] of modal coordinates z (real)."""
        return np.real(self.right @ (self.weight * z))

    def from_state(self, x: FloatArray) -> ComplexArray:
        """Modal coordinates of a physical state (projection on the kept modes)."""
        x = np.asarray(x, dtype=np.float64)
        return self._combine(scipy.linalg.lu_solve(self.lu, x, check_finite=False))

    def amplitudes_m(self, z: ComplexArray) -> FloatArray:
        """Peak rim displacement of each mode, m."""
        return self.rim_gain * np.abs(z)


def _combine(
    c: FloatArray, columns: tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]], weight: FloatArray
) -> ComplexArray:
    re, im = columns
    w = weight.reshape((-1,) + (1,) * (c.ndim - 1))
    out = c[re] - 1j * ((w - 1.0) * c[im])
    out /= w
    return out


def _real_product(shapes: FloatArray, V: ComplexArray) -> ComplexArray:
    """shapes @ V for real shapes and complex V (C-contiguous), in real arithmetic."""
    out = shapes @ V.view(np.float64)
    return out.view(np.complex128)


def modal_basis(
    A: FloatArray,
    input_shapes: FloatArray,
    output_shapes: FloatArray,
    rim_shapes: FloatArray,
    max_freq_hz: float,
) -> ModalBasis:
    """Eigen-decompose A and keep the modes up to ``max_freq_hz`` (and every unstable one).

    V^-1 is not formed: the real eigenvector basis (see :attr:`ModalBasis.lu`) is
    LU-factorised once, and V^-1 B (the input gains) and the condition estimate come from
    the factors.

    Parameters
    ----------
    A : (2m, 2m) real state matrix (not modified).
    input_shapes : (n_in, m) basis values at the force points.
    output_shapes : (n_out, m) basis values at the probe points.
    rim_shapes : (n_rim, m) basis values on the rim.
    max_freq_hz : float
        Modes with frequency above this (Hz) are dropped unless sigma > 0.
    """
    n = A.shape[0]
    m = n // 2
    try:
        # numpy's eig releases the GIL (scipy's does not), so a prefetch thread can run it
        # beside the integration; both are LAPACK's geev
        lam, V = np.linalg.eig(A)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"eigen-decomposition of the state matrix failed: {exc}") from exc
    lam = lam.astype(np.complex128, copy=False)  # real when every eigenvalue is real
    V = V.astype(np.complex128, copy=False)
    if not (np.all(np.isfinite(lam)) and np.all(np.isfinite(V))):
        raise SolverError("non-finite eigen-decomposition of the state matrix")
    # the real basis R: Re v, Im v of each positive-frequency mode, v of each real one
    pos, real = np.flatnonzero(lam.imag > 0.0), np.flatnonzero(lam.imag == 0.0)
    if 2 * pos.size + real.size != n:
        raise SolverError("eigenvalues of the real state matrix not in conjugate pairs")
    R = np.empty((n, n))
    R[:, : pos.size] = V[:, pos].real
    R[:, pos.size : 2 * pos.size] = V[:, pos].imag
    R[:, 2 * pos.size :] = V[:, real].real
    col_re = np.full(n, -1, dtype=np.intp)
    col_im = np.full(n, -1, dtype=np.intp)
    col_re[pos] = np.arange(pos.size)
    col_im[pos] = pos.size + np.arange(pos.size)
    col_re[real] = col_im[real] = 2 * pos.size + np.arange(real.size)
    lu, piv, info = _dgetrf(R)
    if info != 0:
        raise SolverError(f"singular eigenvector matrix (getrf info {info})")
    rcond, _ = _dgecon(lu, float(np.linalg.norm(R, 1)))
    B = np.zeros((n, input_shapes.shape[0]))
    B[m:] = input_shapes.T
    RB = scipy.linalg.lu_solve((lu, piv), B, check_finite=False)
    if not (rcond > 0 and np.all(np.isfinite(RB))):
        raise SolverError("non-finite eigen-decomposition of the state matrix")
    physical = lam.imag >= 0.0  # LAPACK returns real eigenvalues with imag exactly 0
    low = lam.imag <= 2 * np.pi * max_freq_hz
    keep = physical & (low | (lam.real > 0))
    dropped = int(np.count_nonzero(physical & ~keep))
    order = np.flatnonzero(keep)
    order = order[np.lexsort((lam.real[order], lam.imag[order]))]
    lam_k, Vk = lam[order], V[:, order]
    weight = np.where(lam_k.imag > 0, 2.0, 1.0)
    columns = (col_re[order], col_im[order])
    Vq = np.ascontiguousarray(Vk[:m])
    rim = (
        np.abs(_real_product(rim_shapes, Vq)).max(axis=0)
        if rim_shapes.size
        else np.zeros(lam_k.size)
    )
    return ModalBasis(
        eigenvalues=lam_k,
        weight=weight,
        right=Vk,
        input_gain=_combine(RB, columns, weight),
        output_gain=_real_product(output_shapes, Vq) * weight[None, :],
        rim_gain=weight * rim,
        dropped=dropped,
        condition=float(1.0 / rcond),
        lu=(lu, piv),
        columns=columns,
    )


@dataclass(frozen=True)
class _Tables:
    """Constants of the held-force discretisation of one basis (see BlockPropagator)."""

    grow: ComplexArray  # (chunk, k): P^(j+1)
    shrink: ComplexArray  # (chunk, k): P^-(j+1)
    hold_input: FloatArray  # (n_in, 2k): float view of ((P - 1) / lambda) V^-1 B, transposed
    readout_z: FloatArray  # (2k, n_out * hold): z_j (float view) -> samples of hold j
    readout_u: FloatArray  # (n_in, n_out * hold): u_j -> samples of hold j


class BlockPropagator:
    """Advances the modal coordinates of one :class:`ModalBasis` over blocks of samples.

    The forces are held for ``hold`` samples (zero-order hold at fs / hold), so the exact
    discretisation is applied at two levels: from hold start to hold start with
    P = exp(lambda hold dt) (vectorised cumulative form over the holds of a block), and
    from a hold start j to each sample r inside it with

        z[jH + r] = p^r z_j + ((p^r - 1) / lambda) V^-1 B u_j,   p = exp(lambda dt).

    The readout of every sample of a block is then two real matrix products,
    z_j -> Re(C p^r z_j) and u_j -> Re(C g_r V^-1 B) u_j, so the state is never formed at
    every sample. Chunks are limited so that |Re lambda| dt L <= ``MAX_EXPONENT``.

    Parameters
    ----------
    basis : ModalBasis
    dt_s : float
        Sample interval, s.
    hold : int
        Samples per force value (>= 1).
    max_holds : int
        Largest number of force values per block.
    """

    def __init__(self, basis: ModalBasis, dt_s: float, hold: int, max_holds: int) -> None:
        self.basis = basis
        self.dt_s = float(dt_s)
        self.hold = int(hold)
        sig = float(np.max(np.abs(basis.eigenvalues.real), initial=0.0))
        limit = int(MAX_EXPONENT / (sig * dt_s * hold)) if sig > 0 else max_holds
        self.chunk = max(1, min(int(max_holds), limit))
        self._tables = self._make_tables()
        self._steps_s = np.arange(1, self.chunk + 1) * (hold * self.dt_s)

    def _make_tables(self) -> _Tables:
        dt, H = self.dt_s, self.hold
        lam = self.basis.eigenvalues
        C, G = self.basis.output_gain, self.basis.input_gain  # (n_out, k), (k, n_in)
        n_out, k = C.shape
        r = np.arange(H)
        p_r = np.exp(np.outer(r * dt, lam))  # (H, k)
        g_r = _zoh_gain(lam, r * dt)  # (H, k)
        grow, shrink = _powers(lam * (H * dt), self.chunk)
        hold_input = _zoh_gain(lam, H * dt)[:, None] * G
        # column (p, r): sample r of a hold at probe p
        wz = (C[:, None, :] * p_r[None, :, :]).reshape(n_out * H, k).T  # (k, n_out H)
        readout_z = np.empty((2 * k, n_out * H))
        readout_z[0::2] = wz.real
        readout_z[1::2] = -wz.imag
        wu = np.einsum("pm,rm,mi->ipr", C, g_r, G).real.reshape(G.shape[1], n_out * H)
        return _Tables(
            grow=grow,
            shrink=shrink,
            hold_input=np.ascontiguousarray(hold_input.T).view(np.float64),
            readout_z=readout_z,
            readout_u=np.ascontiguousarray(wu),
        )

    def advance(
        self,
        z0: ComplexArray,
        forces: FloatArray,
        n_samples: int | None = None,
        decay_1_s: FloatArray | None = None,
    ) -> tuple[FloatArray, ComplexArray]:
        """Advance over J = forces.shape[0] held force values.

        Parameters
        ----------
        z0 : complex (k,)
            Modal coordinates at the first sample.
        forces : float (J, n_in)
            Forces (N), row j held over samples j*hold .. (j+1)*hold - 1.
        n_samples : int, optional
            Samples to produce, in ((J-1) hold, J hold]; default J * hold.
        decay_1_s : float (k,), optional
            Extra decay rate per mode (1/s) over this call (the amplitude-dependent
            damping, frozen over the block): the hold-to-hold step of the mode uses
            lambda - decay exactly; the readout inside a hold (< hold samples) and the
            held-force gain keep lambda, a relative error below decay * hold * dt.

        Returns
        -------
        y : float (n_out, n_samples)
            Readout at the sample times (sample 0 reads z0), m.
        z_end : complex (k,)
            Modal coordinates one sample after the last one.
        """
        J = forces.shape[0]
        H = self.hold
        n = J * H if n_samples is None else int(n_samples)
        t = self._tables
        sel: npt.NDArray[np.intp] | slice = slice(None)
        factor: FloatArray | None = None
        if decay_1_s is not None:
            idx = np.flatnonzero(decay_1_s)
            if idx.size:
                sel = idx if 4 * idx.size < decay_1_s.size else slice(None)
                # a decay beyond MAX_EXPONENT per chunk clamps the mode all the same, and
                # the bound keeps the cumulative form finite
                rate = np.minimum(decay_1_s[sel], MAX_EXPONENT / self._steps_s[-1])
                factor = np.exp(np.outer(self._steps_s, -rate))  # (chunk, |sel|)
        k = self.basis.size
        n_out = self.basis.output_gain.shape[0]
        # z at every hold start, and the end; rows 1.. first hold the increments per hold
        zs = np.empty((J + 1, k), dtype=np.complex128)
        zs[0] = z0
        np.matmul(forces, t.hold_input, out=zs[1:].view(np.float64))
        pos = 0
        while pos < J:
            m = min(self.chunk, J - pos)
            c = zs[pos + 1 : pos + m + 1]
            c *= t.shrink[:m]
            if factor is not None:
                c[:, sel] /= factor[:m]
            c[0] += zs[pos]  # z_(pos+i+1) = P^(i+1) (z_pos + sum_(l<=i) P^-(l+1) c_l)
            np.cumsum(c, axis=0, out=c)
            c *= t.grow[:m]
            if factor is not None:
                c[:, sel] *= factor[:m]
            pos += m
        y = zs[:J].view(np.float64) @ t.readout_z
        y += forces @ t.readout_u
        y = y.reshape(J, n_out, H).transpose(1, 0, 2).reshape(n_out, J * H)[:, :n]
        z_end = zs[J]
        if n < J * H:  # the state one sample after the last: inside the last hold
            r = n - (J - 1) * H
            lam = self.basis.eigenvalues
            z_end = np.exp(lam * (r * self.dt_s)) * zs[J - 1] + _zoh_gain(lam, r * self.dt_s) * (
                self.basis.input_gain @ forces[-1]
            )
        return np.ascontiguousarray(y), z_end.copy()


#: Rows of the power tables computed by exp directly; the others are products of two.
POWER_TILE = 16


def _powers(x: ComplexArray, count: int) -> tuple[ComplexArray, ComplexArray]:
    """exp((j + 1) x) and exp(-(j + 1) x) for j < count (rows), x (columns).

    Row j = POWER_TILE a + b is exp(POWER_TILE a x) exp((b + 1) x): a product of two exps,
    within a few ulps of the direct exp (whose argument alone carries (j + 1) ulps).
    """
    tile = min(POWER_TILE, count)
    tiles = -(-count // tile)
    b = np.arange(1, tile + 1)[:, None] * x  # (tile, k)
    a = (np.arange(tiles) * tile)[:, None] * x  # (tiles, k)
    out = []
    for sign in (1.0, -1.0):
        table = np.exp(sign * a)[:, None, :] * np.exp(sign * b)[None, :, :]
        out.append(table.reshape(tiles * tile, x.size)[:count])
    return out[0], out[1]


def _zoh_gain(lam: ComplexArray, t_s: npt.ArrayLike) -> ComplexArray:
    """(exp(lambda t) - 1) / lambda for every t (rows), lambda (columns); t if lambda t -> 0."""
    t = np.asarray(t_s, dtype=float)
    lt = np.multiply.outer(t, lam)
    small = np.abs(lt) < 1e-12
    safe = np.where(lam == 0, 1.0, lam)
    return np.where(small, t[..., None] * (1 + lt / 2), np.expm1(lt) / safe)
