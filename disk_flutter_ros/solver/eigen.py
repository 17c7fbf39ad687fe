"""Complex eigenvalues of the spinning guided disk at one speed, with labels.

Eigenvalues lambda = sigma + i omega (rad/s) of x' = A(Omega) x. Of every complex-conjugate
pair only the member with omega > 0 is kept (the physical frequency); real eigenvalues
(divergence, over-damped, rigid) are kept as they are.

Labels: the dominant free-plate mode (n, s) by modal participation; the wave type from
the travelling direction of the n-component (space-fixed frame): backward-travelling is
BW; above n Omega it is FW; forward-travelling below n Omega is RW (a backward wave
past its critical speed, carried forward by the rotation); a standing-like mixture
pinned by the guides is RW or BW by its Krein energy sign (omega^2 |q|^2 + q^H K q,
which the zone search also uses); n = 0 is ST (standing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg

from ..errors import SolverError
from ..vocabulary import Wave, mode_label
from .system import DiskSystem

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

#: |lambda| below this fraction of the largest plate frequency counts as a zero mode.
ZERO_MODE_FRACTION = 1e-6
#: Fraction of |v_n|^2 the travelling-direction measure must reach to call a wave.
TRAVEL_FRACTION = 0.2
#: Share of |q|^2 in flexible modes above which the label names a flexible mode.
FLEXIBLE_SHARE = 0.10


def rad_s_from_rpm(rpm: float) -> float:
    return float(rpm) * np.pi / 30.0


def rpm_from_rad_s(omega: float) -> float:
    return float(omega) * 30.0 / np.pi


def frequency_scale(system: DiskSystem) -> float:
    """Largest free-plate angular frequency (rad/s) of the plate modes: the scale for
    tolerances."""
    return float(np.sqrt(np.max(system.plate_omega2[system.dofs.plate])))


def zero_mode_tolerance(system: DiskSystem) -> float:
    return ZERO_MODE_FRACTION * frequency_scale(system)


def physical_eigenvalues(lam: ComplexArray, tol: float) -> npt.NDArray[np.bool_]:
    """Mask keeping one of each conjugate pair (omega > 0) and all real eigenvalues."""
    return (lam.imag > tol) | (np.abs(lam.imag) <= tol)


def eigenvalues(system: DiskSystem, omega: float) -> ComplexArray:
    """All eigenvalues (rad/s) of the first-order system at speed ``omega`` (rad/s)."""
    A = system.state_matrix(omega)
    try:
        return scipy.linalg.eigvals(A, overwrite_a=True, check_finite=False)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SolverError(f"eigenvalue solve failed at omega = {omega} rad/s: {exc}") from exc


#: Krylov steps of :func:`nearby_eigenvalues` at most (shift-invert Arnoldi, no restart),
#: and the steps after which convergence is checked.
NEARBY_MAX_STEPS = 40
NEARBY_CHECKS = (8, 12, 18, 26, 40)
#: A Ritz value of the shift-inverted operator is converged when its residual is below
#: this fraction of its magnitude (the eigenvalue is then good to about this fraction of
#: its distance to the target: well below the zone search's 1e-6 1/s).
NEARBY_RESIDUAL = 1e-9
#: A Ritz value beyond the radius that vouches for it (nearer ones come first) needs only
#: this much.
NEARBY_BEYOND_RESIDUAL = 1e-6


@dataclass(frozen=True)
class NearbyEigen:
    """Eigenvalues of the first-order system near a target, from :func:`nearby_eigenvalues`.

    ``eigenvalues`` (rad/s) lie within ``radius`` of ``target``. ``complete``: every
    Ritz value within the radius converged and a settled one lies beyond it
    (shift-invert Arnoldi finds the eigenvalues nearest the target first, so then none
    within the radius is missing); when False the caller must use :func:`eigenvalues`.
    """

    target: complex
    radius: float
    eigenvalues: ComplexArray
    complete: bool


def nearby_eigenvalues(
    system: DiskSystem, omega: float, target: complex, radius: float
) -> NearbyEigen:
    """Eigenvalues (rad/s) within ``radius`` of ``target`` at speed ``omega`` (rad/s).

    Shift-invert Arnoldi on the first-order system: (A - sigma I)^-1 applied through the
    quadratic pencil P = sigma^2 I + sigma (G + C) + K (size m, not 2 m), a few tens of
    Krylov steps from a fixed start vector (deterministic). A fraction of a dense
    :func:`eigenvalues` solve for a neighbourhood of the spectrum; the zone search uses it
    between the samples it keeps, which are always dense solves.
    """
    m = system.size
    sigma = complex(target)
    K = system.stiffness(omega)
    D = system.gyroscopic(omega) + system.damping()
    eye = np.eye(m)
    empty = NearbyEigen(sigma, radius, np.zeros(0, complex), False)
    # (A - sigma I)^-1 [u; v] = [q; u + sigma q], q = -P^-1 ((D + sigma I) u + v).
    getrf, getrs = scipy.linalg.get_lapack_funcs(("getrf", "getrs"), dtype=np.complex128)
    lu, piv, info = getrf(sigma * sigma * eye + sigma * D + K)
    if info != 0 or not np.all(np.isfinite(lu)):
        return empty  # the target is an eigenvalue: let the caller solve densely
    shifted = D + sigma * eye
    n = 2 * m
    steps = min(NEARBY_MAX_STEPS, n - 1)
    V = np.zeros((n, steps + 1), dtype=complex)
    Vc = np.zeros((steps + 1, n), dtype=complex)  # rows: conjugates of V's columns
    H = np.zeros((steps + 1, steps), dtype=complex)
    start = np.cos(np.arange(1, n + 1) * 0.7548776662) + 0.3 * np.sin(np.arange(n) * 1.3)
    V[:, 0] = start / np.linalg.norm(start)
    Vc[0] = V[:, 0].conj()
    checks = {k for k in NEARBY_CHECKS if k < steps} | {steps}
    for k in range(steps):
        x = V[:, k]
        q, _ = getrs(lu, piv, shifted @ x[:m] + x[m:])
        q = -q
        w = np.concatenate([q, x[:m] + sigma * q])
        h = Vc[: k + 1] @ w
        w -= V[:, : k + 1] @ h
        h2 = Vc[: k + 1] @ w  # classical Gram-Schmidt, twice (DGKS)
        w -= V[:, : k + 1] @ h2
        H[: k + 1, k] = h + h2
        beta = float(np.sqrt(np.vdot(w, w).real))
        H[k + 1, k] = beta
        breakdown = beta <= 1e-14 * float(np.abs(H[: k + 1, k]).max(initial=1e-300))
        if not breakdown:
            V[:, k + 1] = w / beta
            Vc[k + 1] = V[:, k + 1].conj()
        if k + 1 not in checks and not breakdown:
            continue
        size = k + 1
        nu, Y = np.linalg.eig(H[:size, :size])
        residual = beta * np.abs(Y[size - 1, :]) / np.linalg.norm(Y, axis=0)
        ok = np.isfinite(nu) & (np.abs(nu) > 0)
        scale = np.where(ok, np.abs(nu), 1.0)
        converged = ok & (residual <= NEARBY_RESIDUAL * scale)
        settled = ok & (residual <= NEARBY_BEYOND_RESIDUAL * scale)
        lam = sigma + 1.0 / np.where(ok, nu, np.inf)
        dist = np.where(ok, np.abs(lam - sigma), np.inf)
        inside = dist <= radius
        complete = bool(breakdown or (np.all(converged[inside]) and np.any(settled & ~inside)))
        if complete or size == steps:
            sel = np.flatnonzero(converged & inside)
            order = np.argsort(lam[sel].imag)
            found = np.asarray(lam[sel][order], dtype=np.complex128)
            return NearbyEigen(sigma, radius, found, complete)
    return empty


@dataclass(frozen=True)
class ModeSet:
    """Labelled eigen-solution at one speed.

    ``eigenvalues`` (rad/s) sorted by frequency; ``vectors[:, j]`` the modal-coordinate
    part q of the right eigenvector j, normalised to unit 2-norm; ``n``, ``s``, ``wave``
    the labels; ``energy`` the Krein energy sign (+1, -1, 0 for zero/real modes);
    ``zero_mode`` marks rigid-body motions left free (|lambda| ~ 0).
    """

    speed_rad_s: float
    eigenvalues: ComplexArray
    vectors: ComplexArray
    n: npt.NDArray[np.int64]
    s: npt.NDArray[np.int64]
    wave: tuple[Wave, ...]
    energy: npt.NDArray[np.int64]
    zero_mode: npt.NDArray[np.bool_]

    @property
    def speed_rpm(self) -> float:
        return rpm_from_rad_s(self.speed_rad_s)

    @property
    def freq_hz(self) -> FloatArray:
        return self.eigenvalues.imag / (2 * np.pi)

    @property
    def growth_rate_1_s(self) -> FloatArray:
        return self.eigenvalues.real

    def labels(self) -> list[str]:
        return [
            mode_label(w, int(n), int(s)) for w, n, s in zip(self.wave, self.n, self.s, strict=True)
        ]


def mode_shares(system: DiskSystem, Q: ComplexArray) -> npt.NDArray[np.float64]:
    """|q|^2 of each column of ``Q`` summed per plate mode (n, s): row ``n * (s_max+1) + s``
    (the guide pads' static correction vectors are not plate modes: left out)."""
    keys = system.dofs.plate_keys()
    plate = keys >= 0
    part = np.zeros((int(keys.max()) + 1, Q.shape[1]))
    np.add.at(part, keys[plate], np.abs(Q[plate]) ** 2)
    return part


def next_label(ms: ModeSet, system: DiskSystem, j: int) -> str:
    """Label of eigenvector ``j`` of ``ms`` by its strongest plate mode other than the one
    it is labelled with (for two guided mixtures that read as the same mode).

    The wave is ST for n = 0, FW above n Omega, else RW or BW by the Krein energy sign.
    """
    s_max = int(system.dofs.s.max())
    part = mode_shares(system, ms.vectors[:, [j]])[:, 0]
    part[int(ms.n[j]) * (s_max + 1) + int(ms.s[j])] = -1.0
    key = int(np.argmax(part))
    n, s = divmod(key, s_max + 1)
    return wave_label(ms, j, n, s)


def wave_label(ms: ModeSet, j: int, n: int, s: int) -> str:
    """Label of eigenvalue j read as plate mode (n, s): ST for n = 0, FW when it turns
    faster than n Omega, else BW or, with negative Krein energy, RW."""
    if n == 0:
        wave = Wave.ST
    elif ms.freq_hz[j] * 2 * np.pi > n * ms.speed_rad_s:
        wave = Wave.FW
    else:
        wave = Wave.RW if ms.energy[j] < 0 else Wave.BW
    return mode_label(wave, n, s)


def classify(
    system: DiskSystem, omega: float, lam: ComplexArray, Q: ComplexArray, tol: float
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], tuple[Wave, ...], npt.NDArray[np.int64]]:
    """Labels (n, s, wave, energy sign) of eigenpairs (columns of Q)."""
    d = system.dofs
    keys = d.plate_keys()
    nkeys = int(keys.max()) + 1
    part = mode_shares(system, Q)
    # Prefer the dominant flexible mode when it carries a real share of the motion: near a
    # guided critical speed a flexible wave borrows rigid-body motion to meet the guides,
    # and it is the flexible wave that the label should name.
    flexible_key = np.zeros(nkeys, dtype=bool)
    flexible_key[keys[(system.plate_omega2 > 0) & d.plate]] = True
    flex = np.where(flexible_key[:, None], part, 0.0)
    use_flex = flex.sum(axis=0) >= FLEXIBLE_SHARE * part.sum(axis=0)
    dom = np.where(use_flex, np.argmax(flex, axis=0), np.argmax(part, axis=0))
    n_lab = dom // (d.s.max() + 1)
    s_lab = dom % (d.s.max() + 1)
    K = system.conservative_stiffness(omega)
    w = lam.imag
    # Krein energy sign of oscillating modes: omega^2 |v|^2 + v^H K v (M = I).
    e = w * w * np.einsum("ij,ij->j", Q.conj(), Q).real
    e += np.einsum("ij,ij->j", Q.conj(), K @ Q).real
    energy = np.where(w > tol, np.where(e > 0, 1, -1), 0).astype(np.int64)
    # Travelling direction of the labelled n: sum_s Im(conj(q_c) q_s) (< 0 forward).
    pair = (d.kind == 0) & (d.n > 0)
    cos_idx = np.flatnonzero(pair)
    sin_idx = cos_idx + (d.s.max() + 1)
    same = d.n[cos_idx][:, None] == n_lab[None, :]
    c, sn = Q[cos_idx], Q[sin_idx]
    travel = np.sum(np.where(same, np.imag(np.conj(c) * sn), 0.0), axis=0)
    norm = np.sum(np.where(same, np.abs(c) ** 2 + np.abs(sn) ** 2, 0.0), axis=0)
    clear = np.abs(travel) >= TRAVEL_FRACTION * norm / 2
    waves = []
    for j in range(Q.shape[1]):
        if n_lab[j] == 0 or w[j] <= tol or omega == 0.0:
            waves.append(Wave.ST)
        elif clear[j] and travel[j] > 0:
            waves.append(Wave.BW)
        elif w[j] > n_lab[j] * omega:
            # Above n Omega only a forward wave lives (rotating-frame frequency > 0).
            waves.append(Wave.FW)
        elif clear[j]:
            # Forward-travelling in space below n Omega: a backward wave carried forward by
            # the rotation, the reflected wave.
            waves.append(Wave.RW)
        else:
            # A standing-like mixture the guides pin: the Krein energy sign tells.
            waves.append(Wave.RW if energy[j] < 0 else Wave.BW)
    return n_lab.astype(np.int64), s_lab.astype(np.int64), tuple(waves), energy


def _physical_right_eigenpairs(
    A: FloatArray, m: int, tol: float, omega: float
) -> tuple[ComplexArray, ComplexArray]:
    """The physical eigenvalues of the real matrix A (see :func:`physical_eigenvalues`) and
    the first ``m`` rows of their right eigenvectors. LAPACK's geev, as
    scipy.linalg.eig calls it, but only the kept vectors are made complex (LAPACK packs a
    conjugate pair's vector as real and imaginary parts in two columns)."""
    geev, geev_lwork = scipy.linalg.get_lapack_funcs(("geev", "geev_lwork"), (A,))
    work, info = geev_lwork(A.shape[0], compute_vl=0, compute_vr=1)
    if info != 0:
        raise SolverError(f"eigen solve failed at omega = {omega} rad/s (workspace query)")
    wr, wi, _, vr, info = geev(
        A, lwork=max(int(np.real(work)), 1), compute_vl=0, compute_vr=1, overwrite_a=1
    )
    if info != 0:
        raise SolverError(f"eigen solve failed at omega = {omega} rad/s (geev info {info})")
    lam = wr + 1j * wi
    if not np.all(np.isfinite(lam)):
        raise SolverError(f"non-finite eigenvalues at omega = {omega} rad/s")
    keep = np.flatnonzero(physical_eigenvalues(lam, tol))
    X = vr[:m, keep].astype(complex)
    first = wi[keep] > 0  # first of a pair: (re, im) in columns j, j + 1
    second = wi[keep] < 0  # second: the conjugate of columns j - 1, j
    X[:, first] += 1j * vr[:m, keep[first] + 1]
    X[:, second] = vr[:m, keep[second] - 1] - 1j * vr[:m, keep[second]]
    return lam[keep], X


def mode_set(system: DiskSystem, omega: float) -> ModeSet:
    """Eigenvalues, eigenvectors and labels at speed ``omega`` (rad/s)."""
    A = system.state_matrix(omega)
    tol = zero_mode_tolerance(system)
    lam, X = _physical_right_eigenpairs(A, system.size, tol, omega)
    order = np.lexsort((lam.real, lam.imag))
    lam, X = lam[order], X[:, order]
    X = X / np.linalg.norm(X, axis=0, keepdims=True)
    n, s, wave, energy = classify(system, omega, lam, X, tol)
    return ModeSet(
        speed_rad_s=float(omega),
        eigenvalues=lam,
        vectors=X,
        n=n,
        s=s,
        wave=wave,
        energy=energy,
        zero_mode=np.abs(lam) <= tol,
    )
