"""MonitorConfig: every threshold of the monitor, frozen, with units in the field names.

All validation happens in one place (:func:`validate`, run by ``__post_init__``); an invalid
value raises :class:`~disk_flutter_ros.errors.ConfigError` naming the field and the value.
"""

from __future__ import annotations

import inspect
import math
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from ..errors import ConfigError

HOUR_S = 3600.0
#: The field-metadata key of a setting's Range.
RANGE = "range"


def _is_int(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


@dataclass(frozen=True)
class Range:
    """The values a numeric setting may take: ``lo`` to ``hi`` (bounds included unless
    said), finite unless ``allow_inf`` (+inf only), an integer if ``integer``.

    Every setting has finite bounds (issue 18): wide enough for any saw, narrow enough
    that no value can make the monitor allocate without bound or divide by a denormal
    (window_s = 1e300, max_sample_rate_hz = 1e12 or 5e-324 were accepted and broke every
    later frame). The one source of the ranges: :func:`validate` checks them and the node
    declares them as its parameters' ranges.
    """

    lo: float
    hi: float
    lo_inclusive: bool = True
    hi_inclusive: bool = True
    allow_inf: bool = False
    integer: bool = False

    def describe(self) -> str:
        """The rule in words, as the error says it."""
        if self.integer:
            return f"must be an integer in [{self.lo:g}, {self.hi:g}]"
        left = "[" if self.lo_inclusive else "("
        right = "]" if self.hi_inclusive else ")"
        kind = "a number (inf allowed)" if self.allow_inf else "a finite number"
        return f"must be {kind} in {left}{self.lo:g}, {self.hi:g}{right}"

    def admits(self, v: object) -> bool:
        """True if ``v`` keeps to the rule (a bool is never a number here)."""
        if self.integer:
            return _is_int(v) and self.lo <= v <= self.hi  # type: ignore[operator]
        if not _is_number(v):
            return False
        fv = float(v)  # type: ignore[arg-type]
        if math.isnan(fv) or (math.isinf(fv) and not (self.allow_inf and fv > 0)):
            return False
        below = fv < self.lo or (fv == self.lo and not self.lo_inclusive)
        above = fv > self.hi or (fv == self.hi and not self.hi_inclusive)
        return not (below or above)


def _pos(hi: float) -> Range:
    return Range(0.0, hi, lo_inclusive=False)


def _nonneg(hi: float) -> Range:
    return Range(0.0, hi)


def _ranged(default: Any, rule: Range) -> Any:
    """A dataclass field with its default and its :class:`Range` (field metadata)."""
    return field(default=default, metadata={RANGE: rule})


@dataclass(frozen=True)
class MonitorConfig:
    """Thresholds and settings of :class:`~disk_flutter_ros.monitor.Monitor`.

    Attributes
    ----------
    window_s : float, default 2.0
        Length of probe data (s) each spectrum is computed from (Welch average).
    segment_s : float, default 1.0
        Welch segment length (s), Hann window, 50 % overlap; the frequency resolution is
        ``1 / segment_s`` Hz. Must not exceed ``window_s``.
    spectrum_rate_hz : float, default 5.0
        How often (Hz, on the injected clock) the spectra are recomputed.
    min_freq_hz : float, default 1.5
        Lowest frequency (Hz) searched for peaks (keeps the DC / probe offset out).
    max_freq_hz : float, default 2000.0
        Highest frequency (Hz) searched for peaks (clipped to each probe's Nyquist).
    peak_snr : float, default 6.0
        A peak must exceed this multiple of the median (robust) noise floor of its spectrum.
    min_peak_amplitude_m : float, default 2e-7
        And it must reach this amplitude (m).
    max_peaks : int, default 8
        At most this many peaks (strongest first) are reported.
    match_tolerance_hz : float, default 1.0
        A peak matches a predicted line (or the runout line) at frequency f when it lies
        within ``max(match_tolerance_hz, match_tolerance_rel * f)`` of it.
    match_tolerance_rel : float, default 0.02
        Relative part of that tolerance (dimensionless), in [0, 0.5).
    runout_orders : int, default 1
        Runout lines recognised: k * speed / 60 Hz for k = 1..runout_orders (0: none).
    growth_window_s : float, default 3.0
        Time span (s, data time) of the log-amplitude regression of the growth rate.
    growth_min_points : int, default 5
        Spectra needed in that span before a growth rate is given (>= 3).
    growth_threshold_1_s : float, default 0.2
        A component grows when its growth rate is at least this (1/s).
    lockin_window_s : float, default 3.0
        Time window (s) over which lock-in is judged.
    lockin_min_speed_change_rpm : float, default 40.0
        The speed counts as held in a zone when it varies by less than this (max - min,
        rpm) over two windows; a lock-in after the speed left the zone needs it to have
        varied by at least this in the window (see monitor.lockin).
    lockin_max_spread_hz : float, default 0.4
        ... while the dominant frequency stays within this spread (max - min, Hz) and on a
        flutter zone's frequency (within the match tolerance).
    approach_margin_rpm : float, default 50.0
        APPROACHING when the speed is this close (rpm) to an instability zone.
    critical_margin_rpm : float, default 20.0
        APPROACHING when this close (rpm) to a critical speed; RESONANCE needs it too.
    approach_horizon_s : float, default 5.0
        APPROACHING when the current acceleration brings the speed into a zone or onto a
        critical speed within this time (s); 0 disables it.
    speed_trend_window_s : float, default 2.0
        The acceleration (rpm/s) is the regression slope of the speed samples (by their
        stamps) over this span (s).
    hysteresis_rpm : float, default 20.0
        Margins are left only when the distance exceeds margin + hysteresis (rpm).
    amplitude_hysteresis_ratio : float, default 0.2
        Amplitude alarms are left only below threshold * (1 - ratio), in [0, 1).
    flutter_amplitude_m : float, default 5e-4
        FLUTTER whatever the speed when a (non-runout) component reaches this amplitude (m).
    resonance_amplitude_m : float, default 1e-4
        RESONANCE near a critical speed when a component reaches this amplitude (m).
    min_dwell_s : float, default 3.0
        A condition must have been clear this long (s) before its state is left.
    confirm_count : int, default 1
        Consecutive updates a signal condition (APPROACHING, RESONANCE, FLUTTER,
        LOCKED_IN) must hold before escalating; STALE and SENSOR_FAULT are immediate.
    speed_timeout_s : float, default 1.0
        STALE when the newest speed sample is older than this (s) on the injected clock.
    probe_timeout_s : float, default 1.0
        STALE when a probe's newest sample is older than this (s).
    gap_tolerance_s : float, default 0.005
        A frame whose stamp is later than expected (previous stamp + samples / rate) by more
        than this (s) leaves a gap; earlier by more than this is an overlap.
    gap_fill_max_s : float, default 0.1
        Gaps up to this length (s) are bridged by linear interpolation; longer ones restart
        the probe's buffer. Both are reported as faults.
    fault_hold_s : float, default 2.0
        A fault stays listed (and counts) this long (s) after its cause went away.
    saturation_m : float, default 2e-3
        A sample with ``|x| >= saturation_m`` (m) is saturated (the probe's range). A
        saturation that follows a growing zone component, a rising envelope or comes on
        several probes at once is flutter beyond the probe's range (FLUTTER), otherwise
        a sensor fault.
    flat_std_floor_m : float, default 1e-9
        Flat line when the standard deviation of the last ``flat_window_s`` is below this (m).
    flat_window_s : float, default 0.5
        Data span (s) of the flat-line test.
    max_speed_rpm : float, default 10000.0
        Speeds above this (rpm) are impossible (sensor fault); so are negative ones.
    max_sample_rate_hz : float, default 200000.0
        Probe sample rates above this (Hz) are rejected (bounds the buffer memory).
    max_probes : int, default 16
        Frames from more distinct probe ids than this are ignored (a fault).
    expected_probes : tuple of str, default ()
        Probe ids that must report; one that never did is STALE. Others are learned.
    operating_min_rpm : float, default 0.0
        Lower operating limit (rpm) for the recommended speed.
    operating_max_rpm : float, default inf
        Upper operating limit (rpm); the map's range caps it (inf: the map's range).
    recommend_margin_rpm : float, default 75.0
        The recommended speed keeps this distance (rpm) from every zone; at least
        ``approach_margin_rpm + hysteresis_rpm`` so that it reads OK.
    recommend_critical_margin_rpm : float, default 45.0
        ... and this distance (rpm) from every critical speed; at least
        ``critical_margin_rpm + hysteresis_rpm``.
    """

    # spectrum and peaks
    window_s: float = _ranged(2.0, _pos(60.0))
    segment_s: float = _ranged(1.0, _pos(60.0))
    spectrum_rate_hz: float = _ranged(5.0, _pos(100.0))
    min_freq_hz: float = _ranged(1.5, _nonneg(1e5))
    max_freq_hz: float = _ranged(2000.0, _pos(1e6))
    peak_snr: float = _ranged(6.0, Range(1.0, 1e6))
    min_peak_amplitude_m: float = _ranged(2e-7, _nonneg(1.0))
    max_peaks: int = _ranged(8, Range(1, 1000, integer=True))
    # matching
    match_tolerance_hz: float = _ranged(1.0, _pos(1e3))
    match_tolerance_rel: float = _ranged(0.02, Range(0.0, 0.5, hi_inclusive=False))
    runout_orders: int = _ranged(1, Range(0, 100, integer=True))
    # growth
    growth_window_s: float = _ranged(3.0, _pos(600.0))
    growth_min_points: int = _ranged(5, Range(3, 100000, integer=True))
    growth_threshold_1_s: float = _ranged(0.2, _nonneg(1e4))
    # lock-in
    lockin_window_s: float = _ranged(3.0, _pos(600.0))
    lockin_min_speed_change_rpm: float = _ranged(40.0, _pos(1e5))
    lockin_max_spread_hz: float = _ranged(0.4, _pos(1e4))
    # alarm state machine
    approach_margin_rpm: float = _ranged(50.0, _nonneg(1e5))
    critical_margin_rpm: float = _ranged(20.0, _nonneg(1e5))
    approach_horizon_s: float = _ranged(5.0, _nonneg(HOUR_S))
    speed_trend_window_s: float = _ranged(2.0, _pos(600.0))
    hysteresis_rpm: float = _ranged(20.0, _nonneg(1e4))
    amplitude_hysteresis_ratio: float = _ranged(0.2, Range(0.0, 1.0, hi_inclusive=False))
    flutter_amplitude_m: float = _ranged(5e-4, _pos(1.0))
    resonance_amplitude_m: float = _ranged(1e-4, _pos(1.0))
    min_dwell_s: float = _ranged(3.0, _nonneg(HOUR_S))
    confirm_count: int = _ranged(1, Range(1, 1000, integer=True))
    # data quality
    speed_timeout_s: float = _ranged(1.0, _pos(HOUR_S))
    probe_timeout_s: float = _ranged(1.0, _pos(HOUR_S))
    gap_tolerance_s: float = _ranged(0.005, _nonneg(60.0))
    gap_fill_max_s: float = _ranged(0.1, _nonneg(60.0))
    fault_hold_s: float = _ranged(2.0, _nonneg(HOUR_S))
    saturation_m: float = _ranged(2e-3, _pos(1.0))
    flat_std_floor_m: float = _ranged(1e-9, _nonneg(1.0))
    flat_window_s: float = _ranged(0.5, _pos(60.0))
    max_speed_rpm: float = _ranged(10000.0, _pos(1e6))
    max_sample_rate_hz: float = _ranged(200000.0, Range(1.0, 1e7))
    max_probes: int = _ranged(16, Range(1, 10000, integer=True))
    expected_probes: tuple[str, ...] = ()
    # recommendation
    operating_min_rpm: float = _ranged(0.0, _nonneg(1e6))
    operating_max_rpm: float = _ranged(
        math.inf, Range(0.0, math.inf, lo_inclusive=False, allow_inf=True)
    )
    recommend_margin_rpm: float = _ranged(75.0, _nonneg(1e5))
    recommend_critical_margin_rpm: float = _ranged(45.0, _nonneg(1e5))

    def __post_init__(self) -> None:
        validate(self)

    def match_tolerance(self, freq_hz: float) -> float:
        """Matching tolerance (Hz) around a line at ``freq_hz`` (Hz)."""
        return max(self.match_tolerance_hz, self.match_tolerance_rel * abs(freq_hz))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (``expected_probes`` as a list), accepted back by :meth:`from_dict`."""
        d = asdict(self)
        d["expected_probes"] = list(self.expected_probes)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> MonitorConfig:
        """Build from a mapping (YAML file, ROS parameters); unknown keys are rejected.

        Missing keys keep their defaults. Integers are accepted for float fields, a list
        for ``expected_probes``.

        Raises
        ------
        ConfigError
            For a non-mapping, an unknown key or an invalid value (naming the field).
        """
        if not isinstance(data, Mapping):
            raise ConfigError("monitor", data, "must be a mapping of field names to values")
        known = {f.name for f in fields(cls)}
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key not in known:
                raise ConfigError(
                    str(key), value, f"unknown monitor setting (known: {sorted(known)})"
                )
            if key == "expected_probes" and isinstance(value, list):
                value = tuple(value)
            elif _FLOAT_FIELDS.get(key) and _is_int(value):
                value = float(value)
            kwargs[key] = value
        return cls(**kwargs)


#: field name -> True for float fields (ints are converted by from_dict).
_FLOAT_FIELDS: dict[str, bool] = {f.name: f.type in ("float", float) for f in fields(MonitorConfig)}

#: Most samples a probe's ring may hold: max(window_s, flat_window_s) x
#: max_sample_rate_hz (64 MiB of float64; the default is 2 s x 200 kHz = 400,000).
MAX_RING_SAMPLES = 1 << 23


def descriptions() -> dict[str, str]:
    """Each setting's description (one line), read from the Attributes section of
    MonitorConfig's docstring: the one place the settings are described (the node's
    parameter descriptors show them)."""
    out: dict[str, str] = {}
    name = None
    for line in inspect.cleandoc(MonitorConfig.__doc__ or "").splitlines():
        head = re.match(r"^(\w+) : ", line)
        if head:
            name = head.group(1)
            out[name] = ""
        elif name is not None and line.startswith("    "):
            out[name] = f"{out[name]} {line.strip()}".strip()
        elif line.strip():
            name = None
    return out


def ranges() -> dict[str, Range]:
    """Every numeric setting's Range, by field name."""
    return {f.name: f.metadata[RANGE] for f in fields(MonitorConfig) if RANGE in f.metadata}


def validate(c: MonitorConfig) -> None:
    """Check every field of ``c`` and the relations between fields.

    Raises
    ------
    ConfigError
        Naming the first offending field and its value.
    """
    for name, rule in ranges().items():
        v = getattr(c, name)
        if not rule.admits(v):
            raise ConfigError(name, v, rule.describe())
    probes = c.expected_probes
    if not isinstance(probes, tuple) or not all(isinstance(p, str) and p for p in probes):
        raise ConfigError("expected_probes", probes, "must be a tuple of non-empty strings")
    if len(set(probes)) != len(probes):
        raise ConfigError("expected_probes", probes, "must not repeat a probe id")
    if len(probes) > c.max_probes:
        raise ConfigError("expected_probes", probes, f"more than max_probes = {c.max_probes}")
    # relations
    ring = max(c.window_s, c.flat_window_s) * c.max_sample_rate_hz
    if ring > MAX_RING_SAMPLES:
        raise ConfigError(
            "window_s",
            c.window_s,
            f"max(window_s, flat_window_s) x max_sample_rate_hz = {ring:.3g} samples per "
            f"probe, more than {MAX_RING_SAMPLES} (lower window_s or max_sample_rate_hz)",
        )
    if c.segment_s > c.window_s:
        raise ConfigError("segment_s", c.segment_s, f"must not exceed window_s = {c.window_s}")
    if c.min_freq_hz >= c.max_freq_hz:
        raise ConfigError(
            "min_freq_hz", c.min_freq_hz, f"must be below max_freq_hz = {c.max_freq_hz}"
        )
    if c.operating_min_rpm >= c.operating_max_rpm:
        raise ConfigError(
            "operating_min_rpm",
            c.operating_min_rpm,
            f"must be below operating_max_rpm = {c.operating_max_rpm}",
        )
    if c.recommend_margin_rpm < c.approach_margin_rpm + c.hysteresis_rpm:
        raise ConfigError(
            "recommend_margin_rpm",
            c.recommend_margin_rpm,
            "must be at least approach_margin_rpm + hysteresis_rpm = "
            f"{c.approach_margin_rpm + c.hysteresis_rpm:g}, or the recommended speed would "
            "itself read APPROACHING",
        )
    if c.recommend_critical_margin_rpm < c.critical_margin_rpm + c.hysteresis_rpm:
        raise ConfigError(
            "recommend_critical_margin_rpm",
            c.recommend_critical_margin_rpm,
            "must be at least critical_margin_rpm + hysteresis_rpm = "
            f"{c.critical_margin_rpm + c.hysteresis_rpm:g}",
        )
