"""The fast paths of the monitor give the same values as the plain computations.

Welch segments reused across windows (WelchEstimator / welch_spectra) and batched peak
search (find_peaks_many) against welch_spectrum / find_peaks; the bisection in
TimeSeries.since; the ring's absolute sample count; the incremental growth history
against the plain regression (log_slope); the cached sample-rate check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from disk_flutter_ros.monitor import MonitorConfig
from disk_flutter_ros.monitor.buffers import RingBuffer, TimeSeries
from disk_flutter_ros.monitor.growth import GrowthHistory, log_slope
from disk_flutter_ros.monitor.spectrum import (
    TINY_M,
    Spectrum,
    SpectrumRequest,
    WelchEstimator,
    find_peaks,
    find_peaks_many,
    welch_spectra,
    welch_spectrum,
)
from disk_flutter_ros.monitor.validate import rate_problem, sample_problems

FS = 2000.0
BAND = (2.0, 1.0, 1.5, 900.0)  # window_s, segment_s, min_freq_hz, max_freq_hz


def _signal(n: int, seed: int, offset: float = 0.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    return (
        offset
        + 20e-6 * np.sin(2 * np.pi * 37.3 * t)
        + 5e-6 * np.sin(2 * np.pi * 211.0 * t + 1.0)
        + 1e-7 * rng.standard_normal(n)
    )


def _same_spectrum(a: Spectrum | None, b: Spectrum | None) -> None:
    assert (a is None) == (b is None)
    if a is None or b is None:
        return
    for name in ("probe_id", "start_stamp_ns", "end_stamp_ns", "segments", "resolution_hz"):
        assert getattr(a, name) == getattr(b, name), name
    assert a.noise_floor_m == b.noise_floor_m
    for name in ("freq_hz", "amplitude_m", "line_amplitude_m"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y), name
        assert not y.flags.writeable


@pytest.mark.parametrize("offset", [0.0, 1e-3])
def test_reused_segments_give_the_plain_welch_spectrum(offset):
    """Windows ending every 0.1 s (frames of 0.05 s), filling up, a restart (new epoch)."""
    data = _signal(int(12 * FS), seed=3, offset=offset)
    est = WelchEstimator()
    frame = int(0.05 * FS)
    cap = int(2 * FS)
    epoch, start = 0, 0
    checked = 0
    for end in range(frame, data.size + 1, 2 * frame):
        if end == 6 * int(FS):  # a buffer restart: new numbering
            epoch, start = 1, end - frame
        window = data[max(start, end - cap) : end]
        idx = end - start  # absolute index just after the newest sample, in this epoch
        ns = end * 500_000
        got = est.spectrum("p", window, idx, epoch, FS, ns, 1000.0, *BAND)
        want = welch_spectrum("p", window, FS, ns, 1000.0, *BAND)
        _same_spectrum(want, got)
        checked += got is not None
    assert checked > 80


def test_batched_spectra_equal_one_by_one_and_need_their_own_estimators():
    streams = [_signal(int(5 * FS), seed=s) for s in range(3)]
    rates = [FS, FS, 1000.0]  # the third has another layout (grouped on its own)
    ests = [WelchEstimator() for _ in streams]
    for end in range(int(1.2 * FS), int(5 * FS) + 1, int(0.2 * FS)):
        reqs = [
            SpectrumRequest(e, f"p{i}", x[max(0, end - int(2 * FS)) : end], end, 0, r, end, 5.0)
            for i, (e, x, r) in enumerate(zip(ests, streams, rates, strict=True))
        ]
        for r, got in zip(reqs, welch_spectra(reqs, *BAND), strict=True):
            want = welch_spectrum(r.probe_id, r.samples, r.sample_rate_hz, end, 5.0, *BAND)
            _same_spectrum(want, got)
    with pytest.raises(ValueError):
        welch_spectra([reqs[0], reqs[0]], *BAND)


def test_too_little_data_or_band_gives_none_in_batches():
    est = WelchEstimator()
    short = SpectrumRequest(est, "p", np.zeros(10), 10, 0, FS, 1, 0.0)
    low_rate = SpectrumRequest(WelchEstimator(), "q", np.zeros(100), 100, 0, 8.0, 1, 0.0)
    assert welch_spectra([short, low_rate], *BAND) == [None, None]


def test_batched_peaks_equal_one_by_one():
    specs = []
    for seed in range(4):
        x = _signal(int(2 * FS), seed=seed)
        specs.append(welch_spectrum(f"p{seed}", x, FS, 10**9, 0.0, *BAND))
    # another bin count, and a spectrum without peaks
    specs.append(welch_spectrum("q", _signal(2000, seed=9), 1000.0, 10**9, 0.0, *BAND))
    specs.append(welch_spectrum("z", np.zeros(4000), FS, 10**9, 0.0, *BAND))
    for max_peaks in (1, 3, 8):
        many = find_peaks_many(specs, 6.0, 2e-7, max_peaks)
        assert many == [find_peaks(s, 6.0, 2e-7, max_peaks) for s in specs]
    assert [len(p) for p in many[:4]] == [2, 2, 2, 2]
    assert many[-1] == []


def _plain_since(ts: TimeSeries, t0: int) -> tuple[list[int], list[float]]:
    pairs = [(int(t), float(v)) for t, v in zip(ts._t, ts._v, strict=True)]
    order = [(ts._pos - ts.count + i) % ts.capacity for i in range(ts.count)]
    kept = [pairs[i] for i in order if pairs[i][0] >= t0]
    return [t for t, _ in kept], [v for _, v in kept]


@pytest.mark.parametrize("ordered", [True, False])
def test_time_series_since_by_bisection_equals_the_mask(ordered):
    rng = np.random.default_rng(4)
    ts = TimeSeries(7)
    t = 0
    for i in range(40):
        t = t + int(rng.integers(0, 3)) if ordered else int(rng.integers(0, 50))
        ts.append(t, float(i))
        for t0 in range(-1, 52, 3):
            got_t, got_v = ts.since(t0)
            want_t, want_v = _plain_since(ts, t0)
            assert got_t.tolist() == want_t and got_v.tolist() == want_v
    ts.clear()
    assert ts.since(0)[0].size == 0


def test_ring_counts_every_sample_written():
    rb = RingBuffer(4)
    rb.extend(np.arange(3.0))
    rb.extend(np.arange(10.0))
    assert rb.written == 13 and rb.latest(4).tolist() == [6.0, 7.0, 8.0, 9.0]
    rb.clear()
    rb.extend(np.ones(2))
    assert rb.written == 15 and rb.count == 2


def _spec(end_ns: int, line: np.ndarray, segments: int = 3) -> Spectrum:
    freq = np.arange(2.0, 2.0 + line.size)
    return Spectrum("p", end_ns - 10**9, end_ns, 0.0, 1.0, segments, freq, line, line, 0.0)


def _plain_rate(history: list[Spectrum], f: float, tol: float, window_s: float) -> float:
    last = history[-1]
    use = [
        s
        for s in history
        if s.grid_key == last.grid_key and s.end_stamp_ns >= last.end_stamp_ns - window_s * 1e9
    ]
    if len(use) < 5:
        return math.nan
    t = np.array([(s.end_stamp_ns - last.end_stamp_ns) * 1e-9 for s in use])
    amps = np.stack([s.line_amplitude_m for s in use]).astype(np.float32)
    lo = max(math.floor((f - tol - 2.0) / 1.0), 0)
    hi = min(math.ceil((f + tol - 2.0) / 1.0), last.freq_hz.size - 1)
    if hi < lo:
        return math.nan
    return log_slope(t, amps[:, lo : hi + 1].max(axis=1).astype(np.float64))


def test_growth_rates_equal_the_plain_regression():
    rng = np.random.default_rng(5)
    h = GrowthHistory(window_s=3.0, min_points=5, maxlen=12)
    history: list[Spectrum] = []
    freqs, tols = [3.0, 10.4, 30.0, 49.9, 200.0], [1.5, 2.0, 3.0, 1.5, 1.5]
    for i in range(40):
        segments = 2 if i < 6 else 3  # the grid key changes once (buffer filling up)
        line = 1e-6 * np.exp(0.3 * i * 0.2) * (1 + 0.1 * rng.random(50))
        s = _spec(10**10 + i * 200_000_000, line, segments)
        h.add(s)
        history.append(s)
        got = h.rates(freqs, tols)
        kept = history[-12:]  # the history holds maxlen spectra
        want = [_plain_rate(kept, f, tol, 3.0) for f, tol in zip(freqs, tols, strict=True)]
        assert np.allclose(got, want, rtol=1e-12, atol=0.0, equal_nan=True), (i, got, want)
    assert h.rates([], []) == []
    with pytest.raises(ValueError):
        h.rates([1.0], [])
    h.add(_spec(10**10, np.ones(50)))  # not later than the newest: history restarts
    assert all(math.isnan(g) for g in h.rates(freqs, tols))
    assert TINY_M > 0


def test_sample_checks_and_the_cached_rate_check():
    cfg = MonitorConfig()
    assert rate_problem(20000.0, cfg) is None
    assert rate_problem(20000.0, cfg) is None  # cached
    assert rate_problem(np.float64(20000.0), cfg) is None
    assert "too low" in str(rate_problem(3.0, cfg))
    assert "impossible" in str(rate_problem(float("nan"), cfg))
    assert "impossible" in str(rate_problem(True, cfg))
    x, problems = sample_problems(np.array([1e-6, -2e-6]), cfg)
    assert problems == {} and x is not None
    assert "2 of 3" in sample_problems([0.0, np.nan, np.inf], cfg)[1]["nan"]
    assert "saturated" in sample_problems([0.0, -cfg.saturation_m], cfg)[1]
