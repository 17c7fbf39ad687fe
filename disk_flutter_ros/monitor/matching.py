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
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ..solver.flutter_map import PredictedLine
from ..vocabulary import PeakKind
from .assessment import Peak
from .config import MonitorConfig

FloatArray = npt.NDArray[np.float64]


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
    table = line_table(lines, config)
    return match_peaks(
        [freq_hz], [amplitude_m], [growth_rate_1_s], [probe_id], table, speed_rpm, config
    )[0]


class LineTable(NamedTuple):
    """Predicted lines with their frequencies (Hz) and matching tolerances (Hz) as arrays,
    for :func:`match_peaks`."""

    lines: tuple[PredictedLine, ...]
    freq_hz: FloatArray
    tolerance_hz: FloatArray


def line_table(lines: Sequence[PredictedLine], config: MonitorConfig) -> LineTable:
    """The :class:`LineTable` of ``lines``."""
    f = np.fromiter((ln.freq_hz for ln in lines), dtype=float, count=len(lines))
    tol = np.maximum(config.match_tolerance_hz, config.match_tolerance_rel * np.abs(f))
    return LineTable(tuple(lines), f, tol)


def match_peaks(
    freqs_hz: Sequence[float],
    amplitudes_m: Sequence[float],
    growth_rates_1_s: Sequence[float],
    probe_ids: Sequence[str],
    table: LineTable,
    speed_rpm: float,
    config: MonitorConfig,
) -> tuple[Peak, ...]:
    """:func:`match_peak` of each peak (same results) against the lines of ``table``;
    the peaks not on a runout line are matched to the lines as one array."""
    n = len(freqs_hz)
    out: list[Peak | None] = [None] * n
    runout: list[tuple[float, float]] = []
    if math.isfinite(speed_rpm) and speed_rpm > 0:
        for k in range(1, config.runout_orders + 1):
            g = runout_hz(speed_rpm, k)
            runout.append((g, config.match_tolerance(g)))
    rest: list[int] = []
    for i, f in enumerate(freqs_hz):
        best: tuple[float, float] | None = None
        for g, tol in runout:
            d = abs(f - g)
            if d <= tol and (best is None or d < best[0]):
                best = (d, g)
        if best is None:
            rest.append(i)
        else:
            out[i] = Peak(
                f,
                amplitudes_m[i],
                PeakKind.RUNOUT.value,
                PeakKind.RUNOUT,
                best[1],
                growth_rates_1_s[i],
                probe_ids[i],
            )
    nearest: list[int] = [-1] * len(rest)
    if rest and table.lines:
        fr = np.array([freqs_hz[i] for i in rest])
        dist = np.abs(table.freq_hz[None, :] - fr[:, None])
        dist = np.where(dist <= table.tolerance_hz, dist, np.inf)
        j = dist.argmin(axis=1)
        found = np.isfinite(dist[np.arange(j.size), j])
        nearest = np.where(found, j, -1).tolist()
    for i, j in zip(rest, nearest, strict=True):
        f, a, g, pid = freqs_hz[i], amplitudes_m[i], growth_rates_1_s[i], probe_ids[i]
        if j >= 0:
            line = table.lines[j]
            out[i] = Peak(f, a, line.label, PeakKind.LINE, line.freq_hz, g, pid)
        else:
            out[i] = Peak(f, a, "", PeakKind.UNEXPLAINED, math.nan, g, pid)
    return tuple(p for p in out if p is not None)


def merge_order(
    freqs_hz: Sequence[float],
    amplitudes_m: Sequence[float],
    config: MonitorConfig,
    max_peaks: int,
) -> list[int]:
    """Indices of the peaks :func:`merge_peaks` keeps, in its order (strongest first)."""
    tol_hz, rel = config.match_tolerance_hz, config.match_tolerance_rel
    kept: list[int] = []
    near: list[tuple[float, float]] = []  # kept frequencies and their tolerances (Hz)
    for i in sorted(range(len(amplitudes_m)), key=amplitudes_m.__getitem__, reverse=True):
        f = freqs_hz[i]
        for q, t in near:
            if abs(f - q) <= t:
                break
        else:
            kept.append(i)
            if len(kept) >= max_peaks:
                break
            near.append((f, max(tol_hz, rel * abs(f))))  # config.match_tolerance(f)
    return kept


def merge_peaks(peaks: Sequence[Peak], config: MonitorConfig, max_peaks: int) -> tuple[Peak, ...]:
    """Strongest first; of peaks seen by several probes at the same frequency (within
    the matching tolerance) only the strongest is kept."""
    order = merge_order(
        [p.freq_hz for p in peaks], [p.amplitude_m for p in peaks], config, max_peaks
    )
    return tuple(peaks[i] for i in order)
