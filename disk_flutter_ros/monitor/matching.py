"""Explain measured peaks: runout orders first, then the map's predicted lines.

A peak at f matches a reference frequency g when ``|f - g| <= max(tol_hz, tol_rel * g)``
(:meth:`MonitorConfig.match_tolerance`). The 1x runout line (speed / 60 Hz, and its
orders up to ``runout_orders``) is a forced response of the disk's geometric runout, not
a mode: it is recognised before the predicted lines and labelled ``"runout"``. Among the
predicted lines the nearest within tolerance wins; a peak matching nothing is
``"unexplained"``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..solver.flutter_map import PredictedLine
from .assessment import LINE, RUNOUT, UNEXPLAINED, Peak
from .config import MonitorConfig


def runout_hz(speed_rpm: float, order: int = 1) -> float:
    """Frequency (Hz) of the runout line of ``order`` at ``speed_rpm``."""
    return order * speed_rpm / 60.0


def match_peak(
    freq_hz: float,
    amplitude_m: float,
    lines: Sequence[PredictedLine],
    speed_rpm: float,
    config: MonitorConfig,
    growth_rate_1_s: float = math.nan,
    probe_id: str = "",
) -> Peak:
    """Label one peak (see module docstring).

    Parameters
    ----------
    freq_hz, amplitude_m : float
        The measured peak (Hz, m).
    lines : sequence of PredictedLine
        The map's lines at ``speed_rpm``.
    speed_rpm : float
        Current speed (rpm); NaN disables the runout test.
    config : MonitorConfig
        Tolerances and runout orders.
    growth_rate_1_s : float
        Growth rate of the component (1/s), copied into the result.
    probe_id : str
        Probe of the peak, copied into the result.
    """
    if math.isfinite(speed_rpm) and speed_rpm > 0:
        best: tuple[float, float] | None = None
        for k in range(1, config.runout_orders + 1):
            g = runout_hz(speed_rpm, k)
            d = abs(freq_hz - g)
            if d <= config.match_tolerance(g) and (best is None or d < best[0]):
                best = (d, g)
        if best is not None:
            return Peak(freq_hz, amplitude_m, RUNOUT, RUNOUT, best[1], growth_rate_1_s, probe_id)
    if lines:
        f = np.fromiter((ln.freq_hz for ln in lines), dtype=float, count=len(lines))
        tol = np.maximum(config.match_tolerance_hz, config.match_tolerance_rel * np.abs(f))
        dist = np.abs(f - freq_hz)
        dist = np.where(dist <= tol, dist, np.inf)
        j = int(np.argmin(dist))
        if math.isfinite(float(dist[j])):
            line = lines[j]
            return Peak(
                freq_hz, amplitude_m, line.label, LINE, line.freq_hz, growth_rate_1_s, probe_id
            )
    return Peak(freq_hz, amplitude_m, "", UNEXPLAINED, math.nan, growth_rate_1_s, probe_id)


def merge_peaks(peaks: Sequence[Peak], config: MonitorConfig, max_peaks: int) -> tuple[Peak, ...]:
    """Strongest first; of peaks seen by several probes at the same frequency (within
    the matching tolerance) only the strongest is kept."""
    kept: list[Peak] = []
    for p in sorted(peaks, key=lambda p: p.amplitude_m, reverse=True):
        if any(abs(p.freq_hz - q.freq_hz) <= config.match_tolerance(q.freq_hz) for q in kept):
            continue
        kept.append(p)
        if len(kept) >= max_peaks:
            break
    return tuple(kept)
