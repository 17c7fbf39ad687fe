"""Critical speeds and the Rayleigh interlacing bound (2018 paper).

A critical speed is where a backward wave's space-fixed frequency reaches zero: the
zero-frequency condition K_eff(Omega) q = 0 with the symmetric space-fixed stiffness

    K_eff(Omega) = K0 + Omega^2 (K_cent - n^2 I),   K0 = plate + edge loads (+ guides).

Being affine in Omega^2, the critical speeds are exactly the real positive roots mu =
Omega^2 of the generalised eigenproblem K0 v = mu (n^2 I - K_cent) v: no sweep, no grid.
Rigid-body motions that the guides leave free make the pencil singular (K_eff q = 0 at
every speed); they are projected out first and reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg

from .eigen import rpm_from_rad_s
from .system import DiskSystem, plate_modes_only

FloatArray = npt.NDArray[np.float64]

#: A guide-stiffness eigenvalue below this fraction of the largest counts as zero.
RANK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class CriticalSpeed:
    """One critical speed: the dominant free-plate mode (n, s) and the speed."""

    n: int
    s: int
    speed_rad_s: float

    @property
    def rpm(self) -> float:
        return rpm_from_rad_s(self.speed_rad_s)

    def to_dict(self) -> dict[str, float | int]:
        # speed_rad_s too: rpm -> rad/s is not exact in floating point, and a map read back
        # must have the critical speeds it was written with.
        return {"n": self.n, "s": self.s, "rpm": self.rpm, "speed_rad_s": self.speed_rad_s}


def rigid_dofs(system: DiskSystem) -> npt.NDArray[np.int64]:
    """Indices of the rigid-body modal coordinates (zero free-plate frequency)."""
    return np.flatnonzero(system.plate_omega2 == 0.0)


def free_rigid_motions(system: DiskSystem, guided: bool = True) -> FloatArray:
    """Columns: orthonormal rigid-body motions (modal coordinates) with zero stiffness at
    EVERY speed: z on the rigid-body coordinates with K_eff(0) z = 0 and
    (n^2 I - K_cent) z = 0, so K_eff(Omega) z = 0 for all Omega.

    Decided from the stiffness, not from the label: the guides restrain rigid motions,
    and so do dead edge tractions (they load the tilt: omega^2 = 4 A / (rho (a^2 + b^2)),
    A = (sigma_b b^2 - sigma_a a^2) / (b^2 - a^2), positive or negative), whereas
    rotation alone leaves the tilt free in the space-fixed frame (K_cent = n^2 on it).
    ``guided=False`` ignores the guides (and the guide pads' correction vectors).
    """
    if not guided:
        system = plate_modes_only(system)
    idx = rigid_dofs(system)
    out = np.zeros((system.size, 0))
    if idx.size == 0:
        return out
    K0 = system.conservative_stiffness(0.0, guided=guided)
    B = system.n_squared - system.k_centrifugal
    stack = np.vstack([K0[:, idx], B[:, idx]])
    scale = max(float(np.max(np.abs(system.k_guides), initial=0.0)), 1.0)
    scale = max(scale, float(np.max(np.abs(B[:, idx]), initial=0.0)))
    # Rigid coordinates' own stiffness is what decides; compare with the plate's scale.
    _, sv, vt = np.linalg.svd(stack, full_matrices=True)
    ref = max(scale, float(np.max(system.plate_omega2, initial=1.0)) * 1e-6)
    null = vt[np.concatenate([sv, np.zeros(idx.size - sv.size)]) <= RANK_TOLERANCE * ref].T
    out = np.zeros((system.size, null.shape[1]))
    out[idx, :] = null
    return out


def loaded_rigid_motions(system: DiskSystem) -> list[tuple[str, float]]:
    """Rigid-body motions that the edge loads (dead tractions) give a stiffness: each with
    its omega^2 (rad^2/s^2; negative = statically unstable without guides) as the
    Rayleigh quotient z^T K_edge z of the free-plate rigid mode."""
    out = []
    d = system.dofs
    for j in rigid_dofs(system):
        k = float(system.k_edge[j, j])
        if abs(k) > RANK_TOLERANCE * max(float(np.max(system.plate_omega2)), 1.0):
            if d.n[j] == 0:
                name = "axial translation"
            else:
                name = f"tilt ({'cos' if d.kind[j] == 0 else 'sin'})"
            out.append((name, k))
    return out


def describe_rigid_motion(system: DiskSystem, z: FloatArray) -> str:
    """Plain words for a free rigid-body motion vector (translation / tilt about an axis)."""
    d = system.dofs
    t = float(np.sum(z[(d.n == 0) & (d.s == 0)]))
    c = float(np.sum(z[(d.n == 1) & (d.s == 0) & (d.kind == 0)]))
    s = float(np.sum(z[(d.n == 1) & (d.s == 0) & (d.kind == 1)]))
    if abs(t) > 0.9 * np.linalg.norm([t, c, s]):
        return "axial translation"
    # w = c R(r) cos(theta) + s R(r) sin(theta) tilts about the axis at angle atan2(s,c)+90 deg.
    axis = (np.degrees(np.arctan2(s, c)) + 90.0) % 180.0
    return f"tilt about the diameter at {axis:.0f} deg" + (
        " (with axial translation)" if abs(t) > 0.1 * np.linalg.norm([t, c, s]) else ""
    )


def _complement(system: DiskSystem, Z: FloatArray) -> FloatArray:
    """Orthonormal basis of the complement of span(Z)."""
    if Z.shape[1] == 0:
        return np.eye(system.size)
    return scipy.linalg.null_space(Z.T)


def _pencil_roots(K0: FloatArray, B: FloatArray, max_mu: float) -> tuple[FloatArray, FloatArray]:
    mu, vecs = scipy.linalg.eig(K0, B)
    ok = np.isfinite(mu) & (np.abs(mu.imag) <= 1e-9 * np.maximum(np.abs(mu.real), 1.0))
    ok &= (mu.real > 0) & (mu.real <= max_mu)
    order = np.argsort(mu.real[ok])
    return np.sqrt(mu.real[ok][order]), np.real(vecs[:, ok][:, order])


def critical_speeds(
    system: DiskSystem, max_speed_rad_s: float, guided: bool = True
) -> list[CriticalSpeed]:
    """Critical speeds up to ``max_speed_rad_s`` (every root, cos/sin pairs both listed).

    With ``guided=False`` the guides are ignored. Rigid-body motions of zero stiffness at
    every speed (critical at every speed) are not listed; rigid motions the edge loads
    stiffen are part of the pencil like any mode: see :func:`unguided_critical_sequence`.
    Without the guides the disk is axisymmetric and the guide pads' correction vectors are
    left out (:func:`.system.plate_modes_only`): the cos/sin pairs stay exact pairs.
    """
    if not guided:
        system = plate_modes_only(system)
    d = system.dofs
    Z = free_rigid_motions(system, guided=guided)
    P = _complement(system, Z)
    K0 = P.T @ system.conservative_stiffness(0.0, guided=guided) @ P
    B = P.T @ (system.n_squared - system.k_centrifugal) @ P
    speeds, vecs = _pencil_roots(K0, B, max_speed_rad_s**2)
    out = []
    flexible = (system.plate_omega2 > 0.0) & d.plate
    for w, v in zip(speeds, vecs.T, strict=True):
        q = P @ v
        # Label by the flexible mode whose backward wave stands still (rigid parts of the
        # null vector only adapt it to the guides).
        weight = np.where(flexible, q * q, 0.0) if np.any(flexible & (q != 0)) else q * q
        key = d.plate_keys()
        part = np.bincount(key[d.plate], weights=weight[d.plate])
        k = int(np.argmax(part))
        out.append(
            CriticalSpeed(
                n=int(k // (d.s.max() + 1)), s=int(k % (d.s.max() + 1)), speed_rad_s=float(w)
            )
        )
    return out


def guide_constraint_count(system: DiskSystem) -> int:
    """Rank of the guide stiffness matrix: the number m of independent point constraints."""
    vals = np.linalg.eigvalsh(system.k_guides)
    top = float(np.max(vals, initial=0.0))
    return int(np.sum(vals > RANK_TOLERANCE * top)) if top > 0 else 0


@dataclass(frozen=True)
class InterlacingCheck:
    """The 2018 interlacing bound: first guided critical speed <= (1+m)-th unguided one.

    ``first_critical_rpm`` is 0 when the guides leave a rigid-body motion free (critical at
    every speed); ``bound_rpm`` is None when the (1+m)-th unguided critical speed lies
    beyond the searched range (the bound then holds trivially inside it).
    """

    first_critical_rpm: float | None
    bound_rpm: float | None
    constraints: int
    holds: bool

    def to_dict(self) -> dict[str, float | int | bool | None]:
        return {
            "first_critical_rpm": self.first_critical_rpm,
            "bound_rpm": self.bound_rpm,
            "constraints": self.constraints,
            "holds": self.holds,
        }


def unguided_critical_sequence(system: DiskSystem, max_speed_rad_s: float) -> FloatArray:
    """Unguided critical speeds (rad/s) in the order used for the bound.

    Rigid-body motions free at every speed (zero stiffness whatever the speed: decided
    from the stiffness, so a tilt loaded by edge tractions is not one) are critical at
    every speed and count first (as 0); cos/sin pairs count twice.
    """
    rigid = np.zeros(free_rigid_motions(system, guided=False).shape[1])
    flexible = [c.speed_rad_s for c in critical_speeds(system, max_speed_rad_s, guided=False)]
    return np.concatenate([rigid, np.sort(np.array(flexible, dtype=float))])


def interlacing_check(system: DiskSystem, max_speed_rad_s: float) -> InterlacingCheck:
    """Evaluate the Rayleigh interlacing bound for the model's guides."""
    m = guide_constraint_count(system)
    seq = unguided_critical_sequence(system, max_speed_rad_s)
    bound = float(seq[m]) if m < seq.size else None
    if free_rigid_motions(system).shape[1] > 0:
        first: float | None = 0.0
    else:
        crit = critical_speeds(system, max_speed_rad_s, guided=True)
        first = crit[0].speed_rad_s if crit else None
    if first is None:
        holds = bound is None
    else:
        holds = bound is None or first <= bound * (1 + 1e-9)
    return InterlacingCheck(
        first_critical_rpm=None if first is None else rpm_from_rad_s(first),
        bound_rpm=None if bound is None else rpm_from_rad_s(bound),
        constraints=m,
        holds=holds,
    )


def static_instability(system: DiskSystem) -> str:
    """A plain-words warning if the disk is statically unstable at rest (its in-plane
    stresses buckle it: the guided stiffness K_eff(0), free rigid motions set aside, has a
    negative eigenvalue), else ''. Such a disk cannot run: its zone list describes a saw
    that is already bent, and must not be read as a map of safe speeds."""
    P = _complement(system, free_rigid_motions(system))
    K0 = P.T @ system.conservative_stiffness(0.0) @ P
    vals, vecs = np.linalg.eigh(0.5 * (K0 + K0.T))
    scale = max(float(np.max(np.abs(vals), initial=0.0)), 1e-300)
    negative = np.flatnonzero(vals < -1e-9 * scale)
    if negative.size == 0:
        return ""
    d = system.dofs
    q = P @ vecs[:, negative[0]]
    key = d.plate_keys()
    k = int(np.argmax(np.bincount(key[d.plate], weights=(q * q)[d.plate])))
    n, s = divmod(k, int(d.s.max()) + 1)
    return (
        f"statically unstable at rest: the in-plane stresses (edge loads, temperature, "
        f"tensioning) buckle the disk ({negative.size} negative stiffness eigenvalue(s) at "
        f"0 rpm, the lowest mostly mode ({n},{s})); it cannot run like this, and the zones "
        "listed do not describe safe speeds"
    )
