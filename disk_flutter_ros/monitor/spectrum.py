"""Amplitude spectrum of a probe (Welch average of Hann-windowed segments) and its peaks.

Scaling: ``amplitude_m[k]`` reads the amplitude of a sine centred on bin k (m);
``line_amplitude_m[k]`` is the amplitude of a sine near bin k from the energy of the five
bins around it, which does not depend on where the sine falls between bins (Hann
scalloping removed); peak amplitudes and growth rates use it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.fft
from numpy.lib.stride_tricks import sliding_window_view

FloatArray = npt.NDArray[np.float64]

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


def welch_spectrum(
    probe_id: str,
    samples: FloatArray,
    sample_rate_hz: float,
    end_stamp_ns: int,
    speed_rpm: float,
    window_s: float,
    segment_s: float,
    min_freq_hz: float,
    max_freq_hz: float,
) -> Spectrum | None:
    """Welch amplitude spectrum of the newest ``window_s`` of ``samples``.

    Parameters
    ----------
    probe_id : str
        Probe name, copied into the result.
    samples : ndarray
        Contiguous samples (m), oldest first.
    sample_rate_hz : float
        Sample rate (Hz).
    end_stamp_ns : int
        Data time just after the last sample (ns).
    speed_rpm : float
        Current speed (rpm), copied into the result.
    window_s, segment_s : float
        Data span and Welch segment length (s); segments overlap by 50 %.
    min_freq_hz, max_freq_hz : float
        Analysis band (Hz).

    Returns
    -------
    Spectrum or None
        None when there is less than one segment of data or the band holds fewer than
        five bins at this sample rate.
    """
    fs = float(sample_rate_hz)
    nperseg = segment_length(fs, segment_s)
    lo, hi = band_bins(fs, nperseg, min_freq_hz, max_freq_hz)
    if hi - lo < 4 or samples.size < nperseg:
        return None
    step = max(nperseg // 2, 1)
    n_window = max(round(window_s * fs), nperseg)
    n = min(samples.size, n_window)
    nseg = 1 + (n - nperseg) // step
    used = nperseg + (nseg - 1) * step
    data = samples[samples.size - used :]
    segs = sliding_window_view(data, nperseg)[::step]
    w, w_sum, w_energy = _hann(nperseg)
    detrended = segs - segs.mean(axis=1, keepdims=True)
    detrended *= w
    # Only the bins of the band (plus the lobe) are needed, but a full rfft is cheapest.
    X = scipy.fft.rfft(detrended, axis=1, overwrite_x=True, workers=1)
    a, b = max(lo - LOBE_BINS, 0), min(hi + LOBE_BINS, X.shape[1] - 1)
    Xb = X[:, : b + 1]
    P = np.mean(Xb.real**2 + Xb.imag**2, axis=0)
    Pb = P[a : b + 1]
    csum = np.concatenate(([0.0], np.cumsum(Pb)))
    k = np.arange(lo, hi + 1) - a
    left = np.maximum(k - LOBE_BINS, 0)
    right = np.minimum(k + LOBE_BINS + 1, Pb.size)
    lobe = csum[right] - csum[left]
    amp = 2.0 * np.sqrt(P[lo : hi + 1]) / w_sum
    line = 2.0 * np.sqrt(lobe / (nperseg * w_energy))
    freq = np.arange(lo, hi + 1, dtype=np.float64) * (fs / nperseg)
    for arr in (amp, line, freq):
        arr.flags.writeable = False
    start = int(end_stamp_ns - round(used * 1e9 / fs))
    return Spectrum(
        probe_id=probe_id,
        start_stamp_ns=start,
        end_stamp_ns=int(end_stamp_ns),
        speed_rpm=float(speed_rpm),
        resolution_hz=fs / nperseg,
        segments=int(nseg),
        freq_hz=freq,
        amplitude_m=amp,
        line_amplitude_m=line,
        noise_floor_m=float(np.median(amp)),
    )


def find_peaks(
    spec: Spectrum, peak_snr: float, min_peak_amplitude_m: float, max_peaks: int
) -> list[RawPeak]:
    """Peaks of ``spec`` above ``peak_snr`` times its median noise floor.

    A peak is a bin that is the largest of the five around it, with amplitude at least
    ``peak_snr * noise_floor_m`` and line amplitude at least ``min_peak_amplitude_m``.
    Its frequency is refined by Gaussian (log-parabolic) interpolation over three bins.

    Returns
    -------
    list of RawPeak
        At most ``max_peaks``, strongest first.
    """
    a = spec.amplitude_m
    n = a.size
    if n < 3:
        return []
    pad = np.concatenate((np.full(LOBE_BINS, -np.inf), a, np.full(LOBE_BINS, -np.inf)))
    windows = sliding_window_view(pad, 2 * LOBE_BINS + 1)
    is_max = (a >= windows.max(axis=1)) & (a > pad[LOBE_BINS - 1 : LOBE_BINS - 1 + n])
    threshold = peak_snr * spec.noise_floor_m
    cand = np.flatnonzero(
        is_max & (a >= threshold) & (a > 0) & (spec.line_amplitude_m >= min_peak_amplitude_m)
    )
    if cand.size == 0:
        return []
    order = cand[np.argsort(spec.line_amplitude_m[cand])[::-1]][:max_peaks]
    la = np.log(np.maximum(a, TINY_M))
    out = []
    for k in order:
        delta = 0.0
        if 0 < k < n - 1:
            denom = la[k - 1] - 2.0 * la[k] + la[k + 1]
            if denom < 0:
                delta = float(np.clip(0.5 * (la[k - 1] - la[k + 1]) / denom, -0.5, 0.5))
        f = float(spec.freq_hz[k]) + delta * spec.resolution_hz
        out.append(RawPeak(f, float(spec.line_amplitude_m[k]), int(k)))
    return out
