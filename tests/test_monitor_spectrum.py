"""Spectrum scaling, peak finding, matching peaks to predicted lines, buffers, growth."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_monitor_support import (
    F_ST01,
    Feeder,
    constant,
    f_bw30,
    f_fw20,
    fast_config,
    noise,
    real_map,
    toy_map,
)

from disk_flutter_ros.monitor import Monitor, MonitorConfig
from disk_flutter_ros.monitor.buffers import ProbeStream, RingBuffer, TimeSeries
from disk_flutter_ros.monitor.growth import log_slope
from disk_flutter_ros.monitor.matching import match_peak

from spectrum_reference import find_peaks, welch_spectrum

FS = 2000.0


def _spectrum(x, fs=FS):
    return welch_spectrum("p", x, fs, 10**10, 1000.0, 2.0, 1.0, 1.5, 900.0)


@pytest.mark.parametrize("freq", [10.0, 10.5, 37.3, 412.77])
def test_sine_amplitude_and_frequency_between_bins(freq):
    t = np.arange(int(2 * FS)) / FS
    rng = np.random.default_rng(1)
    x = 50e-6 * np.sin(2 * np.pi * freq * t + 0.3) + 1e-3 + 1e-7 * rng.standard_normal(t.size)
    spec = _spectrum(x)
    peaks = find_peaks(spec, 6.0, 2e-7, 8)
    assert len(peaks) == 1
    assert peaks[0].freq_hz == pytest.approx(freq, abs=0.05)
    assert peaks[0].amplitude_m == pytest.approx(50e-6, rel=0.03)
    assert spec.noise_floor_m < 1e-8  # the 1 mm offset (DC) is not in the band
    assert spec.segments == 3 and spec.resolution_hz == 1.0


def test_noise_only_has_no_peaks_and_small_peaks_are_ignored():
    rng = np.random.default_rng(2)
    x = 1e-6 * rng.standard_normal(int(2 * FS))
    assert find_peaks(_spectrum(x), 6.0, 2e-7, 8) == []
    t = np.arange(x.size) / FS
    weak = x + 1e-7 * np.sin(2 * np.pi * 50 * t)  # far below the noise floor x snr
    assert find_peaks(_spectrum(weak), 6.0, 2e-7, 8) == []
    strong = x + 20e-6 * np.sin(2 * np.pi * 50 * t)
    assert [round(p.freq_hz) for p in find_peaks(_spectrum(strong), 6.0, 2e-7, 8)] == [50]


def test_too_little_data_gives_no_spectrum():
    assert _spectrum(np.zeros(int(0.9 * FS))) is None
    assert _spectrum(np.zeros(int(1.0 * FS))) is not None


def test_match_labels_runout_and_unexplained_on_toy_map():
    fmap, cfg = toy_map(), MonitorConfig()
    speed = 1200.0
    lines = fmap.predicted_lines(speed)
    assert {ln.label for ln in lines} == {"BW(3,0)", "FW(2,0)", "ST(0,1)"}
    assert match_peak(f_bw30(speed) + 0.4, 1e-5, lines, speed, cfg).label == "BW(3,0)"
    assert match_peak(f_fw20(speed) - 0.6, 1e-5, lines, speed, cfg).label == "FW(2,0)"
    assert match_peak(F_ST01, 1e-5, lines, speed, cfg).label == "ST(0,1)"
    runout = match_peak(20.2, 1e-5, lines, speed, cfg)
    assert (runout.label, runout.kind, runout.line_freq_hz) == ("runout", "runout", 20.0)
    odd = match_peak(47.0, 1e-5, lines, speed, cfg)
    assert (odd.label, odd.kind) == ("", "unexplained") and math.isnan(odd.line_freq_hz)
    # Just outside the tolerance (max(1 Hz, 2 %)) -> unexplained.
    assert match_peak(f_bw30(speed) + 1.3, 1e-5, lines, speed, cfg).kind == "unexplained"
    # Relative tolerance at high frequency: 2 % of 1000 Hz = 20 Hz.
    assert (
        match_peak(1015.0, 1e-5, [lines[0].__class__("X", 1000.0, -1.0)], speed, cfg).label == "X"
    )


def test_runout_wins_over_a_line_at_the_same_frequency():
    fmap, cfg = toy_map(), MonitorConfig()
    speed = 4800.0 / 2  # 40 Hz runout
    lines = [fmap.predicted_lines(1000.0)[0].__class__("BW(9,9)", 40.3, -1.0)]
    assert match_peak(40.1, 1e-5, lines, speed, cfg).kind == "runout"
    assert match_peak(40.1, 1e-5, lines, math.nan, cfg).label == "BW(9,9)"


def _tone_signal(freqs_amps):
    n = noise(2e-7, seed=3)

    def signal(pid, t):
        x = n(t.size)
        for f, a in freqs_amps:
            x = x + a * np.sin(2 * np.pi * f * t)
        return x

    return signal


def test_monitor_matches_sines_on_toy_map_lines():
    speed = 1200.0
    tones = [(f_bw30(speed), 8e-6), (F_ST01, 6e-6), (speed / 60.0, 10e-6), (47.0, 4e-6)]
    mon = Monitor(toy_map(), fast_config())
    out = Feeder(mon, _tone_signal(tones), constant(speed)).run(3.0)
    last = out[-1]
    got = {round(p.freq_hz): (p.label, p.kind) for p in last.peaks}
    assert got == {
        round(f_bw30(speed)): ("BW(3,0)", "line"),
        80: ("ST(0,1)", "line"),
        20: ("runout", "runout"),
        47: ("", "unexplained"),
    }
    # The dominant is the strongest non-runout component (runout is not flutter).
    assert last.matched_line == "BW(3,0)"
    assert last.dominant_freq_hz == pytest.approx(f_bw30(speed), abs=0.1)
    assert last.amplitude_m == pytest.approx(8e-6, rel=0.05)
    assert last.matched_line_freq_hz == pytest.approx(f_bw30(speed), abs=0.01)
    assert last.spectrum is not None and last.spectrum.probe_id == "p0"


def test_monitor_runout_only_is_reported_as_runout():
    speed = 1200.0
    mon = Monitor(toy_map(), fast_config())
    last = Feeder(mon, _tone_signal([(speed / 60.0, 30e-6)]), constant(speed)).run(3.0)[-1]
    assert last.matched_line == "runout"
    assert last.dominant_freq_hz == pytest.approx(20.0, abs=0.05)


def test_sines_at_real_map_lines_get_their_labels():
    fmap = real_map()
    speed = 1700.0
    lines = [ln for ln in fmap.predicted_lines(speed) if 5.0 < ln.freq_hz < 400.0]
    # Well separated lines (>= 6 Hz from any other line and from the runout).
    others = np.array([ln.freq_hz for ln in fmap.predicted_lines(speed)] + [speed / 60.0])
    lone = [ln for ln in lines if np.sum(np.abs(others - ln.freq_hz) < 6.0) == 1][:3]
    assert len(lone) == 3
    tones = [(ln.freq_hz, (6e-6, 4e-6, 3e-6)[i]) for i, ln in enumerate(lone)]
    mon = Monitor(fmap, fast_config(max_freq_hz=900.0))
    last = Feeder(mon, _tone_signal(tones), constant(speed)).run(3.0)[-1]
    labels = {round(p.freq_hz, 1): p.label for p in last.peaks}
    for ln in lone:
        near = [lab for f, lab in labels.items() if abs(f - ln.freq_hz) < 0.3]
        assert near == [ln.label], (ln, labels)


def test_ring_buffer_keeps_newest_contiguous():
    rb = RingBuffer(5)
    rb.extend(np.arange(3.0))
    assert rb.latest(10).tolist() == [0.0, 1.0, 2.0]
    rb.extend(np.arange(3.0, 9.0))
    assert rb.latest(5).tolist() == [4.0, 5.0, 6.0, 7.0, 8.0]
    assert rb.latest(2).tolist() == [7.0, 8.0] and rb.last() == 8.0
    rb.extend(np.arange(100.0, 120.0))
    assert rb.latest(5).tolist() == [115.0, 116.0, 117.0, 118.0, 119.0]
    with pytest.raises(ValueError):
        rb.latest(3)[0] = 1.0  # read-only view


def test_time_series_since():
    ts = TimeSeries(4)
    for i in range(6):
        ts.append(i * 10, float(i))
    t, v = ts.since(25)
    assert t.tolist() == [30, 40, 50] and v.tolist() == [3.0, 4.0, 5.0]
    assert ts.last() == (50, 5.0)


def test_probe_stream_detects_gaps_overlaps_and_rate_changes():
    s = ProbeStream(window_s=1.0, gap_tolerance_s=0.001, gap_fill_max_s=0.05)
    x = np.ones(100)
    ns = 1_000_000_000
    assert s.push(0, 1000.0, x) == []
    assert s.push(100_000_000, 1000.0, x) == []  # contiguous (100 samples at 1 kHz)
    assert s.count == 200
    ev = s.push(220_000_000, 1000.0, x)  # 20 ms late: bridged
    assert [(e.kind, e.filled) for e in ev] == [("gap", True)] and s.count == 320
    ev = s.push(ns, 1000.0, x)  # 680 ms late: restart
    assert [(e.kind, e.filled) for e in ev] == [("gap", False)] and s.count == 100
    ev = s.push(ns + 50_000_000, 1000.0, x)  # starts before the previous frame ended
    assert [e.kind for e in ev] == ["overlap"] and s.count == 100
    ev = s.push(ns + 150_000_000, 500.0, x)
    assert [e.kind for e in ev] == ["rate_change"] and s.sample_rate_hz == 500.0
    assert s.push(ns + 350_000_000, 500.0, x) == []
    assert s.ring is not None and s.ring.capacity == 500  # bounded by window x rate


def test_log_slope_exact_for_exponential():
    t = np.linspace(0.0, 3.0, 16)
    assert log_slope(t, 1e-6 * np.exp(0.7 * t)) == pytest.approx(0.7)
    assert math.isnan(log_slope(t[:1], np.ones(1)))
