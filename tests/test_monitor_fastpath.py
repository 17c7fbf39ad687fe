"""The fast paths of the monitor give the same values as the plain computations.

Welch segments reused across windows (WelchEstimator / welch_spectra) and batched peak
search (peak_table) against the plain welch_spectrum (tests/spectrum_reference.py) and a
plain bin-by-bin peak search; the bisection in TimeSeries.since; the ring's absolute sample
count; the incremental growth history against the plain regression (log_slope), and the
batched growth rates of several histories against one by one; matching and merging many
peaks at once against a plain one-peak labelling and a plain greedy merge; the cached
sample-rate check, float32 samples read as they are; the medians against np.median.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_monitor_support import toy_map

from disk_flutter_ros.monitor import MonitorConfig
from disk_flutter_ros.monitor.assessment import Peak
from disk_flutter_ros.monitor.buffers import RingBuffer, TimeSeries
from disk_flutter_ros.monitor.growth import GrowthHistory, growth_rates, log_slope
from disk_flutter_ros.monitor.lockin import _median
from disk_flutter_ros.monitor.matching import (
    line_table,
    match_peaks,
    merge_order,
    merge_peaks,
    runout_hz,
)
from disk_flutter_ros.monitor.spectrum import (
    TINY_M,
    RawPeak,
    Spectrum,
    SpectrumRequest,
    WelchEstimator,
    _row_medians,
    peak_table,
    welch_spectra,
)
from disk_flutter_ros.monitor.validate import rate_problem, sample_problems

from spectrum_reference import peaks_of, welch_spectrum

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
        request = SpectrumRequest(est, "p", window, idx, epoch, FS, ns, 1000.0)
        (got,) = welch_spectra([request], *BAND)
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


def test_batched_peaks_equal_the_plain_search_one_spectrum_at_a_time():
    """Spectra of two bin counts and one without peaks, searched together: each gets what
    the plain bin-by-bin search finds in it alone."""
    specs = []
    for seed in range(4):
        x = _signal(int(2 * FS), seed=seed)
        specs.append(welch_spectrum(f"p{seed}", x, FS, 10**9, 0.0, *BAND))
    specs.append(welch_spectrum("q", _signal(2000, seed=9), 1000.0, 10**9, 0.0, *BAND))
    specs.append(welch_spectrum("z", np.zeros(4000), FS, 10**9, 0.0, *BAND))
    for max_peaks in (1, 3, 8):
        many = peaks_of(peak_table(specs, 6.0, 2e-7, max_peaks), len(specs))
        assert many == [_plain_peaks(s, 6.0, 2e-7, max_peaks) for s in specs]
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
    assert rate_problem(20000.0, cfg) is None  # the same answer again
    assert rate_problem(np.float64(20000.0), cfg) is None
    assert "too low" in str(rate_problem(3.0, cfg))
    assert "impossible" in str(rate_problem(float("nan"), cfg))
    assert "impossible" in str(rate_problem(True, cfg))
    x, problems = sample_problems(np.array([1e-6, -2e-6]), cfg)
    assert problems == {} and x is not None
    assert "2 of 3" in sample_problems([0.0, np.nan, np.inf], cfg)[1]["nan"]
    assert "saturated" in sample_problems([0.0, -cfg.saturation_m], cfg)[1]


def _plain_peaks(spec: Spectrum, snr: float, min_amp: float, max_peaks: int) -> list[RawPeak]:
    """The peak search bin by bin: strong, largest of the five bins around it (bins beyond the
    ends count as -inf), above its left neighbour; strongest first (ties: higher bin)."""
    a, line, n = spec.amplitude_m.tolist(), spec.line_amplitude_m.tolist(), spec.freq_hz.size
    thr = snr * spec.noise_floor_m

    def at(k: int) -> float:
        return a[k] if 0 <= k < n else -math.inf

    found = []
    for k in range(n):
        strong = a[k] >= thr and line[k] >= min_amp and (thr > 0 or a[k] > 0)
        if strong and a[k] > at(k - 1) and all(a[k] >= at(j) for j in (k - 2, k + 1, k + 2)):
            found.append(k)
    found.sort(key=lambda k: (line[k], k), reverse=True)
    out = []
    for k in found[:max_peaks]:
        delta = 0.0
        if 0 < k < n - 1:
            lm, l0, lp = (math.log(max(a[j], TINY_M)) for j in (k - 1, k, k + 1))
            denom = lm - 2.0 * l0 + lp
            if denom < 0:
                delta = min(max(0.5 * (lm - lp) / denom, -0.5), 0.5)
        out.append(RawPeak(float(spec.freq_hz[k]) + delta * spec.resolution_hz, line[k], k))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_peak_search_equals_the_plain_search(seed):
    rng = np.random.default_rng(seed)
    specs = []
    for j in range(5):
        n = int(rng.integers(3000, 8000))
        t = np.arange(n) / FS
        x = 1e-7 * rng.standard_normal(n) + (1e-3 if j == 2 else 0.0)
        for _ in range(int(rng.integers(0, 12))):
            x += rng.uniform(1e-7, 3e-5) * np.sin(2 * np.pi * rng.uniform(1, 900) * t + j)
        spec = welch_spectrum(f"p{j}", x, FS, 10**9, 0.0, *BAND)
        assert spec is not None
        specs.append(spec)
    specs.append(welch_spectrum("q", _signal(3000, seed=seed), 1000.0, 10**9, 0.0, *BAND))
    for snr, min_amp, max_peaks in [(6.0, 2e-7, 8), (3.0, 0.0, 3), (0.0, 0.0, 20), (6.0, 2e-7, 0)]:
        want = [_plain_peaks(s, snr, min_amp, max_peaks) for s in specs]
        table = peak_table(specs, snr, min_amp, max_peaks)
        assert peaks_of(table, len(specs)) == want
        assert table.spectrum.tolist() == [i for i, w in enumerate(want) for _ in w]
        assert table.bin_index.tolist() == [p.index for w in want for p in w]
    assert peak_table([], 6.0, 2e-7, 8).freq_hz.size == 0


def test_batched_growth_rates_equal_one_history_at_a_time():
    rng = np.random.default_rng(8)
    hs = [GrowthHistory(window_s=3.0, min_points=5, maxlen=12) for _ in range(4)]
    for i in range(30):
        for k, h in enumerate(hs):
            if k == 3 and i < 20:
                continue  # a history filling up later: another selection (grouped alone)
            line = 1e-6 * np.exp((0.1 + 0.2 * k) * i * 0.2) * (1 + 0.1 * rng.random(50))
            h.add(_spec(10**10 + i * 200_000_000 + (k == 2), line))  # k = 2: other times
        which = np.repeat(np.arange(4), [3, 0, 2, 4])
        freqs = rng.uniform(-5.0, 60.0, which.size)  # some outside the grid (NaN)
        tols = rng.uniform(1.0, 3.0, which.size)
        got = growth_rates(hs, which, freqs, tols)
        want = np.concatenate(
            [hs[k].rates(freqs[which == k].tolist(), tols[which == k].tolist()) for k in range(4)]
        )
        assert np.array_equal(got, want, equal_nan=True), i
        if i == 29:
            assert np.isfinite(got).sum() >= 6
    assert growth_rates(hs, np.zeros(0, dtype=np.intp), np.zeros(0), np.zeros(0)).size == 0


def _plain_match_peak(freq_hz, amplitude_m, lines, speed_rpm, cfg, growth, probe_id):
    """One peak labelled the plain way (the reference): the nearest runout order within
    its tolerance, else the nearest predicted line within its tolerance, else unexplained."""
    if math.isfinite(speed_rpm) and speed_rpm > 0:
        best = None
        for k in range(1, cfg.runout_orders + 1):
            g = runout_hz(speed_rpm, k)
            d = abs(freq_hz - g)
            if d <= cfg.match_tolerance(g) and (best is None or d < best[0]):
                best = (d, g)
        if best is not None:
            return Peak(freq_hz, amplitude_m, "runout", "runout", best[1], growth, probe_id)
    near = None
    for ln in lines:
        d = abs(ln.freq_hz - freq_hz)
        if d <= cfg.match_tolerance(ln.freq_hz) and (near is None or d < near[0]):
            near = (d, ln)
    if near is not None:
        ln = near[1]
        return Peak(freq_hz, amplitude_m, ln.label, "line", ln.freq_hz, growth, probe_id)
    return Peak(freq_hz, amplitude_m, "", "unexplained", math.nan, growth, probe_id)


def test_matching_many_peaks_equals_match_peak():
    fmap, cfg = toy_map(), MonitorConfig(runout_orders=2)
    rng = np.random.default_rng(3)
    for speed in [math.nan, 0.0, 600.0, 1500.0, 2500.0, 99999.0]:
        lines = fmap.predicted_lines(speed) if math.isfinite(speed) else []
        table = line_table(lines, cfg)
        f = [ln.freq_hz + d for ln in lines for d in (0.0, 0.4, 3.0)]
        f += [speed / 60.0, speed / 30.0 + 0.1, 1.0, 7.77]
        f += rng.uniform(0.0, 200.0, 10).tolist()
        a = rng.uniform(1e-7, 1e-4, len(f)).tolist()
        g = rng.normal(size=len(f)).tolist()
        pid = [f"p{i % 3}" for i in range(len(f))]
        got = match_peaks(f, a, g, pid, table, speed, cfg)
        want = tuple(
            _plain_match_peak(f[i], a[i], lines, speed, cfg, g[i], pid[i]) for i in range(len(f))
        )
        assert got == want
        assert {p.kind for p in got} >= {"unexplained"}


def test_merge_order_equals_the_plain_greedy_merge():
    cfg = MonitorConfig()
    rng = np.random.default_rng(4)
    for trial in range(50):
        n = int(rng.integers(0, 40))
        f = rng.uniform(1.0, 80.0, n).round(1).tolist()  # close and equal frequencies
        a = rng.choice([1e-6, 2e-6, 3e-6], n).tolist()  # equal amplitudes: order kept
        peaks = [Peak(x, y, "", "unexplained") for x, y in zip(f, a, strict=True)]
        kept: list[Peak] = []
        for p in sorted(peaks, key=lambda p: p.amplitude_m, reverse=True):
            if any(abs(p.freq_hz - q.freq_hz) <= cfg.match_tolerance(q.freq_hz) for q in kept):
                continue
            kept.append(p)
            if len(kept) >= trial % 10:
                break
        order = merge_order(f, a, cfg, trial % 10)
        assert [peaks[i] for i in order] == kept
        assert merge_peaks(peaks, cfg, trial % 10) == tuple(kept)


def test_float32_samples_are_read_as_they_are():
    cfg = MonitorConfig()
    x32 = np.array([1e-6, -2e-6, 3e-7], dtype=np.float32)
    x, problems = sample_problems(x32, cfg)
    assert problems == {} and x is x32
    x, problems = sample_problems(x32.astype(np.float64), cfg)
    assert problems == {} and x is not None and x.dtype == np.float64
    bad = np.array([0.0, cfg.saturation_m], dtype=np.float32)
    assert sample_problems(bad, cfg)[1] == sample_problems(bad.astype(np.float64), cfg)[1]
    assert sample_problems(np.zeros(2, dtype=np.int16), cfg)[0].dtype == np.float64
    ring = RingBuffer(4)
    ring.extend(x32)
    assert ring.latest(3).tolist() == x32.astype(np.float64).tolist()


def test_medians_equal_numpy():
    rng = np.random.default_rng(6)
    for n in (1, 2, 5, 6, 1999, 2000):
        a = rng.random((3, n))
        a[1, : n // 2] = 0.5  # ties
        finite = np.isfinite(a).all(axis=1)
        assert _row_medians(a, finite) == [float(np.median(r)) for r in a]
        assert _median(a[0].tolist()) == float(np.median(a[0]))
    a = np.array([[1.0, np.nan, 2.0]])
    assert math.isnan(_row_medians(a, np.array([False]))[0])


def test_time_series_last_reads_back_what_was_stored():
    ts = TimeSeries(3)
    assert ts.last() is None
    ts.append(5, 1.5)
    assert ts.last() == (5, 1.5)
    ts.append(np.int64(7), np.float32(0.1))
    assert ts.last() == (7, float(np.float32(0.1)))
    assert type(ts.last()[0]) is int and type(ts.last()[1]) is float
    ts.clear()
    assert ts.last() is None
