"""Lock-in: the flutter holds the saw: its vibration stays on a zone's frequency.

Inside a flutter zone the unstable pair of waves vibrates at the zone's frequency; a
linear line would then follow the speed once the zone is left. When the limit cycle
persists (lock-in) the frequency stays put instead. Judged over ``lockin_window_s`` of
data time, with every dominant (non-runout) peak of the window within
``lockin_max_spread_hz`` and on a flutter zone's frequency (match tolerance). Two ways in:

- held: the vibration is strong (at least ``resonance_amplitude_m``) and the speed
  stayed inside the zone for two windows, changing by less than
  ``lockin_min_speed_change_rpm`` there (the drive does not get the saw out);
- left: the speed has left the zone (it is outside it now, within ``approach_margin_rpm +
  hysteresis_rpm``) after changing by at least ``lockin_min_speed_change_rpm`` in the
  window, and the vibration stayed on the zone's frequency without decaying (growth rate
  above ``-growth_threshold_1_s``).

A speed still rising or falling through a zone is flutter, never lock-in. Once locked, it
holds while the dominant stays within the match tolerance of the locked frequency and
has not faded below LOCKIN_FADED_FRACTION of the largest amplitude seen since the entry
(a limit cycle keeps its amplitude; the saw's own small line next to the zone's frequency
is no lock-in). The window must hold at least three spectra spanning at least half of it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..solver.zones import Zone
from ..vocabulary import ZoneKind
from .buffers import TimeSeries
from .config import MonitorConfig


@dataclass(frozen=True)
class LockIn:
    """Result of one lock-in evaluation.

    Attributes
    ----------
    entry : bool
        The full lock-in condition holds now.
    hold : bool
        The vibration is still on the last locked frequency (keeps a lock-in alarm).
    freq_hz : float
        Locked frequency (Hz), NaN if never locked.
    zone : Zone or None
        Flutter zone whose frequency it is.
    speed_change_rpm : float
        Speed variation (max - min, rpm) over the window of the lock-in's entry (of
        the newest window while never locked).
    how : str
        ``"held"`` (the speed stayed in the zone) or ``"left"`` (the speed left the zone,
        the frequency stayed); ``""`` while never locked.
    held_s : float
        For ``"held"``: how long (s) the speed had stayed in the zone at the entry.
    """

    entry: bool
    hold: bool
    freq_hz: float
    zone: Zone | None
    speed_change_rpm: float
    how: str = ""
    held_s: float = math.nan


NOT_LOCKED = LockIn(False, False, math.nan, None, math.nan)

#: A lock-in is over once its vibration fell below this fraction (-20 dB) of the largest
#: amplitude seen since it locked. Without it a lock-in never ended on a saw whose own
#: 1 um line lies within the match tolerance of the locked frequency (bench_calibration:
#: LOCKED_IN for 14 s and more of quiet running after a 450 um flutter stopped).
LOCKIN_FADED_FRACTION = 0.1


class LockInDetector:
    """Keeps the dominant-frequency history and judges lock-in (see module docstring).

    Parameters
    ----------
    config : MonitorConfig
        Window, speed change, spread and tolerances.
    zones : sequence of Zone
        The map's flutter zones.
    """

    def __init__(self, config: MonitorConfig, zones: Sequence[Zone]) -> None:
        self._cfg = config
        self._zones = tuple(z for z in zones if z.kind == ZoneKind.FLUTTER)
        # Each zone with the band of frequencies its eigenvalue takes across it (Hz) and
        # the matching tolerance at its frequency (Hz): fixed, so found once.
        self._bands: list[tuple[Zone, float, float, float]] = []
        for z in self._zones:
            fs = [f for f in (z.start_frequency_hz, z.frequency_hz, z.end_frequency_hz) if f == f]
            lo, hi = (min(fs), max(fs)) if fs else (math.nan, math.nan)  # NaN: no band
            self._bands.append((z, lo, hi, config.match_tolerance(z.frequency_hz)))
        cap = math.ceil(config.lockin_window_s * config.spectrum_rate_hz) + 8
        self._dominant = TimeSeries(max(cap, 16))
        self._window_ns = round(config.lockin_window_s * 1e9)
        self._min_points = 3
        self._locked: tuple[float, Zone, float, str, float] | None = None
        #: largest dominant amplitude (m) since the lock-in's entry (NaN: unknown)
        self._locked_peak_m = math.nan

    def clear(self) -> None:
        self._dominant.clear()
        self._locked = None
        self._locked_peak_m = math.nan

    def with_zones(self, zones: Sequence[Zone]) -> LockInDetector:
        """A detector of other zones (a calibrated map) that keeps this one's history of
        dominant frequencies, so a lock-in under way is not forgotten."""
        new = LockInDetector(self._cfg, zones)
        new._dominant = self._dominant
        return new

    def add(self, stamp_ns: int, freq_hz: float) -> None:
        """Record the dominant vibration frequency (Hz; NaN for none) at data time (ns)."""
        last = self._dominant.last()
        if last is not None and stamp_ns <= last[0]:
            self._dominant.clear()
        self._dominant.append(stamp_ns, freq_hz)

    def _zone_for(self, freq_hz: float, s_lo: float, s_hi: float) -> tuple[Zone | None, float]:
        """The zone whose frequency band matches ``freq_hz``, nearest to the window's speeds
        (from ``s_lo`` to ``s_hi`` rpm).

        Returns the zone (None if no band matches) and how close (rpm) the speed of the
        window came to it (0 inside it).
        """
        best: tuple[float, Zone] | None = None
        for z, lo, hi, tol in self._bands:
            if lo != lo:
                raise ValueError(f"zone {z.start_rpm:g}-{z.end_rpm:g} rpm has no frequency")
            # Distance to the band of frequencies the zone's eigenvalue takes across it.
            if max(lo - freq_hz, freq_hz - hi, 0.0) > tol:
                continue
            # Gap between the window's speed range [lo, hi] and the zone.
            away = max(z.start_rpm - s_hi, s_lo - z.end_rpm, 0.0)
            if best is None or away < best[0]:
                best = (away, z)
        return (None, math.inf) if best is None else (best[1], best[0])

    def evaluate(
        self,
        speed_stamps_ns: np.ndarray,
        speed_rpm: np.ndarray,
        strong: bool = False,
        growth_rate_1_s: float = math.nan,
        amplitude_m: float = math.nan,
    ) -> LockIn:
        """Judge lock-in at the newest dominant sample.

        Parameters
        ----------
        speed_stamps_ns, speed_rpm : ndarray
            Recent speed samples (ns, rpm), at least two lock-in windows.
        strong : bool
            The dominant vibration is large (at least ``resonance_amplitude_m``): only
            then does a speed held inside the zone count as locked in.
        growth_rate_1_s : float
            Growth rate (1/s) of the dominant vibration (NaN: unknown, counts as not
            decaying); a vibration decaying faster than ``growth_threshold_1_s`` after
            the speed left the zone is dying flutter, not lock-in.
        amplitude_m : float
            Amplitude (m) of the dominant vibration (NaN: unknown, never ends a lock-in).
        """
        last = self._dominant.last()
        if last is None:
            return NOT_LOCKED
        cfg = self._cfg
        t_end, f_now = last
        hold = False
        if self._locked is not None and math.isfinite(f_now):
            f_lock = self._locked[0]
            hold = abs(f_now - f_lock) <= cfg.match_tolerance(f_lock)
            peak = self._locked_peak_m
            if hold and math.isfinite(amplitude_m):
                if math.isfinite(peak) and amplitude_m < LOCKIN_FADED_FRACTION * peak:
                    hold = False  # faded: the lock-in is over
                elif not math.isfinite(peak) or amplitude_m > peak:
                    self._locked_peak_m = amplitude_m
        t0 = t_end - self._window_ns
        speeds = speed_rpm[speed_stamps_ns >= t0]
        s_lo = s_hi = change = math.nan
        if speeds.size:
            s_lo, s_hi = float(_MIN(speeds)), float(_MAX(speeds))
            change = s_hi - s_lo
        t, f = self._dominant.since(t0)
        entry = False
        how = ""
        held_s = math.nan
        zone: Zone | None = None
        f_med = math.nan
        enough = t.size >= self._min_points and (t[-1] - t[0]) >= 0.5 * self._window_ns
        fl = f.tolist() if enough else []
        if enough and all(math.isfinite(v) for v in fl):
            spread = max(fl) - min(fl)
            f_med = _median(fl)
            zone, away = self._zone_for(f_med, s_lo, s_hi) if speeds.size else (None, math.inf)
            if zone is not None and spread <= cfg.lockin_max_spread_hz:
                # Held: two windows of speeds inside the zone, changing by less than the
                # lock-in speed change (a saw entering a zone is FLUTTER first).
                recent2 = speed_stamps_ns >= t_end - 2 * self._window_ns
                long_ago = bool(
                    np.any(speed_stamps_ns <= t_end - 2 * self._window_ns + self._window_ns // 10)
                )
                held = speed_rpm[recent2]
                if (
                    strong
                    and long_ago
                    and held.size > 0
                    and bool(np.all((held >= zone.start_rpm) & (held <= zone.end_rpm)))
                    and float(_MAX(held)) - float(_MIN(held)) < cfg.lockin_min_speed_change_rpm
                ):
                    how = "held"
                    change = float(_MAX(held)) - float(_MIN(held))
                    held_s = (t_end - int(speed_stamps_ns[recent2][0])) / 1e9
                # Left: the speed is out of the zone now (next to it), after changing by
                # the lock-in speed change, and the vibration did not die away.
                now_rpm = float(speeds[-1]) if speeds.size else math.nan
                outside = math.isfinite(now_rpm) and not (zone.start_rpm <= now_rpm <= zone.end_rpm)
                near = away <= cfg.approach_margin_rpm + cfg.hysteresis_rpm
                gap = max(zone.start_rpm - now_rpm, now_rpm - zone.end_rpm, 0.0)
                decaying = math.isfinite(growth_rate_1_s) and (
                    growth_rate_1_s <= -cfg.growth_threshold_1_s
                )
                if (
                    not how
                    and outside
                    and near
                    and gap <= cfg.approach_margin_rpm + cfg.hysteresis_rpm
                    and math.isfinite(change)
                    and change >= cfg.lockin_min_speed_change_rpm
                    and not decaying
                ):
                    how = "left"
                entry = bool(how)
        if entry and zone is not None:
            self._locked = (f_med, zone, change, how, held_s)
            self._locked_peak_m = amplitude_m
            hold = True
        if self._locked is None:
            return LockIn(entry, hold, math.nan, None, change)
        f_lock, z_lock, c_lock, how_lock, held_lock = self._locked
        return LockIn(entry, hold, f_lock, z_lock, c_lock, how_lock, held_lock)


#: ``x.max()`` / ``x.min()`` without their Python-level wrappers (same values).
_MAX, _MIN = np.maximum.reduce, np.minimum.reduce


def _median(values: list[float]) -> float:
    """``np.median`` of finite values (the middle one, or the mean of the middle two)."""
    v = sorted(values)
    h = len(v) // 2
    return v[h] if len(v) % 2 else (v[h - 1] + v[h]) / 2.0
