"""The monitor's output: Assessment, with its Recommendation, Peaks and Spectrum.

Frozen plain data; NaN stands for an unknown number. ``to_dict`` gives JSON-ready data
(NaN and infinities become None, enums their values).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

from ..vocabulary import Level, PeakKind, State
from .spectrum import Spectrum


def _json_value(v: Any) -> Any:
    if isinstance(v, State | Level):
        return v.value
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, tuple | list):
        return [_json_value(x) for x in v]
    if hasattr(v, "to_dict"):
        return v.to_dict()
    return v


def _plain(obj: Any, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    return {f.name: _json_value(getattr(obj, f.name)) for f in fields(obj) if f.name not in skip}


@dataclass(frozen=True)
class Peak:
    """A measured spectral peak and what explains it.

    Attributes
    ----------
    freq_hz : float
        Measured frequency (Hz), space-fixed frame.
    amplitude_m : float
        Amplitude (m).
    label : str
        Matched line label (e.g. ``"BW(2,0)"``), ``"runout"``, or ``""`` if unexplained.
    kind : PeakKind
        LINE, RUNOUT or UNEXPLAINED.
    line_freq_hz : float
        Predicted frequency (Hz) of the matched line or runout order (NaN if unexplained).
    growth_rate_1_s : float
        Growth rate of the component (1/s), NaN until enough spectra exist.
    probe_id : str
        Probe whose spectrum shows the peak most strongly.
    """

    freq_hz: float
    amplitude_m: float
    label: str
    kind: PeakKind
    line_freq_hz: float = math.nan
    growth_rate_1_s: float = math.nan
    probe_id: str = ""

    def to_dict(self) -> dict[str, Any]:
        return _plain(self)


@dataclass(frozen=True)
class Recommendation:
    """Safe-speed recommendation.

    Attributes
    ----------
    recommended_rpm : float
        Recommended speed (rpm); 0 when stopping is recommended, NaN if the speed is unknown.
    window_start_rpm, window_end_rpm : float
        Stable window (rpm) holding the recommended speed (NaN when none).
    margin_rpm : float
        Distance (rpm) from the recommended speed to the nearest zone edge (inf: no zone).
    direction : int
        -1 lower the speed, 0 stay, +1 raise it.
    stop_recommended : bool
        True when no stable window lies inside the operating limits.
    reason : str
        Why, in plain words (names the zone or critical speed concerned).
    crossing : str
        What lies between the current and the recommended speed (zones, critical
        speeds) and how to get past it, in plain words; ``""`` when the way is clear.
    """

    recommended_rpm: float
    window_start_rpm: float
    window_end_rpm: float
    margin_rpm: float
    direction: int
    stop_recommended: bool
    reason: str
    crossing: str = ""

    def to_dict(self) -> dict[str, Any]:
        return _plain(self)


def _spectrum_dict(s: Spectrum) -> dict[str, Any]:
    return {
        "probe_id": s.probe_id,
        "start_stamp_ns": s.start_stamp_ns,
        "end_stamp_ns": s.end_stamp_ns,
        "speed_rpm": _json_value(s.speed_rpm),
        "resolution_hz": s.resolution_hz,
        "noise_floor_m": s.noise_floor_m,
        "freq_hz": s.freq_hz.tolist(),
        "amplitude_m": s.amplitude_m.tolist(),
    }


@dataclass(frozen=True)
class Assessment:
    """What the monitor concludes at one update.

    Attributes
    ----------
    stamp_ns : int
        The ``now_ns`` of the update (injected clock, ns).
    state : State
        Alarm state after hysteresis and dwell.
    level : Level
        ``STATE_LEVEL[state]``.
    speed_rpm : float
        Newest valid speed (rpm), NaN if none.
    speed_trend_rpm_s : float
        Spindle acceleration (rpm/s): regression slope of the recent speed samples, NaN if
        unknown.
    zone_label : str
        Zone the speed is in, else the nearest one, e.g. ``"BW(6,0)+RW(4,0) 2417-2474 rpm"``
        (``""`` without zones or speed).
    zone_start_rpm, zone_end_rpm : float
        Edges of that zone (rpm).
    distance_to_zone_rpm : float
        Distance to it (rpm); 0 inside.
    in_zone : bool
        The speed is inside an instability zone.
    critical_rpm, distance_to_critical_rpm : float
        Nearest critical speed and the distance to it (rpm).
    dominant_freq_hz : float
        Frequency of the strongest non-runout peak (the runout peak if it is the only one).
    matched_line : str
        Its label, ``"runout"``, or ``""`` if unexplained / none.
    matched_line_freq_hz : float
        Predicted frequency of that line at the speed (Hz).
    growth_rate_1_s : float
        Growth rate of the dominant component (1/s).
    amplitude_m : float
        Amplitude of the dominant component (m).
    dominant_probe_id : str
        Probe showing the dominant peak.
    locked_in : bool
        Lock-in detected.
    message : str
        Plain words for the operator: what, where, what to do.
    faults : tuple of str
        Sensor faults and missing data, each naming the probe (or the speed input).
    recommendation : Recommendation
        Safe speed.
    peaks : tuple of Peak
        Matched peaks, strongest first.
    spectrum : Spectrum or None
        Latest spectrum of the probe with the dominant peak (or of any probe), if any.
    """

    stamp_ns: int
    state: State
    level: Level
    speed_rpm: float
    speed_trend_rpm_s: float
    zone_label: str
    zone_start_rpm: float
    zone_end_rpm: float
    distance_to_zone_rpm: float
    in_zone: bool
    critical_rpm: float
    distance_to_critical_rpm: float
    dominant_freq_hz: float
    matched_line: str
    matched_line_freq_hz: float
    growth_rate_1_s: float
    amplitude_m: float
    dominant_probe_id: str
    locked_in: bool
    message: str
    faults: tuple[str, ...]
    recommendation: Recommendation
    peaks: tuple[Peak, ...] = ()
    spectrum: Spectrum | None = field(default=None, compare=False)

    def to_dict(self, include_spectrum: bool = False) -> dict[str, Any]:
        """JSON-ready plain data (NaN -> None); the spectrum arrays only on request."""
        d = _plain(self, skip=("spectrum",))
        if include_spectrum and self.spectrum is not None:
            d["spectrum"] = _spectrum_dict(self.spectrum)
        else:
            d["spectrum"] = None
        return d
