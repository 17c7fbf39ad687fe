"""Growth-rate estimate, FLUTTER inside a zone before the amplitude is large, lock-in."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_monitor_support import (
    NS,
    ZONE_FREQ,
    Feeder,
    constant,
    fast_config,
    noise,
    real_map,
    toy_map,
)

from disk_flutter_ros.monitor import Monitor
from disk_flutter_ros.vocabulary import State

IN_ZONE = 2050.0


def _growing(freq, sigma, a0, speed_rpm, runout_m=5e-6):
    n = noise(5e-7, seed=21)

    def signal(pid, t):
        env = a0 * np.exp(sigma * t)
        return (
            env * np.sin(2 * np.pi * freq * t)
            + runout_m * np.sin(2 * np.pi * speed_rpm / 60.0 * t)
            + n(t.size)
        )

    return signal


@pytest.mark.parametrize(("sigma", "a0"), [(0.4, 5e-6), (0.8, 2e-6), (1.6, 2e-7)])
def test_growth_estimate_within_20_percent(sigma, a0):
    mon = Monitor(toy_map(), fast_config())
    out = Feeder(mon, _growing(ZONE_FREQ, sigma, a0, IN_ZONE), constant(IN_ZONE)).run(4.5)
    last = out[-1]
    assert last.dominant_freq_hz == pytest.approx(ZONE_FREQ, abs=0.2)
    assert last.growth_rate_1_s == pytest.approx(sigma, rel=0.2)
    # The runout next to it does not grow.
    runout = [p for p in last.peaks if p.kind == "runout"]
    assert runout and abs(runout[0].growth_rate_1_s) < 0.1


def test_flutter_in_zone_before_the_amplitude_is_large():
    sigma, a0 = 0.8, 2e-6
    cfg = fast_config()
    mon = Monitor(toy_map(), cfg)
    out = Feeder(mon, _growing(ZONE_FREQ, sigma, a0, IN_ZONE), constant(IN_ZONE)).run(6.0)
    first = next(a for a in out if a.state is State.FLUTTER)
    t = first.stamp_ns / NS
    true_amplitude = a0 * math.exp(sigma * t)
    assert true_amplitude < 0.1 * cfg.flutter_amplitude_m
    assert first.in_zone and first.matched_line in ("BW(3,0)", "RW(2,0)")
    assert first.growth_rate_1_s > cfg.growth_threshold_1_s
    assert "FLUTTER at 2050 rpm in zone BW(3,0)+RW(2,0) 2000-2100 rpm" in first.message
    assert first.recommendation.direction == -1  # 2050 is nearer the lower edge + margin
    # The same component at a constant amplitude is not flutter (only "inside a zone").
    mon = Monitor(toy_map(), cfg)
    out = Feeder(mon, _growing(ZONE_FREQ, 0.0, 50e-6, IN_ZONE), constant(IN_ZONE)).run(6.0)
    assert {a.state for a in out[30:]} == {State.APPROACHING}
    assert "INSIDE flutter zone" in out[-1].message
    # Growing outside every zone (the map says stable there): not FLUTTER until large.
    mon = Monitor(toy_map(), cfg)
    out = Feeder(mon, _growing(30.0, sigma, a0, 1200.0), constant(1200.0)).run(6.0)
    assert State.FLUTTER not in {a.state for a in out}


def test_real_map_flutter_zone_is_detected():
    fmap = real_map()
    zone = max(fmap.flutter_zones, key=lambda z: z.width_rpm)
    speed = zone.peak_rpm if not zone.open_end else zone.start_rpm + 0.3 * zone.width_rpm
    unstable = [ln for ln in fmap.predicted_lines(speed) if ln.growth_rate_1_s > 0]
    assert unstable
    line = max(unstable, key=lambda ln: ln.growth_rate_1_s)
    sigma = min(line.growth_rate_1_s, 1.5)
    mon = Monitor(fmap, fast_config())
    out = Feeder(mon, _growing(line.freq_hz, sigma, 1e-6, speed), constant(speed)).run(5.0)
    flutter = [a for a in out if a.state is State.FLUTTER]
    assert flutter, [a.message for a in out[-3:]]
    a = flutter[0]
    assert a.in_zone and fmap.zone_at(speed) is not None
    assert a.zone_start_rpm <= speed <= a.zone_end_rpm
    assert a.growth_rate_1_s == pytest.approx(sigma, rel=0.25)
    assert a.amplitude_m < 100e-6


def _locked_signal(freq, amp=100e-6):
    n = noise(1e-6, seed=31)
    return lambda pid, t: amp * np.sin(2 * np.pi * freq * t) + n(t.size)


def test_lock_in_when_speed_ramps_and_the_frequency_stays():
    mon = Monitor(toy_map(), fast_config())
    f = Feeder(mon, _locked_signal(ZONE_FREQ), constant(IN_ZONE))
    steady = f.run(4.0)
    assert not any(a.locked_in for a in steady)  # the speed does not change: no lock-in
    t0 = f.t_ns / NS
    f.speed = lambda t: IN_ZONE + 30.0 * (t - t0)  # leave the zone at 30 rpm/s
    out = f.run(4.0)
    locked = [a for a in out if a.state is State.LOCKED_IN]
    assert locked
    assert locked[-1].locked_in and locked[-1].speed_rpm > 2100.0  # outside the zone
    assert "LOCKED-IN FLUTTER at 20.0 Hz" in locked[-1].message
    assert "2000-2100 rpm" in locked[-1].message


def test_a_lock_in_ends_when_its_vibration_fades_to_the_saws_own_line():
    """Locked at 100 um, the speed then held outside the zone: while the vibration on the
    locked frequency stays at half that it is still LOCKED_IN; once it falls to the saw's
    own 1 um line at the same frequency it is no lock-in any more (it used to stay
    LOCKED_IN for as long as that line was there)."""
    cfg = fast_config()
    mon = Monitor(toy_map(), cfg)
    f = Feeder(mon, _locked_signal(ZONE_FREQ), constant(IN_ZONE))
    f.run(4.0)
    t0 = f.t_ns / NS
    f.speed = lambda t: min(IN_ZONE + 30.0 * (t - t0), 2120.0)  # out of the zone, held
    assert any(a.state is State.LOCKED_IN for a in f.run(4.0))
    f.signal = _locked_signal(ZONE_FREQ, 50e-6)  # the limit cycle weakens, holds
    half = f.run(4.0)
    assert {a.state for a in half} == {State.LOCKED_IN}, [a.message for a in half[-2:]]
    f.signal = _locked_signal(ZONE_FREQ, 1e-6)  # only the saw's own line is left
    faded = f.run(6.0)
    assert faded[-1].state is not State.LOCKED_IN and not faded[-1].locked_in, faded[-1].message
    assert faded[-1].state in (State.OK, State.APPROACHING), faded[-1].message
    assert faded[-1].dominant_freq_hz == pytest.approx(ZONE_FREQ, abs=0.5)  # still there


def test_no_lock_in_when_the_frequency_follows_a_line():
    # RW(2,0) rises 1 Hz per 30 rpm; the speed ramps 30 rpm/s through the zone and the
    # vibration follows the line: 18.3 Hz -> 23.3 Hz, passing the zone frequency.
    rate = 30.0
    n = noise(1e-6, seed=32)

    def follows(pid, t):
        f0 = 20.0 + (2000.0 - 2050.0) / 30.0
        phase = 2 * np.pi * (f0 * t + 0.5 * (rate / 30.0) * t**2)
        return 100e-6 * np.sin(phase) + n(t.size)

    mon = Monitor(toy_map(), fast_config())
    out = Feeder(mon, follows, lambda t: 2000.0 + rate * t).run(5.0)
    assert not any(a.locked_in or a.state is State.LOCKED_IN for a in out)
    assert out[-1].matched_line == "RW(2,0)"
    # Control: the same ramp with the vibration held at the zone frequency locks in.
    mon = Monitor(toy_map(), fast_config())
    out = Feeder(mon, _locked_signal(ZONE_FREQ), lambda t: 2000.0 + rate * t).run(5.0)
    assert any(a.state is State.LOCKED_IN for a in out)


def test_no_lock_in_far_from_the_zone():
    """A steady line at the zone's frequency while the speed moves 1000 rpm below the zone
    is not lock-in (found by the soak: false LOCKED_IN at ~1330 rpm); the same vibration
    while the speed moves next to the zone is."""
    rate = 30.0
    far = 1000.0  # 1000 rpm below the zone 2000-2100 rpm: far beyond margin + hysteresis
    mon = Monitor(toy_map(), fast_config())
    out = Feeder(mon, _locked_signal(ZONE_FREQ), lambda t: far + rate * t).run(5.0)
    assert not any(a.locked_in or a.state is State.LOCKED_IN for a in out)
    # Control: ending just below the zone (within approach margin + hysteresis) locks in.
    cfg = fast_config()
    end = 2000.0 - 0.5 * (cfg.approach_margin_rpm + cfg.hysteresis_rpm)
    mon = Monitor(toy_map(), cfg)
    out = Feeder(mon, _locked_signal(ZONE_FREQ), lambda t: end - rate * (5.0 - t)).run(5.0)
    assert any(a.state is State.LOCKED_IN for a in out)
