"""Amplitude spectrum of a probe (Welch average of Hann-windowed segments) and its peaks.

Scaling: ``amplitude_m[k]`` reads the amplitude of a sine centred on bin k (m);
``line_amplitude_m[k]`` is the amplitude of a sine near bin k from the energy of the five
bins around it, which does not depend on where the sine falls between bins (Hann
scalloping removed); peak amplitudes and growth rates use it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

#: Bins on each side summed for the line amplitude (Hann main lobe: +-2 bins).
LOBE_BINS = 2
#: Smallest amplitude used in logarithms (m).
TINY_M = 1e-30


@dataclass(frozen=True, eq=False)
class Spectrum:
    """Amplitude spectrum of one probe over one window, restricted to the analysis band.

    Attributes
    ----------
    probe_id : str
        Probe the data came from.
    start_stamp_ns, end_stamp_ns : int
        Data time of the first sample of the window and just after its last (ns).
    speed_rpm : float
        Spindle speed (rpm) when the spectrum was computed (NaN if unknown).
    resolution_hz : float
        Bin spacing (Hz).
    segments : int
        Number of Welch segments averaged.
    freq_hz : ndarray
        Bin frequencies (Hz), read-only.
    amplitude_m : ndarray
        Single-sided amplitude per bin (m), read-only.
    line_amplitude_m : ndarray
        Amplitude of a line near each bin from the 5-bin energy (m), read-only.
    noise_floor_m : float
        Median of ``amplitude_m`` (m): the robust noise floor.
    """

    probe_id: str
    start_stamp_ns: int
    end_stamp_ns: int
    speed_rpm: float
    resolution_hz: float
    segments: int
    freq_hz: FloatArray
    amplitude_m: FloatArray
    line_amplitude_m: FloatArray
    noise_floor_m: float

    @property
    def grid_key(self) -> tuple[int, float, float, int]:
        """Identifies the bin grid and averaging (spectra with equal keys are comparable)."""
        f0 = float(self.freq_hz[0]) if self.freq_hz.size else math.nan
        return (self.segments, self.resolution_hz, f0, int(self.freq_hz.size))


@dataclass(frozen=True)
class RawPeak:
    """A spectral peak before matching: frequency (Hz), line amplitude (m), bin index."""

    freq_hz: float
    amplitude_m: float
    index: int


@functools.lru_cache(maxsize=8)
def _hann(n: int) -> tuple[FloatArray, float, float]:
    """Periodic (DFT-even) Hann window of length ``n`` (read-only), its sum and its energy."""
    w = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)
    w.flags.writeable = False
    return w, float(w.sum()), float(np.dot(w, w))


def segment_length(sample_rate_hz: float, segment_s: float) -> int:
    """Welch segment length in samples for a rate (Hz) and a duration (s)."""
    return max(round(segment_s * sample_rate_hz), 8)


def band_bins(
    sample_rate_hz: float, nperseg: int, min_freq_hz: float, max_freq_hz: float
) -> tuple[int, int]:
    """First and last rfft bin (inclusive) of the analysis band (may be empty: lo > hi)."""
    df = sample_rate_hz / nperseg
    lo = max(math.ceil(min_freq_hz / df), 1)
    hi = min(math.floor(max_freq_hz / df), nperseg // 2 - 1)
    return lo, hi


@functools.lru_cache(maxsize=64)
def _welch_grid(
    sample_rate_hz: float,
    n_samples: int,
    window_s: float,
    segment_s: float,
    min_freq_hz: float,
    max_freq_hz: float,
) -> tuple[int, int, int, int, int, int] | None:
    """Welch layout of the newest ``window_s`` of ``n_samples`` samples.

    Returns ``(nperseg, step, nseg, used, lo, hi)`` (segment length, hop, segments, samples
    used, band bins), or None when there is less than one segment or fewer than five bins.
    """
    nperseg = segment_length(sample_rate_hz, segment_s)
    lo, hi = band_bins(sample_rate_hz, nperseg, min_freq_hz, max_freq_hz)
    if hi - lo < 4 or n_samples < nperseg:
        return None
    step = max(nperseg // 2, 1)
    n_window = max(round(window_s * sample_rate_hz), nperseg)
    n = min(n_samples, n_window)
    nseg = 1 + (n - nperseg) // step
    used = nperseg + (nseg - 1) * step
    return nperseg, step, nseg, used, lo, hi


#: Segments transformed per FFT call: pocketfft transforms four rows at once (SIMD across
#: rows); more rows per call only add cache misses (a row and its transform: 320 kB at
#: 20 kHz and 1 s segments).
FFT_BATCH = 4


class _Scratch:
    """Reusable input and output arrays of a batch of transforms (fresh large arrays at
    every call cost page faults, more than the copies they avoid)."""

    def __init__(self) -> None:
        self._arrays: tuple[FloatArray, npt.NDArray[np.complex128]] | None = None

    def arrays(self, nperseg: int) -> tuple[FloatArray, npt.NDArray[np.complex128]]:
        if self._arrays is None or self._arrays[0].shape[1] != nperseg:
            self._arrays = (
                np.empty((FFT_BATCH, nperseg)),
                np.empty((FFT_BATCH, nperseg // 2 + 1), dtype=np.complex128),
            )
        return self._arrays


def _segment_powers(
    segs: Sequence[FloatArray], nbins: int, scratch: _Scratch | None = None
) -> list[FloatArray]:
    """``|rfft(hann * (seg - mean(seg)))|^2`` of each segment, bins ``0..nbins-1``."""
    nperseg = segs[0].size
    w, _, _ = _hann(nperseg)
    buf, spec = (scratch if scratch is not None else _Scratch()).arrays(nperseg)
    add, subtract, rfft = np.add.reduce, np.subtract, np.fft.rfft
    out: list[FloatArray] = []
    for i in range(0, len(segs), FFT_BATCH):
        chunk = segs[i : i + FFT_BATCH]
        k = len(chunk)
        data = buf[:k]
        for row, seg in zip(data, chunk, strict=True):
            # seg - seg.mean(): np.mean is this sum divided by the count, without its
            # Python-level overhead.
            subtract(seg, add(seg) / nperseg, out=row)
        data *= w
        X = rfft(data, axis=1, out=spec[:k])[:, :nbins]  # = scipy.fft.rfft, bit for bit
        power = X.real**2
        power += X.imag**2
        out.extend(power)
    return out


@functools.lru_cache(maxsize=16)
def _band_layout(
    fs: float, nperseg: int, lo: int, hi: int
) -> tuple[IntArray, IntArray, tuple[int, int, int, int] | None, FloatArray]:
    """Lobe sum bounds (indices into the cumulative sum of ``P[a:]``, ``a = lo - LOBE_BINS``
    clipped at 0), the same bounds as two slices when neither is clipped at an end (the
    usual case), and the bin frequencies (read-only) of the band ``lo..hi``."""
    a = max(lo - LOBE_BINS, 0)
    size = min(hi + LOBE_BINS, nperseg // 2) + 1 - a
    k = np.arange(lo, hi + 1) - a
    left = np.maximum(k - LOBE_BINS, 0)
    right = np.minimum(k + LOBE_BINS + 1, size)
    slices = None
    if np.array_equal(left, k - LOBE_BINS) and np.array_equal(right, k + LOBE_BINS + 1):
        slices = (int(right[0]), int(right[-1]) + 1, int(left[0]), int(left[-1]) + 1)
    freq = np.arange(lo, hi + 1, dtype=np.float64) * (fs / nperseg)
    for arr in (left, right, freq):
        arr.flags.writeable = False
    return left, right, slices, freq


def _row_medians(a: FloatArray, finite: npt.NDArray[np.bool_]) -> list[float]:
    """``np.median`` of each row of ``a`` (same values: the middle order statistics);
    ``finite[i]`` False when row i may hold a NaN."""
    n = a.shape[1]
    if n == 0:
        return [float(np.median(r)) for r in a]  # NaN, with numpy's warning
    h = n // 2
    part = a.copy()  # np.partition, without its Python-level wrapper
    if n % 2:
        part.partition(h, axis=1)
        out = part[:, h].tolist()
    else:
        part.partition((h - 1, h), axis=1)
        out = ((part[:, h - 1] + part[:, h]) / 2.0).tolist()
    for i in np.flatnonzero(~finite).tolist():
        out[i] = float(np.median(a[i]))  # NaN as numpy gives it, if there is one
    return out


def _spectra_from_power(
    probe_ids: Sequence[str],
    P: FloatArray,
    fs: float,
    nperseg: int,
    nseg: int,
    used: int,
    lo: int,
    hi: int,
    end_stamps_ns: Sequence[int],
    speeds_rpm: Sequence[float],
) -> list[Spectrum]:
    """Spectra from the Welch-averaged powers ``P`` (one row each, bins ``0..hi + LOBE``)
    of windows with the same layout. Their arrays are read-only rows of shared arrays."""
    _, w_sum, w_energy = _hann(nperseg)
    left, right, slices, freq = _band_layout(fs, nperseg, lo, hi)
    Pb = P[:, max(lo - LOBE_BINS, 0) :]
    csum = np.empty((P.shape[0], Pb.shape[1] + 1))
    csum[:, 0] = 0.0
    Pb.cumsum(axis=1, out=csum[:, 1:])
    if slices is not None:
        r0, r1, l0, l1 = slices
        lobe = csum[:, r0:r1] - csum[:, l0:l1]
    else:
        lobe = csum[:, right] - csum[:, left]
    # 2 sqrt(P) / w_sum and 2 sqrt(lobe / (nperseg w_energy)), in place (same values).
    amp = np.sqrt(P[:, lo : hi + 1])
    amp *= 2.0
    amp /= w_sum
    line = lobe  # a new array
    line /= nperseg * w_energy
    np.sqrt(line, out=line)
    line *= 2.0
    amp.flags.writeable = False
    line.flags.writeable = False
    # A NaN power anywhere in the band makes its total (the last cumulative sum) NaN.
    noise = _row_medians(amp, np.isfinite(csum[:, -1]))
    span_ns = round(used * 1e9 / fs)
    return [
        Spectrum(
            probe_id=pid,
            start_stamp_ns=int(end_ns - span_ns),
            end_stamp_ns=int(end_ns),
            speed_rpm=float(speed),
            resolution_hz=fs / nperseg,
            segments=int(nseg),
            freq_hz=freq,
            amplitude_m=amp[i],
            line_amplitude_m=line[i],
            noise_floor_m=noise[i],
        )
        for i, (pid, end_ns, speed) in enumerate(
            zip(probe_ids, end_stamps_ns, speeds_rpm, strict=True)
        )
    ]


class WelchEstimator:
    """The Welch segments of one stream, each transformed once (see :func:`welch_spectra`).

    Successive windows of a stream overlap, and so do their 50 %-overlapping segments:
    a segment that starts at the same sample as one of an earlier window has the same
    power spectrum, so it is kept (keyed by the absolute index of its first sample) and
    reused instead of being transformed again.
    """

    def __init__(self) -> None:
        self._layout: tuple[object, ...] | None = None
        self._powers: dict[int, FloatArray] = {}
        self._scratch = _Scratch()


class SpectrumRequest(NamedTuple):
    """One window for :func:`welch_spectra`.

    ``samples`` are the stream's newest samples (oldest first); the last one has the
    absolute index ``end_index - 1``. The caller numbers the samples of a stream and
    changes ``epoch`` whenever the numbering restarts or the data of an index may differ
    (a buffer restart, another sample rate); the estimator's kept segments are then
    dropped.
    """

    estimator: WelchEstimator
    probe_id: str
    samples: FloatArray
    end_index: int
    epoch: int
    sample_rate_hz: float
    end_stamp_ns: int
    speed_rpm: float


def welch_spectra(
    requests: Sequence[SpectrumRequest],
    window_s: float,
    segment_s: float,
    min_freq_hz: float,
    max_freq_hz: float,
) -> list[Spectrum | None]:
    """The Welch amplitude spectrum of the newest ``window_s`` of each request's samples
    (``window_s``, ``segment_s``: data span and segment length, s, Hann window, 50 %
    overlap; the band ``min_freq_hz`` to ``max_freq_hz``), computed together.

    Each request's estimator keeps the segment powers of its stream, so only the segments
    not seen in an earlier window are transformed; the new segments of all the requests
    are transformed together, and the windows of the same layout are scaled, summed and
    searched for medians as one array. Each request needs its own estimator (the
    estimators of one call must not be in use elsewhere at the same time).
    """
    if len({id(r.estimator) for r in requests}) != len(requests):
        raise ValueError("each request needs its own WelchEstimator")
    out: list[Spectrum | None] = [None] * len(requests)
    # 1. Layouts, and the segments each window still lacks.
    todo: dict[tuple[int, int], list[tuple[WelchEstimator, int, FloatArray]]] = {}
    groups: dict[tuple[float, int, int, int, int, int], list[tuple[int, list[int]]]] = {}
    for i, r in enumerate(requests):
        fs = float(r.sample_rate_hz)
        samples = r.samples
        grid = _welch_grid(fs, samples.size, window_s, segment_s, min_freq_hz, max_freq_hz)
        if grid is None:
            continue
        nperseg, step, nseg, used, lo, hi = grid
        nbins = min(hi + LOBE_BINS, nperseg // 2) + 1
        est = r.estimator
        layout = (r.epoch, fs, nperseg, step, nbins)
        powers = est._powers
        if layout != est._layout:
            est._layout = layout
            powers.clear()
        first = r.end_index - used  # absolute index of the window's first sample
        starts = [first + j * step for j in range(nseg)]
        for key in [s for s in powers if s < first]:
            del powers[key]  # segments before the window are never used again
        base = samples.size - used
        for j, s in enumerate(starts):
            if s not in powers:
                seg = samples[base + j * step : base + j * step + nperseg]
                todo.setdefault((nperseg, nbins), []).append((est, s, seg))
        groups.setdefault((fs, nperseg, nseg, used, lo, hi), []).append((i, starts))
    # 2. One transform of every new segment of the same length.
    for (_, nbins), segs in todo.items():
        new = _segment_powers([seg for *_, seg in segs], nbins, segs[0][0]._scratch)
        for row, (est, s, _) in enumerate(segs):
            est._powers[s] = new[row]
    # 3. Average and scale the windows of each layout together.
    for (fs, nperseg, nseg, used, lo, hi), members in groups.items():
        nbins = min(hi + LOBE_BINS, nperseg // 2) + 1
        P = np.empty((len(members), nbins))
        for row, (i, starts) in enumerate(members):
            powers = requests[i].estimator._powers
            # np.mean over the segments: the same additions in the same order.
            acc = P[row]
            acc[...] = powers[starts[0]]
            for s in starts[1:]:
                acc += powers[s]
        P /= nseg
        reqs = [requests[i] for i, _ in members]
        specs = _spectra_from_power(
            [r.probe_id for r in reqs],
            P,
            fs,
            nperseg,
            nseg,
            used,
            lo,
            hi,
            [r.end_stamp_ns for r in reqs],
            [r.speed_rpm for r in reqs],
        )
        for (i, _), spec in zip(members, specs, strict=True):
            out[i] = spec
    return out


class PeakTable(NamedTuple):
    """The peaks of several spectra as arrays, one element per peak, ordered by spectrum
    and strongest first within each.

    ``spectrum`` is the index of the peak's spectrum in the sequence searched,
    ``bin_index`` its bin, ``freq_hz`` the interpolated frequency (Hz), ``amplitude_m``
    the line amplitude (m).
    """

    spectrum: IntArray
    bin_index: IntArray
    freq_hz: FloatArray
    amplitude_m: FloatArray


def _empty_table() -> PeakTable:
    none = np.empty(0, dtype=np.intp)
    return PeakTable(none, none, np.empty(0), np.empty(0))


def peak_table(
    spectra: Sequence[Spectrum], peak_snr: float, min_peak_amplitude_m: float, max_peaks: int
) -> PeakTable:
    """The peaks of each spectrum above ``peak_snr`` times its median noise floor, as one
    :class:`PeakTable`; spectra with the same number of bins are searched as one array.

    A peak is a bin that is the largest of the five around it, with amplitude at least
    ``peak_snr * noise_floor_m`` and line amplitude at least ``min_peak_amplitude_m``.
    Its frequency is refined by Gaussian (log-parabolic) interpolation over three bins.
    At most ``max_peaks`` per spectrum, strongest first.
    """
    by_size: dict[int, list[int]] = {}
    for i, spec in enumerate(spectra):
        n = spec.amplitude_m.size
        if n >= 3:
            by_size.setdefault(n, []).append(i)
    parts = [
        _peak_rows(spectra, members, n, peak_snr, min_peak_amplitude_m, max_peaks)
        for n, members in by_size.items()
    ]
    if not parts:
        return _empty_table()
    if len(parts) == 1:
        return parts[0]
    cols = [np.concatenate(c) for c in zip(*parts, strict=True)]
    order = np.argsort(cols[0], kind="stable")
    return PeakTable(*(c[order] for c in cols))


#: Offsets of the three bins of the peak interpolation.
_AROUND = np.array([[-1], [0], [1]])


def _peak_rows(
    spectra: Sequence[Spectrum],
    members: Sequence[int],
    n: int,
    peak_snr: float,
    min_peak_amplitude_m: float,
    max_peaks: int,
) -> PeakTable:
    """The peaks of ``spectra[i]`` for ``i`` in ``members`` (each with ``n >= 3`` bins)."""
    group = [spectra[i] for i in members]
    m, w = len(group), n + 2 * LOBE_BINS
    # The spectra one after another, each between two bins of -inf on either side, as
    # one flat array: a neighbour test is then one comparison of two shifted slices, and
    # bins beyond the ends never pass a test nor fail one.
    amp = np.full((m, w), -np.inf)
    line = np.full((m, w), -np.inf)
    for i, spec in enumerate(group):
        amp[i, LOBE_BINS:-LOBE_BINS] = spec.amplitude_m
        line[i, LOBE_BINS:-LOBE_BINS] = spec.line_amplitude_m
    thresholds = [peak_snr * spec.noise_floor_m for spec in group]
    ok = (amp >= np.array(thresholds)[:, None]).reshape(-1)
    a, la = amp.reshape(-1), line.reshape(-1)
    ok &= la >= min_peak_amplitude_m
    if not all(t > 0 for t in thresholds):
        ok &= a > 0
    # Largest of the five bins around it (ties allowed) and above its left neighbour.
    v, core = a[2:-2], ok[2:-2]
    core &= v > a[1:-3]
    core &= v >= a[:-4]
    core &= v >= a[3:-1]
    core &= v >= a[4:]
    flat = np.flatnonzero(ok)
    if flat.size == 0:
        return _empty_table()
    amps = la[flat]
    # Strongest first (by line amplitude) in each spectrum (ties: the higher bin first),
    # as many as allowed: sorted by amplitude (the reversed array, so equal ones keep the
    # higher bin first), then by spectrum, both stable.
    order = flat.size - 1 - (-amps[::-1]).argsort(kind="stable")
    order = order[(flat[order] // w).argsort(kind="stable")]
    flat, amps = flat[order], amps[order]
    rows = flat // w
    if rows.size > max_peaks:
        keep = np.arange(rows.size) - rows.searchsorted(rows) < max_peaks
        flat, amps, rows = flat[keep], amps[keep], rows[keep]
    cols = flat - rows * w - LOBE_BINS
    # Gaussian interpolation on the log amplitudes of the three bins around each peak
    # (an edge bin has no interpolation: its out-of-range neighbours are never used).
    lm, l0, lp = np.log(np.maximum(a[flat + _AROUND], TINY_M))
    denom = lm - 2.0 * l0 + lp
    interp = (cols > 0) & (cols < n - 1) & (denom < 0)
    delta = np.zeros(rows.size)
    if interp.any():
        d = 0.5 * (lm[interp] - lp[interp]) / denom[interp]
        delta[interp] = np.minimum(np.maximum(d, -0.5), 0.5)
    freq = group[0].freq_hz
    if all(s.freq_hz is freq for s in group):
        f = freq[cols]
    else:
        f = np.stack([s.freq_hz for s in group])[rows, cols]
    res = group[0].resolution_hz
    if all(s.resolution_hz == res for s in group):
        f += delta * res
    else:
        f += delta * np.array([s.resolution_hz for s in group])[rows]
    return PeakTable(np.asarray(members, dtype=np.intp)[rows], cols, f, amps)
