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

from .buffers import NS_PER_S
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
            key = tuple([ends[j] - end for j in slots])
            tc, ss = centred_times(key)
            self._sel = _Selection(np.array(slots, dtype=np.intp), tc, ss, key)
        return self._sel

    def rates(self, freqs_hz: Sequence[float], tolerances_hz: Sequence[float]) -> list[float]:
        """Growth rate (1/s) of the strongest component within the tolerance of each
        frequency; NaN while fewer than ``min_points`` comparable spectra exist."""
        if len(freqs_hz) != len(tolerances_hz):
            raise ValueError("freqs_hz and tolerances_hz differ in length")
        f = np.asarray(freqs_hz, dtype=np.float64).reshape(-1)
        tol = np.asarray(tolerances_hz, dtype=np.float64).reshape(-1)
        which = np.zeros(f.size, dtype=np.intp)
        return growth_rates([self], which, f, tol).tolist()


def centred_times(rel_ns: tuple[int, ...]) -> tuple[FloatArray, float]:
    """Sample times (s) minus their mean, and their sum of squares, for a regression on
    stamps given relative to the newest (ns).

    The same stamps recur (every probe sampled together, every window of a steadily
    sampled stream), so results are kept in a bounded table (cleared when full) and shared:
    the array is read-only.
    """
    times = _TIMES.get(rel_ns)
    if times is None:
        t = np.array(rel_ns, dtype=np.float64) / NS_PER_S
        tc = t - np.add.reduce(t) / t.size  # t - t.mean() without np.mean's overhead
        tc.flags.writeable = False
        if len(_TIMES) >= _TIMES_MAX:
            _TIMES.clear()
        times = _TIMES[rel_ns] = (tc, float(np.dot(tc, tc)))
    return times


#: centred_times results by their relative stamps (bounded).
_TIMES: dict[tuple[int, ...], tuple[FloatArray, float]] = {}
_TIMES_MAX = 256

#: A bin grid: first bin (Hz), resolution (Hz), number of bins.
_Grid = tuple[float, float, int]


def growth_rates(
    histories: Sequence[GrowthHistory],
    which: IntArray,
    freqs_hz: FloatArray,
    tolerances_hz: FloatArray,
) -> FloatArray:
    """:meth:`GrowthHistory.rates` of ``histories[which[j]]`` at ``freqs_hz[j]`` within
    ``tolerances_hz[j]`` for each j (same values), as one array; ``which`` is
    non-decreasing (each history's frequencies together). Histories with the same bin
    grid whose comparable spectra end at the same relative times (the usual case: probes
    sampled together) are regressed together."""
    out = np.full(freqs_hz.size, math.nan)
    if not freqs_hz.size:
        return out
    bounds = which.searchsorted(np.arange(len(histories) + 1)).tolist()
    # Histories with frequencies and enough spectra, by bin grid and selection times.
    groups: dict[tuple[_Grid, tuple[int, ...]], list[tuple[int, int, GrowthHistory, _Selection]]]
    groups = {}
    for i, h in enumerate(histories):
        a, b = bounds[i], bounds[i + 1]
        if a == b:
            continue
        sel = h._comparable()
        if sel is None or sel.ss <= 0.0:
            continue
        last = h._specs[h._pos - 1]
        assert last is not None
        grid = (float(last.freq_hz[0]), last.resolution_hz, last.freq_hz.size)
        groups.setdefault((grid, sel.key), []).append((a, b, h, sel))
    for (grid, _), members in groups.items():
        f0, df, nb = grid
        # The frequencies of the members (one slice when they follow each other).
        runs = [(a, b) for a, b, _, _ in members]
        if all(runs[k][1] == runs[k + 1][0] for k in range(len(runs) - 1)):
            idx: slice | IntArray = slice(runs[0][0], runs[-1][1])
        else:
            idx = np.concatenate([np.arange(a, b) for a, b in runs])
        f, tol = freqs_hz[idx], tolerances_hz[idx]
        lo = np.floor((f - tol - f0) / df)
        np.maximum(lo, 0.0, out=lo)
        hi = np.ceil((f + tol - f0) / df)
        np.minimum(hi, nb - 1.0, out=hi)
        ok = hi >= lo  # False for NaN too
        all_ok = bool(ok.all())
        if not all_ok:  # left NaN; read bin 0 meanwhile
            lo[~ok] = 0.0
            hi[~ok] = 0.0
        lo_i, hi_i = lo.astype(np.intp), hi.astype(np.intp)
        # Bins lo..hi of each frequency (its last bin repeated up to the widest range).
        width = int(_MAX(hi_i - lo_i)) + 1
        cols = np.minimum(lo_i[:, None] + np.arange(width), hi_i[:, None])[:, :, None]
        # (frequencies, spectra): the largest line amplitude of the bins in each spectrum,
        # read history by history.
        parts = []
        k = 0
        for a, b, h, sel in members:
            rows = h._rows
            assert rows is not None
            parts.append(_MAX(rows[sel.slots[None, None, :], cols[k : k + b - a]], axis=1))
            k += b - a
        peak = parts[0] if len(parts) == 1 else np.concatenate(parts)
        sel = members[0][3]
        # log_slope of each row: ln(max(amplitude, TINY_M)) regressed on the times; sums
        # along the rows, so a row's value does not depend on the others.
        y = np.log(np.maximum(peak, TINY_M, dtype=np.float64))
        y -= (np.add.reduce(y, axis=1) / y.shape[1])[:, None]
        y *= sel.tc
        g = np.add.reduce(y, axis=1) / sel.ss
        if not all_ok:
            g[~ok] = math.nan
        out[idx] = g
    return out


#: ``x.max(axis)`` without its Python-level wrapper (same values).
_MAX = np.maximum.reduce


class _Selection(NamedTuple):
    """Comparable spectra: their slots, centred times (s), the times' sum of squares, and
    their end stamps relative to the newest (ns: equal keys, equal times)."""

    slots: IntArray
    tc: FloatArray
    ss: float
    key: tuple[int, ...]
