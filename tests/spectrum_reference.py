"""Plain references of the monitor's fast paths, for the tests only.

welch_spectrum: the Welch spectrum of one window, every segment transformed anew (the
fast path, welch_spectra, keeps the segments it saw before). peaks_of: a PeakTable as
one list of peaks per spectrum.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from disk_flutter_ros.monitor.spectrum import (
    LOBE_BINS,
    PeakTable,
    RawPeak,
    Spectrum,
    _segment_powers,
    _spectra_from_power,
    _welch_grid,
)

FloatArray = np.ndarray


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
    grid = _welch_grid(fs, samples.size, window_s, segment_s, min_freq_hz, max_freq_hz)
    if grid is None:
        return None
    nperseg, step, nseg, used, lo, hi = grid
    data = samples[samples.size - used :]
    segs = sliding_window_view(data, nperseg)[::step]
    # Only the bins of the band (plus the lobe) are needed, but a full rfft is cheapest.
    nbins = min(hi + LOBE_BINS, nperseg // 2) + 1
    P = np.mean(np.array(_segment_powers(list(segs), nbins)), axis=0)
    return _spectra_from_power(
        [probe_id], P[None, :], fs, nperseg, nseg, used, lo, hi, [end_stamp_ns], [speed_rpm]
    )[0]


def peaks_of(table: PeakTable, n_spectra: int) -> list[list[RawPeak]]:
    """The peaks of a :class:`PeakTable` as one list per spectrum (strongest first)."""
    out: list[list[RawPeak]] = [[] for _ in range(n_spectra)]
    for i, k, f, a in zip(
        table.spectrum.tolist(),
        table.bin_index.tolist(),
        table.freq_hz.tolist(),
        table.amplitude_m.tolist(),
        strict=True,
    ):
        out[i].append(RawPeak(f, a, k))
    return out


def find_peaks(
    spec: Spectrum, peak_snr: float, min_peak_amplitude_m: float, max_peaks: int
) -> list[RawPeak]:
    """The peaks of one spectrum (the monitor's peak_table of it alone)."""
    from disk_flutter_ros.monitor.spectrum import peak_table

    return peaks_of(peak_table([spec], peak_snr, min_peak_amplitude_m, max_peaks), 1)[0]
