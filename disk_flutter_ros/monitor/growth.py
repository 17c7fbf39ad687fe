"""Growth rate of a spectral component: slope of its log amplitude against data time.

For an envelope ``A exp(sigma t)`` every fixed-length window's amplitude estimate scales
with ``exp(sigma t_end)``, so the regression slope of ``ln(amplitude)`` on the windows'
end times is ``sigma`` (1/s) with no bias from the window length. Only spectra with the
same bin grid and number of averaged segments are compared.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from .spectrum import TINY_M, Spectrum

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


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

    The line amplitudes are kept (as float32) in a ring of rows, so a rate only reads
    the bins it needs from the comparable rows, without restacking the history.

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
        self._cap = max(maxlen, min_points, 1)
        self._specs: list[Spectrum | None] = [None] * self._cap
        self._keys: list[tuple[int, float, float, int] | None] = [None] * self._cap
        self._ends = [0] * self._cap
        self._rows: npt.NDArray[np.float32] | None = None  # (cap, bins) line amplitudes
        self._pos = 0  # next slot
        self._count = 0
        self._slots: list[int] = []  # slots comparable with the newest, oldest first
        self._sel: _Selection | None = None

    def clear(self) -> None:
        self._specs = [None] * self._cap
        self._keys = [None] * self._cap
        self._pos = 0
        self._count = 0
        self._slots = []
        self._sel = None

    def add(self, spec: Spectrum) -> None:
        """Add the newest spectrum (its end stamp must be later than the previous one's)."""
        if self._count and spec.end_stamp_ns <= self._ends[self._pos - 1]:
            self.clear()
        nb = spec.line_amplitude_m.size
        rows = self._rows
        if rows is None or rows.shape[1] != nb:
            rows = self._rows = np.zeros((self._cap, nb), dtype=np.float32)
            for i, old in enumerate(self._specs):  # keep the rows of this width
                if old is not None and old.line_amplitude_m.size == nb:
                    rows[i] = old.line_amplitude_m
        key, end = spec.grid_key, spec.end_stamp_ns
        i = self._pos
        same_key = self._count > 0 and self._keys[i - 1] == key
        rows[i] = spec.line_amplitude_m
        self._specs[i] = spec
        self._keys[i] = key
        self._ends[i] = end
        self._pos = (i + 1) % self._cap
        self._count = min(self._count + 1, self._cap)
        # The spectra comparable with the newest: same grid key, end within the window.
        # Ends increase, so with the key unchanged they are those of the previous newest
        # still in the window (minus the slot just overwritten), then the new one.
        t0 = end - self._window_ns
        ends = self._ends
        if same_key:
            self._slots = [j for j in self._slots if j != i and ends[j] >= t0]
            self._slots.append(i)
        else:
            keys, cap, first = self._keys, self._cap, self._pos - self._count
            self._slots = [
                j % cap
                for j in range(first, first + self._count)
                if keys[j % cap] == key and ends[j % cap] >= t0
            ]
        self._sel = None

    def _comparable(self) -> _Selection | None:
        """The spectra comparable with the newest, if there are enough."""
        if self._sel is None and len(self._slots) >= self._min_points:
            slots, ends = self._slots, self._ends
            end = ends[slots[-1]]
            t = np.array([(ends[j] - end) * 1e-9 for j in slots])
            tc = t - np.add.reduce(t) / t.size  # t - t.mean()
            self._sel = _Selection(np.array(slots, dtype=np.intp), tc, float(np.dot(tc, tc)))
        return self._sel

    def rates(self, freqs_hz: Sequence[float], tolerances_hz: Sequence[float]) -> list[float]:
        """Growth rate (1/s) of the strongest component within the tolerance of each
        frequency; NaN while fewer than ``min_points`` comparable spectra exist."""
        if len(freqs_hz) != len(tolerances_hz):
            raise ValueError("freqs_hz and tolerances_hz differ in length")
        sel = self._comparable()
        if sel is None or not len(freqs_hz):
            return [math.nan for _ in freqs_hz]
        last = self._specs[self._pos - 1]
        assert last is not None and self._rows is not None
        f0, df, nb = float(last.freq_hz[0]), last.resolution_hz, last.freq_hz.size
        los, his, use = [], [], []
        for i, (f, tol) in enumerate(zip(freqs_hz, tolerances_hz, strict=True)):
            lo = max(math.floor((f - tol - f0) / df), 0)
            hi = min(math.ceil((f + tol - f0) / df), nb - 1)
            if hi >= lo:
                los.append(lo)
                his.append(hi)
                use.append(i)
        out = [math.nan] * len(freqs_hz)
        if not use or sel.ss <= 0.0:
            return out
        # Bins lo..hi of each frequency (its last bin repeated up to the widest range).
        lo_a, hi_a = np.array(los), np.array(his)
        cols = np.minimum(lo_a[:, None] + np.arange(int((hi_a - lo_a).max()) + 1), hi_a[:, None])
        peak = self._rows[sel.slots[:, None, None], cols].max(axis=2)  # (spectra, freqs)
        # log_slope of each column: ln(max(amplitude, TINY_M)) regressed on the times.
        y = np.log(np.maximum(peak, TINY_M, dtype=np.float64))
        y -= np.add.reduce(y, axis=0) / y.shape[0]
        for i, g in zip(use, ((sel.tc @ y) / sel.ss).tolist(), strict=True):
            out[i] = g
        return out


class _Selection(NamedTuple):
    """Comparable spectra: their slots, centred times (s) and the times' sum of squares."""

    slots: IntArray
    tc: FloatArray
    ss: float
