"""Calibration: fit a few physical parameters of the disk model to measured peaks.

The nominal model is never the saw. Given spectral peaks measured at known speeds
(:class:`Observation`: speed, frequency), :func:`calibrate` finds the parameters (rim
temperature rise, tensioning strength, Young's modulus, thickness) for which the model's
space-fixed eigenfrequencies explain the peaks, by robust nonlinear least squares
(scipy.optimize.least_squares, soft-L1 loss, each peak associated with the nearest model
frequency at every evaluation). The Jacobian is taken by central differences of the
solver's own eigenvalues (one re-assembly per parameter step: the thickness changes the
basis itself, so first-order eigenvector sensitivities would not cover it); the
uncertainty is the fit's covariance s^2 (J^T J)^-1. A parameter the data cannot determine
(a singular or nearly collinear Jacobian) is refused with the reason, and a residual much
larger than the peaks' frequency resolution is reported as a model that does not fit.

Parameters (names are a contract of ``disk-flutter calibrate --fit``):

- ``rim_temperature_rise_k``: the temperature rise at the rim (K); scales the model's
  [thermal] profile, or, without one, the hot-rim shape T = dT ((r - a) / (b - a))^2;
- ``tensioning_eigenstrain``: the eigenstrain of the strongest rolled band; all bands
  scale with it;
- ``youngs_modulus_pa``, ``thickness_m``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.optimize

from ..errors import ConfigError, SolverError
from ..threads import blas_limited
from .basis import PlateBasis, build_basis
from .eigen import rad_s_from_rpm, zero_mode_tolerance
from .model import DiskModel
from .prestress import rim_profile
from .system import DiskSystem, assemble

FloatArray = npt.NDArray[np.float64]

PARAMETERS = (
    "rim_temperature_rise_k",
    "tensioning_eigenstrain",
    "youngs_modulus_pa",
    "thickness_m",
)
#: Typical scale of each parameter (for steps, bounds and the identifiability test).
SCALE = {
    "rim_temperature_rise_k": 1.0,
    "tensioning_eigenstrain": 1e-4,
    "youngs_modulus_pa": 2e9,
    "thickness_m": 2e-5,
}
#: Correlation above which two parameters are not separately determined.
MAX_CORRELATION = 0.995
#: Speeds are grouped to this resolution (rpm): one eigen-solve per group and evaluation
#: (a line moves by at most n / 60 Hz per rpm: 0.04 Hz within a group for n = 5).
SPEED_BIN_RPM = 1.0
#: At most this many speed groups are used (spread over the speeds seen): the cost of an
#: evaluation is one eigen-solve per group.
MAX_SPEED_GROUPS = 16
#: Model evaluations per least-squares stage (each: an assembly and one eigen-solve per
#: speed group).
MAX_EVALUATIONS = 25
#: A line is a cluster of peaks seen in at least this fraction of the looks at its speed
#: group's most persistent line (see :func:`_distinct_lines`).
PERSISTENT_FRACTION = 0.2
#: A peak farther than this many resolutions from every model line is not used.
OUTLIER_RESOLUTIONS = 2.0
MAX_REJECTION_ROUNDS = 4
#: Difference step of the Jacobian, in units of each parameter's SCALE.
JACOBIAN_STEP = 1e-3


@dataclass(frozen=True)
class Observation:
    """A measured spectral peak: space-fixed frequency (Hz) at a spindle speed (rpm)."""

    speed_rpm: float
    freq_hz: float
    weight: float = 1.0


@dataclass(frozen=True)
class Estimate:
    value: float
    std: float
    nominal: float


@dataclass(frozen=True)
class CalibrationResult:
    """Plain result of :func:`calibrate` (SI values)."""

    model: DiskModel
    estimates: dict[str, Estimate]
    residual_hz_rms: float
    peaks_used: int
    peaks_rejected: int
    warnings: tuple[str, ...]

    def to_dict(self) -> dict[str, object]:
        return {
            "estimates": {
                k: {"value": e.value, "std": e.std, "nominal": e.nominal}
                for k, e in self.estimates.items()
            },
            "residual_hz_rms": self.residual_hz_rms,
            "peaks_used": self.peaks_used,
            "peaks_rejected": self.peaks_rejected,
            "warnings": list(self.warnings),
        }


def parameter_value(model: DiskModel, name: str) -> float:
    """The current value of parameter ``name`` in ``model``."""
    g = model.geometry
    if name == "youngs_modulus_pa":
        return model.material.youngs_modulus_pa
    if name == "thickness_m":
        return g.thickness_m
    if name == "rim_temperature_rise_k":
        if model.thermal is None:
            return 0.0
        return float(model.thermal.temperature_k(g.outer_radius_m))
    if name == "tensioning_eigenstrain":
        if not model.tensioning:
            raise ConfigError(
                "--fit", name, "the disk has no [[tensioning]] bands to scale: describe them"
            )
        return max((b.eigenstrain for b in model.tensioning), key=abs)
    raise ConfigError("--fit", name, f"unknown parameter (known: {', '.join(PARAMETERS)})")


def with_parameter(model: DiskModel, name: str, value: float) -> DiskModel:
    """``model`` with parameter ``name`` set to ``value``."""
    g = model.geometry
    if name == "youngs_modulus_pa":
        return dataclasses.replace(
            model, material=dataclasses.replace(model.material, youngs_modulus_pa=value)
        )
    if name == "thickness_m":
        return dataclasses.replace(model, geometry=dataclasses.replace(g, thickness_m=value))
    if name == "rim_temperature_rise_k":
        return dataclasses.replace(model, thermal=rim_profile(model, value, "--fit"))
    if name == "tensioning_eigenstrain":
        ref = parameter_value(model, name)
        bands = tuple(
            dataclasses.replace(b, eigenstrain=b.eigenstrain * value / ref)
            for b in model.tensioning
        )
        return dataclasses.replace(model, tensioning=bands)
    raise ConfigError("--fit", name, f"unknown parameter (known: {', '.join(PARAMETERS)})")


#: Parameters the stiffness is exactly linear in (eigenstrain stresses scale with them):
#: a fit of these alone moves K by sum (x - x0) dK/dx on the model's own matrices, with no
#: re-assembly (about 4x fewer operations per evaluation, the same frequencies to
#: round-off).
LINEAR_PARAMETERS = frozenset({"rim_temperature_rise_k", "tensioning_eigenstrain"})


def _linear_stiffness(
    model: DiskModel, names: Sequence[str]
) -> tuple[DiskSystem, list[FloatArray]]:
    """The assembled ``model`` and dK/dx of each of ``names`` (all in LINEAR_PARAMETERS)."""
    from .parameter_sensitivity import parameter_derivative  # it imports this module

    system = assemble(model)
    return system, [parameter_derivative(system, n).d_stiffness for n in names]


def model_frequencies(
    model: DiskModel, speeds_rpm: Sequence[float], basis: PlateBasis | None = None
) -> list[FloatArray]:
    """Sorted space-fixed eigenfrequencies (Hz, > 0) of ``model`` at each speed (rpm);
    ``basis``: the free-plate basis of ``model`` if at hand (it depends on the geometry,
    the material and the discretisation only, not on the stresses)."""
    return _frequencies(assemble(model, basis=basis), speeds_rpm)


def _frequencies(
    system: DiskSystem, speeds_rpm: Sequence[float], d_stiffness: FloatArray | None = None
) -> list[FloatArray]:
    """model_frequencies of ``system`` with its stiffness plus ``d_stiffness``."""
    tol = zero_mode_tolerance(system)
    m = system.size
    out = []
    for rpm in speeds_rpm:
        A = system.state_matrix(rad_s_from_rpm(float(rpm)))
        if d_stiffness is not None:
            A[m:, :m] -= d_stiffness
        lam = np.linalg.eigvals(A)
        if not np.all(np.isfinite(lam)):
            raise SolverError(f"non-finite eigenvalues at {rpm:g} rpm")
        w = lam.imag[lam.imag > tol]
        out.append(np.sort(w) / (2 * math.pi))
    return out


def _nearest(table: FloatArray, f: float) -> float:
    if table.size == 0:
        return math.nan
    i = int(np.searchsorted(table, f))
    best = [table[j] for j in (i - 1, i) if 0 <= j < table.size]
    return min(best, key=lambda x: abs(x - f))


def _at_few_speeds(obs: Sequence[Observation]) -> list[Observation]:
    """The observations of at most MAX_SPEED_GROUPS speed groups, spread evenly over the
    range of speeds seen (each group keeps all its peaks)."""
    groups = np.round(np.array([o.speed_rpm for o in obs]) / SPEED_BIN_RPM)
    keys = np.unique(groups)
    if keys.size <= MAX_SPEED_GROUPS:
        return list(obs)
    chosen = set(
        keys[np.unique(np.linspace(0, keys.size - 1, MAX_SPEED_GROUPS).round().astype(int))]
    )
    return [o for o, g in zip(obs, groups, strict=True) if g in chosen]


def _distinct_lines(obs: Sequence[Observation], resolution_hz: float) -> list[Observation]:
    """One observation per line per speed group: the peaks of one group closer than a
    quarter of ``resolution_hz`` to each other are one line seen in successive spectra, merged
    into their median (weight: their count), so the fit's uncertainty counts lines, not
    repeated looks at one line. A cluster seen in fewer than PERSISTENT_FRACTION of the looks
    at the group's most persistent line is noise, not a line: a steady bag of 60 s at one
    speed has, besides its 4-5 lines seen about 240 times each, some 50 peaks seen 1-20
    times, and fitting those as lines put E 3 % off at 7 std."""
    groups: dict[float, list[Observation]] = {}
    for o in obs:
        groups.setdefault(round(o.speed_rpm / SPEED_BIN_RPM), []).append(o)
    out = []
    for members in groups.values():
        members.sort(key=lambda o: o.freq_hz)
        f = np.array([o.freq_hz for o in members])
        starts = np.flatnonzero(np.diff(f, prepend=-np.inf) > resolution_hz / 4)
        bounds = list(zip(starts, [*starts[1:], f.size], strict=True))
        most = max(hi - lo for lo, hi in bounds)
        for lo, hi in bounds:
            if hi - lo < PERSISTENT_FRACTION * most:
                continue
            cluster = members[lo:hi]
            out.append(
                Observation(
                    float(np.median([c.speed_rpm for c in cluster])),
                    float(np.median(f[lo:hi])),
                    1.0,
                )
            )
    return out


@blas_limited
def calibrate(
    model: DiskModel,
    observations: Sequence[Observation],
    fit: Sequence[str],
    resolution_hz: float = 1.0,
    progress: Callable[[int], None] | None = None,
    tolerance: float = 1e-8,
) -> CalibrationResult:
    """Fit the parameters ``fit`` of ``model`` to ``observations``.

    Parameters
    ----------
    model : DiskModel
        The nominal model (the starting point; other parameters stay as they are).
    observations : sequence of Observation
        Measured peaks (Hz) at known speeds (rpm).
    fit : sequence of str
        Parameter names (:data:`PARAMETERS`), each once.
    resolution_hz : float
        Frequency resolution of the measured peaks (Hz): the soft-L1 loss scale, and the
        residual above which the model is said not to fit.
    progress : callable, optional
        Called with the number of model evaluations so far.
    tolerance : float
        Relative tolerance of the least-squares steps and cost (scipy's xtol, ftol, gtol);
        the live calibration, which follows a changing saw, takes 1e-5.

    Raises
    ------
    ConfigError
        Unknown or repeated names, too few peaks, or parameters the data cannot determine.
    """
    names = list(fit)
    if not names:
        raise ConfigError("--fit", "", f"name at least one parameter: {', '.join(PARAMETERS)}")
    for n in names:
        if n not in PARAMETERS:
            raise ConfigError("--fit", n, f"unknown parameter (known: {', '.join(PARAMETERS)})")
    if len(set(names)) != len(names):
        raise ConfigError("--fit", ",".join(names), "a parameter is named twice")
    obs = [o for o in observations if math.isfinite(o.freq_hz) and math.isfinite(o.speed_rpm)]
    if len(obs) < 2 * len(names) + 2:
        raise ConfigError(
            "peaks", len(obs), f"too few measured peaks to fit {len(names)} parameter(s)"
        )
    obs = _distinct_lines(_at_few_speeds(obs), resolution_hz)
    groups = np.round(np.array([o.speed_rpm for o in obs]) / SPEED_BIN_RPM)
    keys, which = np.unique(groups, return_inverse=True)
    speeds = np.array(
        [np.mean([o.speed_rpm for o, g in zip(obs, groups, strict=True) if g == k]) for k in keys]
    )
    freq = np.array([o.freq_hz for o in obs])
    weight = np.sqrt(np.array([o.weight for o in obs]))
    x0 = np.array([parameter_value(model, n) for n in names])
    scale = np.array([SCALE[n] for n in names])
    evaluations = [0]

    def at(x: FloatArray) -> DiskModel:
        m = model
        for n, v in zip(names, x, strict=True):
            m = with_parameter(m, n, float(v))
        return m

    last: dict[bytes, list[FloatArray]] = {}
    #: the free-plate basis per (geometry, material, discretisation): a fit of the
    #: temperature or the tensioning alone builds it once (the same numbers as rebuilding)
    bases: dict[tuple[object, ...], PlateBasis] = {}
    linear = _linear_stiffness(model, names) if set(names) <= LINEAR_PARAMETERS else None

    def frequencies(m: DiskModel, x: FloatArray) -> list[FloatArray]:
        if linear is not None:
            system, dks = linear
            dk = sum(((xi - x0i) * d for xi, x0i, d in zip(x, x0, dks, strict=True)))
            return _frequencies(system, speeds.tolist(), np.asarray(dk))
        key = (m.geometry, m.material, m.discretisation)
        if key not in bases:
            bases.clear()
            bases[key] = build_basis(m)
        return model_frequencies(m, speeds.tolist(), basis=bases[key])

    def predicted(z: FloatArray, near: FloatArray) -> FloatArray:
        """Model frequency nearest to each of ``near`` (Hz) at parameters z. The tables of
        the last z are kept: least_squares asks for the Jacobian at the point whose
        residuals it has just computed, which would otherwise solve the model twice."""
        key = np.asarray(z, dtype=float).tobytes()
        tables = last.get(key)
        if tables is None:
            x = x0 + z * scale
            tables = frequencies(at(x), x)
            last.clear()
            last[key] = tables
            evaluations[0] += 1
            if progress is not None:
                progress(evaluations[0])
        return np.array([_nearest(tables[k], f) for k, f in zip(which, near, strict=True)])

    def residuals(z: FloatArray) -> FloatArray:
        try:
            pred = predicted(z, freq)
        except (ConfigError, SolverError):
            return np.full(freq.size, 1e3)
        return weight * np.where(np.isfinite(pred), freq - pred, 1e3)

    def jacobian(z: FloatArray) -> FloatArray:
        """d residual / d z with each peak's line held (followed from its predicted
        frequency), not re-associated: a peak halfway between two lines would otherwise
        switch lines within a difference step and give a meaningless derivative."""
        base = predicted(z, freq)
        J = np.empty((freq.size, z.size))
        for k in range(z.size):
            step = JACOBIAN_STEP * max(1.0, abs(float(z[k])))
            dz = np.zeros_like(z)
            dz[k] = step
            J[:, k] = -(predicted(z + dz, base) - base) / step
        return weight[:, None] * np.where(np.isfinite(J), J, 0.0)

    sol = scipy.optimize.least_squares(
        residuals,
        np.zeros(len(names)),
        loss="soft_l1",
        f_scale=resolution_hz,
        jac=jacobian,
        max_nfev=MAX_EVALUATIONS,
        xtol=tolerance,
        ftol=tolerance,
        gtol=tolerance,
    )
    # Drop the peaks no line explains (harmonics, noise, smeared clusters) and refit with
    # plain least squares, until the set of explained peaks stays the same.
    all_freq, all_which, all_weight = freq, which, weight
    keep = np.ones(all_freq.size, dtype=bool)
    for _ in range(MAX_REJECTION_ROUNDS):
        freq, which, weight = all_freq, all_which, all_weight
        r = residuals(sol.x) / all_weight
        new_keep = np.abs(r) <= OUTLIER_RESOLUTIONS * resolution_hz
        if new_keep.sum() < 2 * len(names) + 2:
            raise ConfigError(
                "peaks",
                int(new_keep.sum()),
                "too few peaks explained by the model to fit reliably",
            )
        freq, which, weight = all_freq[new_keep], all_which[new_keep], all_weight[new_keep]
        sol = scipy.optimize.least_squares(
            residuals,
            sol.x,
            jac=jacobian,
            max_nfev=MAX_EVALUATIONS,
            xtol=tolerance,
            ftol=tolerance,
            gtol=tolerance,
        )
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    J = sol.jac
    dof = max(freq.size - len(names), 1)
    s2 = float(np.sum(sol.fun**2) / dof)
    warnings = []
    _, sv, vt = np.linalg.svd(J, full_matrices=False)
    if sv.size == 0 or sv[-1] <= 1e-10 * max(sv[0], 1e-300):
        raise ConfigError(
            "--fit", ",".join(names), "the data do not determine these parameters (singular)"
        )
    inv = (vt.T / sv**2) @ vt  # (J^T J)^-1: the correlations do not depend on s^2
    corr = inv / np.sqrt(np.outer(np.diag(inv), np.diag(inv)))
    std = np.sqrt(np.diag(inv) * s2)
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            if abs(corr[i, j]) > MAX_CORRELATION:
                raise ConfigError(
                    "--fit",
                    f"{names[i]},{names[j]}",
                    f"the data do not tell them apart (correlation {corr[i, j]:.4f}): "
                    "fit one of them, or add peaks at other speeds or of other modes",
                )
    x = x0 + sol.x * scale
    rms = float(np.sqrt(np.mean((sol.fun / weight) ** 2)))
    if rms > 2.0 * resolution_hz:
        warnings.append(
            f"residual {rms:.2f} Hz rms exceeds twice the peaks' resolution "
            f"({resolution_hz:g} Hz): the model does not describe this saw well"
        )
    estimates = {
        n: Estimate(float(v), float(sd * sc), float(v0))
        for n, v, sd, sc, v0 in zip(names, x, std, scale, x0, strict=True)
    }
    return CalibrationResult(
        model=at(x),
        estimates=estimates,
        residual_hz_rms=rms,
        peaks_used=int(keep.sum()),
        peaks_rejected=int((~keep).sum()),
        warnings=tuple(warnings),
    )
