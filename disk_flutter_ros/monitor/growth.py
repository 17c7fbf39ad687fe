"""Growth rate of a spectral component: slope of its log amplitude against data time.

For an envelope ``A exp(sigma t)`` every fixed-length window's amplitude estimate scales
with ``exp(sigma t_end)``, so the regression slope of ``ln(amplitude)`` on the windows'
end times is ``sigma`` (1/s) with no bias from the window length. Only spectra with the
same bin grid and number of averaged segments are compared.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from .spectrum import TINY_M, Spectrum

FloatArray = npt.NDArray[np.float64]


def log_slope(t_s: FloatArray, amplitude_m: FloatArray) -> float:
    """Least-squares slope of ``ln(amplitude_m)`` against ``t_s`` (1/s); NaN if undefined."""
    if t_s.size < 2:
        return math.nan
    tc = t_s - t_s.mean()
    ss = float(np.dot(tc, tc))
    if ss <= 0.0:
        return math.nan
    y = np.log(np.maximum(amplitude_m, TINY_M))
    return float(np.dot(tc, y - y.mean()) / ss)


class GrowthHistory:
    """The recent spectra of one probe, for growth rates of any component.

    Parameters
    ----------
    window_s : float
        Regression span (s, data time).
    min_points : int
        Spectra needed in the span before a rate is given.
    maxlen : int
        Spectra kept (bounds the memory).
    """

    def __init__(self, window_s: float, min_points: int, maxlen: int) -> None:
        self._window_ns = round(window_s * 1e9)
        self._min_points = min_points
        self._hist: deque[Spectrum] = deque(maxlen=max(maxlen, min_points))
        self._stack: tuple[FloatArray, npt.NDArray[np.float32]] | None = None

    def clear(self) -> None:
        self._hist.clear()
        self._stack = None

    def add(self, spec: Spectrum) -> None:
        """Add the newest spectrum (its end stamp must be later than the previous one's)."""
        if self._hist and spec.end_stamp_ns <= self._hist[-1].end_stamp_ns:
            self._hist.clear()
        self._hist.append(spec)
        self._stack = None

    def _comparable(self) -> tuple[FloatArray, npt.NDArray[np.float32]] | None:
        if self._stack is None and self._hist:
            last = self._hist[-1]
            key = last.grid_key
            t0 = last.end_stamp_ns - self._window_ns
            use = [s for s in self._hist if s.grid_key == key and s.end_stamp_ns >= t0]
            if len(use) >= self._min_points:
                t = np.array([(s.end_stamp_ns - last.end_stamp_ns) * 1e-9 for s in use])
                self._stack = (t, np.stack([s.line_amplitude_m for s in use]).astype(np.float32))
        return self._stack

    def rates(self, freqs_hz: Sequence[float], tolerances_hz: Sequence[float]) -> list[float]:
        """Growth rate (1/s) of the strongest component within the tolerance of each
        frequency; NaN while fewer than ``min_points`` comparable spectra exist."""
        stack = self._comparable()
        if stack is None:
            return [math.nan for _ in freqs_hz]
        t, amps = stack
        last = self._hist[-1]
        f0, df, nb = float(last.freq_hz[0]), last.resolution_hz, last.freq_hz.size
        out = []
        for f, tol in zip(freqs_hz, tolerances_hz, strict=True):
            lo = max(math.floor((f - tol - f0) / df), 0)
            hi = min(math.ceil((f + tol - f0) / df), nb - 1)
            if hi < lo:
                out.append(math.nan)
                continue
            out.append(log_slope(t, amps[:, lo : hi + 1].max(axis=1).astype(np.float64)))
        return out
