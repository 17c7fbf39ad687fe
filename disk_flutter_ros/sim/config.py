"""The simulator's configuration: one frozen, validated dataclass, units in every name.

Every field is checked on construction; a bad value raises
:class:`~disk_flutter_ros.errors.ConfigError` naming ``sim.<field>`` and the value.
Checks that need the disk (probe and cut positions on the plate) are made by the
:class:`~disk_flutter_ros.sim.simulator.Simulator`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from ..errors import ConfigError

#: Kinds of probe fault: a NaN burst, a reading pegged at +probe_range_m, a frozen reading.
FAULT_KINDS = ("nan", "saturate", "flat")


def _real(path: str, value: object, *, allow_inf: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(path, value, "must be a number")
    x = float(value)
    if math.isnan(x) or (math.isinf(x) and not (allow_inf and x > 0)):
        raise ConfigError(path, value, "must be finite" + (" or +inf" if allow_inf else ""))
    return x


def _require(path: str, value: object, ok: bool, reason: str) -> None:
    if not ok:
        raise ConfigError(path, value, reason)


def _int(path: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(path, value, "must be an integer")
    _require(path, value, lo <= value <= hi, f"must be in [{lo}, {hi}]")
    return value


@dataclass(frozen=True)
class ProbeFault:
    """A scripted fault of one probe's reading.

    Parameters
    ----------
    probe_id : str
        The probe it affects.
    kind : {"nan", "saturate", "flat"}
        ``nan``: every sample is NaN (a burst of dropped readings); ``saturate``: the
        reading is pegged at ``+probe_range_m``; ``flat``: the reading freezes at the last
        good value before the fault (a dead line).
    start_s, duration_s : float
        When, s from the profile start, and for how long (s, > 0).
    """

    probe_id: str
    kind: str
    start_s: float
    duration_s: float

    def validate(self, path: str) -> None:
        _require(
            f"{path}.probe_id",
            self.probe_id,
            isinstance(self.probe_id, str) and bool(self.probe_id),
            "must be a non-empty str",
        )
        _require(f"{path}.kind", self.kind, self.kind in FAULT_KINDS, f"must be in {FAULT_KINDS}")
        s = _real(f"{path}.start_s", self.start_s)
        _require(f"{path}.start_s", s, s >= 0, "must be >= 0")
        d = _real(f"{path}.duration_s", self.duration_s)
        _require(f"{path}.duration_s", d, d > 0, "must be > 0")

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class SimConfig:
    """Every parameter of the simulated saw (SI; the unit is in the name).

    Sampling and output
        sample_rate_hz: probe sampling rate (typically 10-50 kHz; allowed 1-100 kHz).
        samples_per_frame: probe samples per emitted frame (the last frame may be short).
        speed_rate_hz: rate of the emitted speed samples.
        start_ns: stamp of the profile start, ns; every stamp is start_ns + time since.
    Integration
        block_duration_s: the speed (and the cutting traction) is held constant over
            blocks of this length (rounded to whole force holds); within a block the
            linear part is advanced exactly.
        speed_resolution_rpm: while the speed changes, the block speed is rounded to a
            multiple of this, so eigen-decompositions are reused (0: exact every block).
            A block whose speed does not change uses the exact speed. The rounding error
            is at most half of it (10 rpm: eigenfrequencies of the default disk off by
            < 0.9 Hz; a ramp's probe envelope within about 10-20 % of the exact one).
        mode_cutoff_hz: eigenmodes above min(this, sample_rate_hz / 2) are dropped from
            integration and readout (never an unstable one).
        eigen_cache_size: eigen-decompositions kept (least recently used dropped); the
            simulator's prefetch thread holds at most a few more, not yet used.
    Excitation (band-limited white noise point forces, zero-order hold)
        excitation_force_rms_n: RMS of each turbulence point force, N.
        excitation_points: number of turbulence force points (fixed, spread on the disk).
        excitation_bandwidth_hz: forces are held for round(fs / (2 B)) samples, which
            makes them white up to about B (<= sample_rate_hz / 2).
        cut_force_rms_n: RMS of the extra cutting point force during ``cut`` segments, N.
        cut_radius_fraction, cut_angle_rad: where the cutting force acts (fraction of the
            outer radius; space-fixed angle).
    Nonlinearity
        saturation_amplitude_m: the amplitude-dependent damping of every eigenmode is
            beta |a|^2 with beta = 1 / (saturation_amplitude_m^2 * 1 s), a the mode's
            peak rim displacement; a mode growing at sigma saturates at
            a* = saturation_amplitude_m * sqrt(sigma * 1 s). +inf: linear.
    Drive (lock-in)
        lock_in_amplitude_m: None: a strong drive, the speed follows the command. A
            number: a weak drive; while an unstable mode's rim amplitude exceeds it, the
            achieved speed cannot rise (it may still fall with the command).
        lock_in_release_fraction: the drive is released when that amplitude falls below
            this fraction of lock_in_amplitude_m (hysteresis).
        drive_catch_up_rpm_s: rate at which a released drive catches up with the command.
    Probes
        runout_amplitude_m: 1x runout at the rim (a wobble fixed in the disk, amplitude
            proportional to the radius), m.
        runout_phase_rad: its phase in the disk frame.
        probe_noise_rms_m: white probe noise, m RMS.
        probe_range_m: readings are clipped to +-this (full scale), m.
        probe_faults: scripted probe faults.
    Heating (the saw warms up in the cut)
        rim_heating_k: ((t_s, rise_k), ...), increasing times: the rim temperature rise
            above the eye, K, piecewise linear in time (constant beyond the ends), in the
            hot-rim shape T ((r - a) / (b - a))^2, added to the simulated disk's own
            stresses. Empty: no heating. The monitor's model never sees it.
        temperature_resolution_k: the block's heating is rounded to a multiple of this (so
            eigen-decompositions are reused; 0: exact every block).
    """

    sample_rate_hz: float = 20000.0
    samples_per_frame: int = 1000
    speed_rate_hz: float = 50.0
    start_ns: int = 0
    block_duration_s: float = 0.05
    speed_resolution_rpm: float = 10.0
    mode_cutoff_hz: float = 5000.0
    eigen_cache_size: int = 64
    excitation_force_rms_n: float = 0.2
    excitation_points: int = 5
    excitation_bandwidth_hz: float = 2000.0
    cut_force_rms_n: float = 2.0
    cut_radius_fraction: float = 0.98
    cut_angle_rad: float = 0.0
    saturation_amplitude_m: float = 5e-4
    lock_in_amplitude_m: float | None = None
    lock_in_release_fraction: float = 0.5
    drive_catch_up_rpm_s: float = 100.0
    runout_amplitude_m: float = 2e-5
    runout_phase_rad: float = 0.0
    probe_noise_rms_m: float = 5e-7
    probe_range_m: float = 3e-3
    probe_faults: tuple[ProbeFault, ...] = ()
    rim_heating_k: tuple[tuple[float, float], ...] = ()
    temperature_resolution_k: float = 0.05

    def __post_init__(self) -> None:
        p = "sim."
        self._check_heating(p)
        fs = _real(p + "sample_rate_hz", self.sample_rate_hz)
        _require(p + "sample_rate_hz", fs, 1e3 <= fs <= 1e5, "must be in [1000, 100000] Hz")
        _int(p + "samples_per_frame", self.samples_per_frame, 1, 10_000_000)
        v = _real(p + "speed_rate_hz", self.speed_rate_hz)
        _require(p + "speed_rate_hz", v, 0 < v <= 10_000, "must be in (0, 10000] Hz")
        _int(p + "start_ns", self.start_ns, 0, 2**63 - 1)
        v = _real(p + "block_duration_s", self.block_duration_s)
        _require(
            p + "block_duration_s",
            v,
            1.0 / fs <= v <= 1.0,
            f"must be in [1 / sample_rate_hz, 1] s = [{1.0 / fs:g}, 1]",
        )
        v = _real(p + "speed_resolution_rpm", self.speed_resolution_rpm)
        _require(p + "speed_resolution_rpm", v, 0 <= v <= 100, "must be in [0, 100] rpm")
        v = _real(p + "mode_cutoff_hz", self.mode_cutoff_hz, allow_inf=True)
        _require(p + "mode_cutoff_hz", v, v > 0, "must be > 0")
        _int(p + "eigen_cache_size", self.eigen_cache_size, 1, 100_000)
        v = _real(p + "excitation_force_rms_n", self.excitation_force_rms_n)
        _require(p + "excitation_force_rms_n", v, v >= 0, "must be >= 0")
        _int(p + "excitation_points", self.excitation_points, 1, 64)
        v = _real(p + "excitation_bandwidth_hz", self.excitation_bandwidth_hz)
        _require(
            p + "excitation_bandwidth_hz",
            v,
            0 < v <= fs / 2,
            f"must be in (0, sample_rate_hz / 2 = {fs / 2:g}] Hz",
        )
        v = _real(p + "cut_force_rms_n", self.cut_force_rms_n)
        _require(p + "cut_force_rms_n", v, v >= 0, "must be >= 0")
        v = _real(p + "cut_radius_fraction", self.cut_radius_fraction)
        _require(p + "cut_radius_fraction", v, 0 < v <= 1, "must be in (0, 1]")
        _real(p + "cut_angle_rad", self.cut_angle_rad)
        v = _real(p + "saturation_amplitude_m", self.saturation_amplitude_m, allow_inf=True)
        _require(p + "saturation_amplitude_m", v, v > 0, "must be > 0 (+inf: linear)")
        if self.lock_in_amplitude_m is not None:
            v = _real(p + "lock_in_amplitude_m", self.lock_in_amplitude_m)
            _require(p + "lock_in_amplitude_m", v, v > 0, "must be > 0 (or None: no lock-in)")
        v = _real(p + "lock_in_release_fraction", self.lock_in_release_fraction)
        _require(p + "lock_in_release_fraction", v, 0 < v < 1, "must be in (0, 1)")
        v = _real(p + "drive_catch_up_rpm_s", self.drive_catch_up_rpm_s)
        _require(p + "drive_catch_up_rpm_s", v, v > 0, "must be > 0")
        v = _real(p + "runout_amplitude_m", self.runout_amplitude_m)
        _require(p + "runout_amplitude_m", v, v >= 0, "must be >= 0")
        _real(p + "runout_phase_rad", self.runout_phase_rad)
        v = _real(p + "probe_noise_rms_m", self.probe_noise_rms_m)
        _require(p + "probe_noise_rms_m", v, v >= 0, "must be >= 0")
        v = _real(p + "probe_range_m", self.probe_range_m)
        _require(p + "probe_range_m", v, v > 0, "must be > 0")
        if not isinstance(self.probe_faults, tuple):
            raise ConfigError(
                p + "probe_faults", self.probe_faults, "must be a tuple of ProbeFault"
            )
        for i, fault in enumerate(self.probe_faults):
            if not isinstance(fault, ProbeFault):
                raise ConfigError(f"{p}probe_faults[{i}]", fault, "must be a ProbeFault")
            fault.validate(f"{p}probe_faults[{i}]")

    def _check_heating(self, p: str) -> None:
        raw = self.rim_heating_k
        if not isinstance(raw, list | tuple):
            raise ConfigError(p + "rim_heating_k", raw, "must be a list of [t_s, rise_k] pairs")
        points: list[tuple[float, float]] = []
        for i, pt in enumerate(raw):
            if not isinstance(pt, list | tuple) or len(pt) != 2:
                raise ConfigError(f"{p}rim_heating_k[{i}]", pt, "must be a pair [t_s, rise_k]")
            t = _real(f"{p}rim_heating_k[{i}][0]", pt[0])
            k = _real(f"{p}rim_heating_k[{i}][1]", pt[1])
            _require(f"{p}rim_heating_k[{i}][1]", k, abs(k) <= 100.0, "must be within +-100 K")
            if points and t <= points[-1][0]:
                raise ConfigError(f"{p}rim_heating_k[{i}][0]", t, "times must be increasing")
            points.append((t, k))
        object.__setattr__(self, "rim_heating_k", tuple(points))
        v = _real(p + "temperature_resolution_k", self.temperature_resolution_k)
        _require(p + "temperature_resolution_k", v, 0 <= v <= 10, "must be in [0, 10] K")

    def heating_at(self, t_s: Any) -> Any:
        """The rim heating (K) at times ``t_s`` (s, array), rounded to
        ``temperature_resolution_k``; zeros without heating."""
        t = np.asarray(t_s, dtype=float)
        if not self.rim_heating_k:
            return np.zeros_like(t)
        ts, ks = zip(*self.rim_heating_k, strict=True)
        k = np.interp(t, ts, ks)
        q = self.temperature_resolution_k
        return np.round(k / q) * q if q > 0 else k

    # -- derived ---------------------------------------------------------------------------
    @property
    def block_samples(self) -> int:
        """Samples per integration block: block_duration_s rounded to whole force holds."""
        hold = self.force_hold_samples
        return hold * max(1, round(self.block_duration_s * self.sample_rate_hz / hold))

    @property
    def force_hold_samples(self) -> int:
        """Samples each random force value is held for (>= 1)."""
        return max(1, round(self.sample_rate_hz / (2.0 * self.excitation_bandwidth_hz)))

    @property
    def nonlinear_damping_1_s_m2(self) -> float:
        """beta of the amplitude-dependent damping beta |a|^2, 1/(s m^2)."""
        return 1.0 / self.saturation_amplitude_m**2

    # -- (de)serialisation -----------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["probe_faults"] = [f.to_dict() for f in self.probe_faults]
        d["rim_heating_k"] = [list(pt) for pt in self.rim_heating_k]
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimConfig:
        """Build from plain data (e.g. a TOML table); unknown keys are errors."""
        if not isinstance(data, Mapping):
            raise ConfigError("sim", data, "must be a table")
        names = {f.name for f in fields(cls)}
        for key in data:
            if key not in names:
                raise ConfigError(f"sim.{key}", data[key], f"unknown key (known: {sorted(names)})")
        kwargs = dict(data)
        if "probe_faults" in kwargs:
            raw = kwargs["probe_faults"]
            if not isinstance(raw, list | tuple):
                raise ConfigError("sim.probe_faults", raw, "must be a list of tables")
            faults = []
            for i, item in enumerate(raw):
                if not isinstance(item, Mapping) or set(item) != {
                    "probe_id",
                    "kind",
                    "start_s",
                    "duration_s",
                }:
                    raise ConfigError(
                        f"sim.probe_faults[{i}]",
                        item,
                        "must be a table with probe_id, kind, start_s, duration_s",
                    )
                faults.append(ProbeFault(**item))
            kwargs["probe_faults"] = tuple(faults)
        return cls(**kwargs)
