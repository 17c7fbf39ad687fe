"""Sensitivities to the physical parameters of a real saw: eigenvalues, critical speeds and
flutter-zone edges, per unit of rim temperature rise, tensioning eigenstrain, Young's
modulus, thickness and the two edge tractions.

Every parameter p enters the first-order matrix A(Omega) of :mod:`.system` through the
stiffness and the damping only:

    dA/dp = [[0, 0], [-(dK0/dp + Omega dC_modal/dp T), -(dC_modal/dp + dC_guides/dp)]],

K0 the speed-independent conservative stiffness (plate, stresses, guides) and the
Omega C_modal T term the circulatory part of rotating damping. In the mass-normalised
free-free basis (shapes independent of E; R ~ 1/sqrt(rho h)):

- rim temperature rise T (K): K_pre is linear in the eigenstrain, so dK0/dT is K_pre of
  the thermal profile scaled to 1 K at the rim (without a [thermal] profile: the hot-rim
  shape ((r - a)/(b - a))^2 of :func:`.prestress.hot_rim`);
- tensioning eigenstrain e (of the strongest band; all bands scale with it): K_pre of the
  bands divided by e;
- Young's modulus E (Pa): Lambda = diag(omega_ns^2) and K_pre are proportional to E,
  C_modal = diag(2 zeta omega_ns) to sqrt(E);
- thickness h (m): Lambda ~ h^2, C_modal ~ h, guide stiffness and damping ~ 1/h (the
  mass-normalised shapes ~ 1/sqrt(h)), membrane stiffnesses independent of h;
- edge tractions p_a, p_b (Pa): dK0/dp = K_edge per Pa (Mohammadpanah & Hutton 2016).

Eigenvalues: d lambda / dp = y^H (dA/dp) x / (y^H x) with right and left eigenvectors.
Critical speeds: the roots mu = Omega^2 of the symmetric pencil K0 v = mu (n^2 I - K_cent) v
(:mod:`.critical`) move by d mu / dp = v^T (dK0/dp) v / v^T (n^2 I - K_cent) v (the pencil's
right side does not depend on any of these parameters), d Omega_c / dp = (d mu / dp) /
(2 Omega_c). Zone edges: where the unstable eigenvalue's growth rate sigma(Omega, p)
crosses 0, so d Omega_e / dp = -(d sigma / dp) / (d sigma / d Omega), with d lambda /
d Omega from dA/dOmega = [[0, 0], [-(2 Omega (K_cent - n^2 I) + C_modal T), -2 T]].
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg

from ..errors import ConfigError, SolverError
from ..threads import blas_limited
from .calibration import PARAMETERS as FIT_PARAMETERS
from .calibration import parameter_value
from .critical import CriticalSpeed, _complement, _pencil_roots, free_rigid_motions
from .eigen import rad_s_from_rpm, rpm_from_rad_s
from .flutter_map import FlutterMap
from .model import DiskModel
from .prestress import rim_profile
from .system import DiskSystem, assemble, prestress_stiffness
from .zones import Zone

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

#: Every parameter with a sensitivity: the calibration's and the two edge tractions.
PARAMETERS = (*FIT_PARAMETERS, "inner_traction_pa", "outer_traction_pa")
#: The unit of each parameter, as spelled in JSON keys ("d_freq_hz_per_k").
UNIT = {
    "rim_temperature_rise_k": "k",
    "tensioning_eigenstrain": "strain",
    "youngs_modulus_pa": "pa",
    "thickness_m": "m",
    "inner_traction_pa": "pa",
    "outer_traction_pa": "pa",
}
#: Newton steps that put a zone edge exactly on sigma = 0 before its derivative is taken.
EDGE_NEWTON_STEPS = 6


@dataclass(frozen=True)
class MatrixDerivative:
    """d(model matrices)/dp of one parameter (per unit of it, SI).

    ``d_stiffness`` is d K0 / dp (the speed-independent conservative stiffness),
    ``d_modal_damping`` d C_modal / dp, ``d_guide_damping`` d C_guides / dp and
    ``d_circulatory`` d(:attr:`.DiskSystem.circulatory`) / dp (rotating damping's Omega C_modal
    T in K; with the guide pads' correction vectors a projection, not C_modal T itself).
    """

    name: str
    d_stiffness: FloatArray
    d_modal_damping: FloatArray
    d_guide_damping: FloatArray
    d_circulatory: FloatArray

    def d_state_lower(self, omega: float) -> tuple[FloatArray, FloatArray]:
        """The lower blocks of dA/dp at ``omega`` (rad/s): (-dK/dp, -dC/dp)."""
        dk = self.d_stiffness + omega * self.d_circulatory
        return -dk, -(self.d_modal_damping + self.d_guide_damping)


def parameter_derivative(system: DiskSystem, name: str) -> MatrixDerivative:
    """d(matrices)/d(parameter ``name``) of ``system`` (see module docstring).

    Raises
    ------
    ConfigError
        An unknown name; ``tensioning_eigenstrain`` of a disk without bands, or
        ``rim_temperature_rise_k`` of a [thermal] profile with no rise at the rim.
    """
    m = system.size
    zero = np.zeros((m, m))
    model = system.model
    g = model.geometry
    if name == "inner_traction_pa":
        return MatrixDerivative(name, system.k_edge_inner, zero, zero, zero)
    if name == "outer_traction_pa":
        return MatrixDerivative(name, system.k_edge_outer, zero, zero, zero)
    if name == "youngs_modulus_pa":
        E = model.material.youngs_modulus_pa
        return MatrixDerivative(
            name,
            (system.k_plate + system.k_prestress) / E,
            system.c_modal / (2.0 * E),
            zero,
            system.circulatory / (2.0 * E),
        )
    if name == "thickness_m":
        h = g.thickness_m
        return MatrixDerivative(
            name,
            (2.0 * system.k_plate - system.k_guides) / h,
            system.c_modal / h,
            -system.c_guides / h,
            system.circulatory / h,
        )
    if name == "rim_temperature_rise_k":
        unit = rim_profile(model, 1.0, "parameter")
        return MatrixDerivative(name, prestress_stiffness(system, unit, ()), zero, zero, zero)
    if name == "tensioning_eigenstrain":
        ref = parameter_value(model, name)  # raises without bands
        # the bands scaled to 1e-3 at the strongest (a valid plastic stretch), per unit
        strain = 1e-3
        bands = tuple(
            dataclasses.replace(b, eigenstrain=strain * b.eigenstrain / ref)
            for b in model.tensioning
        )
        k_bands = prestress_stiffness(system, None, bands) / strain
        return MatrixDerivative(name, k_bands, zero, zero, zero)
    raise ConfigError("parameter", name, f"unknown (known: {', '.join(PARAMETERS)})")


def available_parameters(system: DiskSystem) -> list[str]:
    """The parameters of :data:`PARAMETERS` this disk has (tensioning only with bands; the
    rim temperature unless a [thermal] profile has no rise at the rim)."""
    out = []
    model = system.model
    for name in PARAMETERS:
        if name == "tensioning_eigenstrain" and not model.tensioning:
            continue
        if name == "rim_temperature_rise_k" and model.thermal is not None:
            th, b = model.thermal, model.geometry.outer_radius_m
            if float(th.temperature_k(b)) == 0.0 and any(t != 0.0 for t in th.temperature_rise_k):
                continue
        out.append(name)
    return out


@dataclass(frozen=True)
class EigenSensitivity:
    """Eigenvalues at one speed with d lambda / dp (rad/s per unit of p) and d lambda /
    d Omega (per rad/s), and the modal part q of the right eigenvectors (unit 2-norm)."""

    speed_rad_s: float
    eigenvalues: ComplexArray
    d_parameter: dict[str, ComplexArray]
    d_speed: ComplexArray
    vectors: ComplexArray


def _speed_lower(system: DiskSystem, omega: float) -> tuple[FloatArray, FloatArray]:
    """Lower blocks of dA/dOmega: (-dK/dOmega, -dC/dOmega); dC/dOmega is the gyroscopic 2T."""
    dk = 2.0 * omega * (system.k_centrifugal - system.n_squared)
    dk = dk + system.circulatory
    return -dk, -2.0 * system.theta_derivative


def _quotients(
    Y: ComplexArray, X: ComplexArray, denom: ComplexArray, lower: tuple[FloatArray, FloatArray]
) -> ComplexArray:
    """y^H dA x / y^H x for dA = [[0, 0], [L_k, L_c]] (``lower``) and every column."""
    m = X.shape[0] // 2
    lk, lc = lower
    num = np.einsum("ij,ij->j", Y[m:].conj(), lk @ X[:m] + lc @ X[m:])
    return num / denom


@blas_limited
def eigen_sensitivity(
    system: DiskSystem, omega: float, derivatives: Sequence[MatrixDerivative]
) -> EigenSensitivity:
    """d lambda / dp of every eigenvalue at ``omega`` (rad/s) for each derivative."""
    A = system.state_matrix(omega)
    lam, Y, X = scipy.linalg.eig(A, left=True, right=True)
    if not np.all(np.isfinite(lam)):
        raise SolverError(f"non-finite eigenvalues at omega = {omega} rad/s")
    denom = np.einsum("ij,ij->j", Y.conj(), X)
    d = {dv.name: _quotients(Y, X, denom, dv.d_state_lower(omega)) for dv in derivatives}
    ds = _quotients(Y, X, denom, _speed_lower(system, omega))
    q = X[: system.size]
    q = q / np.linalg.norm(q, axis=0, keepdims=True)
    return EigenSensitivity(float(omega), lam, d, ds, q)


@dataclass(frozen=True)
class CriticalSensitivity:
    """A critical speed and d rpm / dp (rpm per unit of each parameter)."""

    critical: CriticalSpeed
    d_rpm: dict[str, float]


def critical_speed_sensitivity(
    system: DiskSystem,
    max_speed_rad_s: float,
    derivatives: Sequence[MatrixDerivative],
    criticals: Sequence[CriticalSpeed],
) -> list[CriticalSensitivity]:
    """d(critical speed)/dp of each of ``criticals`` (the map's, guided) from the pencil's
    eigenvectors (see module docstring); rigid motions free at every speed projected out as
    :func:`.critical.critical_speeds` does."""
    P = _complement(system, free_rigid_motions(system))
    K0 = P.T @ system.conservative_stiffness(0.0) @ P
    B = P.T @ (system.n_squared - system.k_centrifugal) @ P
    speeds, vecs = _pencil_roots(K0, B, (1.0 + 1e-9) * max_speed_rad_s**2)
    dK = {dv.name: P.T @ dv.d_stiffness @ P for dv in derivatives}
    out = []
    for c in criticals:
        if speeds.size == 0:
            break
        k = int(np.argmin(np.abs(speeds - c.speed_rad_s)))
        v = vecs[:, k]
        w = float(speeds[k])
        vbv = float(v @ B @ v)
        d_rpm = {
            name: rpm_from_rad_s(float(v @ dk @ v) / vbv / (2.0 * w)) for name, dk in dK.items()
        }
        out.append(CriticalSensitivity(c, d_rpm))
    return out


@dataclass(frozen=True)
class EdgeSensitivity:
    """A flutter-zone edge (rpm, exactly on sigma = 0) and d rpm / dp; None when the edge is
    the end of the searched range (not a physical edge)."""

    rpm: float
    d_rpm: dict[str, float]


def _edge_eigenvalue(lam: ComplexArray, f_hz: float, near: complex | None) -> int:
    """Index of the eigenvalue the edge is about: nearest ``near`` if given, else the one of
    largest growth rate within 2 % (at least 1 Hz) of the edge frequency ``f_hz``."""
    if near is not None:
        return int(np.argmin(np.abs(lam - near)))
    f = lam.imag / (2 * math.pi)
    tol = max(1.0, 0.02 * abs(f_hz))
    cand = np.flatnonzero((np.abs(f - f_hz) <= tol) & (lam.imag > 0))
    if cand.size == 0:
        cand = np.array([int(np.argmin(np.abs(f - f_hz)))])
    return int(cand[np.argmax(lam.real[cand])])


def zone_edge_sensitivity(
    system: DiskSystem, zone: Zone, derivatives: Sequence[MatrixDerivative]
) -> tuple[EdgeSensitivity | None, EdgeSensitivity | None]:
    """d(start rpm)/dp and d(end rpm)/dp of a flutter zone (see module docstring).

    Each edge is first put exactly on sigma = 0 (Newton on the eigenvalue that turns
    unstable there, from just inside the zone), then the implicit-function derivative is
    taken. Open edges (the range ends) give None."""
    out: list[EdgeSensitivity | None] = []
    for rpm, f_hz, is_open, inward in (
        (zone.start_rpm, zone.start_frequency_hz, zone.open_start, 1.0),
        (zone.end_rpm, zone.end_frequency_hz, zone.open_end, -1.0),
    ):
        if is_open:
            out.append(None)
            continue
        f_hz = zone.frequency_hz if not math.isfinite(f_hz) else f_hz
        # start just inside (0.02 % of the width, at most 0.05 rpm) where it is unstable
        x = rad_s_from_rpm(rpm + inward * min(0.05, 2e-4 * max(zone.width_rpm, 1e-3)))
        near: complex | None = None
        sens = eigen_sensitivity(system, x, derivatives)
        j = _edge_eigenvalue(sens.eigenvalues, f_hz, near)
        for _ in range(EDGE_NEWTON_STEPS):
            near = complex(sens.eigenvalues[j])
            slope = float(sens.d_speed[j].real)
            if slope == 0.0 or not math.isfinite(slope):
                break
            step = -near.real / slope
            if abs(step) < 1e-7 * max(abs(x), 1.0):
                break  # on sigma = 0 to 1e-7: this evaluation is the edge's
            x += step
            sens = eigen_sensitivity(system, x, derivatives)
            j = _edge_eigenvalue(sens.eigenvalues, f_hz, near)
        slope = float(sens.d_speed[j].real)
        d_rpm = {
            name: rpm_from_rad_s(-float(d[j].real) / slope) if slope != 0.0 else math.nan
            for name, d in sens.d_parameter.items()
        }
        out.append(EdgeSensitivity(rpm_from_rad_s(x), d_rpm))
    return out[0], out[1]


# -- a map moved to first order ---------------------------------------------------------------
@blas_limited
def map_sensitivity(fmap: FlutterMap, names: Sequence[str]) -> dict[str, Any]:
    """d(zone edges)/dp and d(critical speeds)/dp (rpm per unit) of ``fmap`` for the
    parameters ``names``, as plain data for :func:`shifted_map`: ``{"names", "zones":
    [{"start": {name: d} | None, "end": ...} | None per zone (None: divergence)],
    "critical": [{name: d} per critical speed]}``."""
    system = assemble(fmap.model)
    derivs = [parameter_derivative(system, n) for n in names]
    zones: list[dict[str, Any] | None] = []
    for z in fmap.zones:
        if z.kind != "flutter":
            zones.append(None)
            continue
        start, end = zone_edge_sensitivity(system, z, derivs)
        zones.append(
            {
                "start": None if start is None else dict(start.d_rpm),
                "end": None if end is None else dict(end.d_rpm),
            }
        )
    crit = critical_speed_sensitivity(
        system, rad_s_from_rpm(fmap.max_rpm), derivs, fmap.critical_speeds
    )
    return {"names": list(names), "zones": zones, "critical": [dict(c.d_rpm) for c in crit]}


def _shift(d: dict[str, float] | None, delta: dict[str, float]) -> float:
    if d is None:
        return 0.0
    total = sum(d.get(n, 0.0) * v for n, v in delta.items())
    return total if math.isfinite(total) else 0.0


def shifted_map(
    fmap: FlutterMap, sensitivity: dict[str, Any], delta: dict[str, float], model: DiskModel
) -> FlutterMap:
    """``fmap`` with its flutter-zone edges and critical speeds moved to first order by the
    parameter changes ``delta`` (SI, per name), for the disk ``model``: what the monitor
    runs on while the exact map of ``model`` is computed. The predicted lines stay those of
    ``fmap``; a zone whose edges cross is dropped."""
    zones = []
    top = fmap.max_rpm
    for z, sz in zip(fmap.zones, sensitivity["zones"], strict=True):
        if sz is None:
            zones.append(z)
            continue
        ds = 0.0 if z.open_start else _shift(sz["start"], delta)
        de = 0.0 if z.open_end else _shift(sz["end"], delta)
        start = min(max(z.start_rpm + ds, 0.0), top)
        end = min(max(z.end_rpm + de, 0.0), top)
        if not start < end:
            continue
        peak = min(max(z.peak_rpm + 0.5 * (ds + de), start), end)
        zones.append(dataclasses.replace(z, start_rpm=start, end_rpm=end, peak_rpm=peak))
    crit = []
    for c, sc in zip(fmap.critical_speeds, sensitivity["critical"], strict=False):
        rpm = c.rpm + _shift(sc, delta)
        crit.append(dataclasses.replace(c, speed_rad_s=max(rad_s_from_rpm(rpm), 0.0)))
    crit.extend(fmap.critical_speeds[len(crit) :])
    note = (
        "zones and critical speeds moved to first order from the map of "
        f"{fmap.model_sha256[:16]} ("
        + ", ".join(f"{n} {v:+.4g}" for n, v in delta.items())
        + "): the exact map is being computed"
    )
    return dataclasses.replace(
        fmap,
        model=model,
        zones=tuple(sorted(zones, key=lambda z: z.start_rpm)),
        critical_speeds=tuple(sorted(crit, key=lambda c: c.speed_rad_s)),
        warnings=(*fmap.warnings, note),
    )
