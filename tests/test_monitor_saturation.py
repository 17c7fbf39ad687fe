"""Operator trust (issue 13): saturation by strong flutter is FLUTTER, not a sensor fault;
lock-in only with the speed held; safe-speed advice that says when it crosses a zone; the
future-stamp fault names the clock disagreement."""

from __future__ import annotations

import dataclasses
import math
import re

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

from disk_flutter_ros.monitor import Monitor, MonitorConfig
from disk_flutter_ros.monitor.recommend import recommend, stable_windows
from disk_flutter_ros.sim import SimConfig, Simulator, build_scenario
from disk_flutter_ros.sim.probes import default_probes
from disk_flutter_ros.solver.critical import CriticalSpeed
from disk_flutter_ros.vocabulary import State

BEYOND = "amplitude beyond the probe's range"


def _run_sim(scenario, model, fmap, system, monitor_cfg, fs=2000.0, n_probes=2):
    """Stream a simulated scenario into a Monitor at 10 Hz; the assessments and the
    largest |sample| each probe produced."""
    cfg = scenario.sim_config(SimConfig(sample_rate_hz=fs, excitation_bandwidth_hz=fs / 2))
    probes = default_probes(model)[:n_probes]
    sim = Simulator(model, probes=probes, config=cfg, seed=1, system=system)
    mon = Monitor(fmap, monitor_cfg(cfg.probe_range_m))
    out, peak, nxt = [], {}, 0
    for ev in sim.run(scenario.profile):
        while ev.stamp_ns >= nxt:
            out.append(mon.update(nxt))
            nxt += NS // 10
        if hasattr(ev, "samples_m"):
            peak[ev.probe_id] = max(peak.get(ev.probe_id, 0.0), float(np.abs(ev.samples_m).max()))
            mon.on_probe_frame(
                ev.probe_id, ev.stamp_ns, ev.sample_rate_hz, ev.samples_m, ev.radius_m, ev.angle_rad
            )
        elif hasattr(ev, "speed_rpm"):
            mon.on_speed(ev.stamp_ns, ev.speed_rpm)
    return out, peak, cfg


def test_flutter_beyond_the_probe_range_is_flutter_not_a_sensor_fault(
    default_model, default_map, system, zone
):
    sc = build_scenario("saturating-flutter", default_map)
    out, peak, cfg = _run_sim(
        sc, default_model, default_map, system, lambda r: MonitorConfig(saturation_m=r)
    )
    # The probe range is below the flutter's limit-cycle amplitude (independent of the
    # monitor: the simulator's Landau level a* = saturation_amplitude * sqrt(sigma)).
    a_star = cfg.saturation_amplitude_m * math.sqrt(zone.max_growth_rate_1_s)
    assert cfg.probe_range_m < 0.6 * a_star
    # The flutter did drive a probe to its full scale ...
    assert max(peak.values()) >= np.float32(cfg.probe_range_m)
    # ... and the monitor never read it as a sensor fault.
    assert not any(a.state is State.SENSOR_FAULT for a in out)
    assert not any("saturated:" in f for a in out for f in a.faults)
    beyond = [a for a in out if BEYOND in a.message]
    assert beyond and {a.state for a in beyond} <= {State.FLUTTER, State.LOCKED_IN}
    assert "saturated at" in beyond[0].message and "zone" in beyond[0].message
    # The same run with a probe range the flutter does not reach: the same states
    # (the saturation only changes the message).
    sc_wide = dataclasses.replace(sc, probe_range_m=None)
    out_wide, peak_wide, cfg_wide = _run_sim(
        sc_wide, default_model, default_map, system, lambda r: MonitorConfig(saturation_m=r)
    )
    assert max(peak_wide.values()) < cfg_wide.probe_range_m
    assert not any(BEYOND in a.message for a in out_wide)
    flutter = {i for i, a in enumerate(out_wide) if a.state is State.FLUTTER}
    flutter_sat = {i for i, a in enumerate(out) if a.state is State.FLUTTER}
    assert flutter and flutter <= flutter_sat


def _growing_outside_zone(sigma, a0, freq=30.0, quiet_probes=()):
    n = noise(2e-7, seed=41)

    def signal(pid, t):
        if pid in quiet_probes:
            return 1e-6 * np.sin(2 * np.pi * freq * t) + n(t.size)
        env = np.minimum(a0 * np.exp(sigma * t), 5e-3)
        # The probe's full scale: readings clip at the range (2 mm by default).
        return np.clip(env * np.sin(2 * np.pi * freq * t) + n(t.size), -2e-3, 2e-3)

    return signal


def test_a_rising_envelope_into_saturation_is_flutter_on_one_probe():
    # Outside every zone, alarm amplitude above the range: only the envelope tells.
    cfg = fast_config(flutter_amplitude_m=3e-3)
    mon = Monitor(toy_map(), cfg)
    out = Feeder(mon, _growing_outside_zone(1.0, 2e-5), constant(1200.0)).run(7.0)
    sat_t = math.log(2e-3 / 2e-5) / 1.0  # about 4.6 s: the envelope reaches the range
    after = [a for a in out if a.stamp_ns / NS > sat_t + 0.5]
    assert after and all(a.state is State.FLUTTER for a in after)
    assert all(BEYOND in a.message for a in after)
    assert not any(a.state is State.SENSOR_FAULT for a in out)


def test_two_probes_saturating_together_is_flutter():
    cfg = fast_config(flutter_amplitude_m=3e-3)
    n = noise(2e-7, seed=42)

    def pegged(pid, t):  # both jump to full scale at 3 s: no rising envelope to see
        x = 2e-6 * np.sin(2 * np.pi * 30 * t) + n(t.size)
        return np.where(t >= 3.0, np.clip(4e-3 * np.sin(2 * np.pi * 30 * t), -2e-3, 2e-3), x)

    mon = Monitor(toy_map(), cfg)
    out = Feeder(mon, pegged, constant(1200.0), probes=("p0", "p1")).run(6.0)
    late = [a for a in out if a.stamp_ns / NS > 4.5]
    assert all(a.state is State.FLUTTER and BEYOND in a.message for a in late)
    assert "probes p0, p1 saturated" in late[-1].message


@pytest.mark.parametrize("rising", [False, True])
def test_one_probe_saturating_while_the_other_reads_nothing_is_a_sensor_fault(rising):
    cfg = fast_config(flutter_amplitude_m=3e-3)
    if rising:
        signal = _growing_outside_zone(1.0, 2e-5, quiet_probes=("p1",))
    else:
        n = noise(2e-7, seed=43)

        def signal(pid, t):
            x = 2e-6 * np.sin(2 * np.pi * 30 * t) + n(t.size)
            return np.where((pid == "p0") & (t >= 3.0), 2e-3, x)

    mon = Monitor(toy_map(), cfg)
    out = Feeder(mon, signal, constant(1200.0), probes=("p0", "p1")).run(7.0)
    late = out[-5:]
    assert all(a.state is State.SENSOR_FAULT for a in late)
    assert any("probe p0: saturated" in f for f in late[-1].faults)
    assert not any(BEYOND in a.message for a in out)


def test_lock_in_only_with_the_speed_held():
    cfg = fast_config()
    n = noise(1e-6, seed=44)

    def strong(pid, t):  # a large vibration on the zone's frequency all along
        return 600e-6 * np.sin(2 * np.pi * ZONE_FREQ * t) + n(t.size)

    # A run-up through the 100 rpm wide zone at 10 rpm/s: two lock-in windows (6 s,
    # 60 rpm) fit inside it, but the speed keeps rising: flutter, not lock-in.
    mon = Monitor(toy_map(), cfg)
    f = Feeder(mon, strong, lambda t: 1995.0 + 10.0 * t)
    ramp = f.run(10.0)
    assert not any(a.state is State.LOCKED_IN or a.locked_in for a in ramp)
    assert any(a.state is State.FLUTTER for a in ramp)
    # The speed held inside the zone with the same vibration: locked in.
    t0 = f.t_ns / NS
    held_at = 1995.0 + 10.0 * t0
    f.speed = constant(held_at)
    held = f.run(9.0)
    locked = [a for a in held if a.state is State.LOCKED_IN]
    assert locked
    first = locked[0]
    assert first.stamp_ns / NS > t0  # only once the speed stopped rising
    m = re.search(r"held in the zone \(within (\d+) rpm for ([\d.]+) s\)", first.message)
    assert m, first.message
    assert int(m.group(1)) < cfg.lockin_min_speed_change_rpm


def test_lock_in_message_agrees_with_the_minimum_speed_change(default_map):
    """Every LOCKED_IN message of the lock-in and run-up scenarios' replays states a speed
    change consistent with lockin_min_speed_change_rpm."""
    cfg = fast_config()
    n = noise(1e-6, seed=45)
    mon = Monitor(toy_map(), cfg)
    sig = lambda pid, t: 150e-6 * np.sin(2 * np.pi * ZONE_FREQ * t) + n(t.size)  # noqa: E731
    f = Feeder(mon, sig, constant(2050.0))
    f.run(4.0)
    t0 = f.t_ns / NS
    f.speed = lambda t: 2050.0 + 30.0 * (t - t0)  # leave the zone at 30 rpm/s
    out = f.run(4.0)
    locked = [a for a in out if a.state is State.LOCKED_IN]
    assert locked
    for a in locked:
        m = re.search(r"left the zone, changing by (\d+) rpm", a.message)
        assert m, a.message
        assert int(m.group(1)) >= cfg.lockin_min_speed_change_rpm
        assert a.speed_rpm > 2100.0


def test_advice_never_crosses_a_zone_without_saying_so():
    fm = real_map()
    cfg = MonitorConfig()
    windows = stable_windows(fm, cfg)
    zone = min(fm.flutter_zones, key=lambda z: z.start_rpm)
    speed = zone.end_rpm + 51.0  # the 2525 rpm above the zone 2417-2474 rpm
    r = recommend(speed, windows, fm, cfg)
    assert r.recommended_rpm < zone.start_rpm  # the only window lies below the zone ...
    assert r.crossing  # ... and the advice says so, and how
    assert f"{zone.start_rpm:.0f}-{zone.end_rpm:.0f} rpm" in r.crossing
    assert "pass quickly" in r.crossing and "stop the saw" in r.crossing
    assert r.crossing in r.reason
    # In a stable window, or with a clear way: no crossing.
    w = windows[0]
    assert recommend(0.5 * (w.start_rpm + w.end_rpm), windows, fm, cfg).crossing == ""
    # The message names it too.
    mon = Monitor(fm, fast_config())
    near = zone.end_rpm + 0.5 * cfg.approach_margin_rpm  # APPROACHING: the message advises
    a = Feeder(mon, lambda pid, t: noise(2e-7, 46)(t.size), constant(near)).run(4.0)[-1]
    assert a.state is State.APPROACHING
    assert "on the way: flutter zone" in a.message and "pass quickly" in a.message


def test_advice_prefers_a_window_reachable_without_passing_a_critical_speed():
    # The toy map (zone 2000-2100 rpm, critical 1500 rpm) with another critical speed at
    # 1950 rpm: from 2010 rpm (in the zone) the nearest window edge is below, at 1905 rpm
    # (105 rpm, past the critical speed); the one above, 2175 rpm (165 rpm), is reachable.
    base = toy_map()
    extra = CriticalSpeed(3, 0, 1950.0 * math.pi / 30.0)
    fm = dataclasses.replace(base, critical_speeds=(*base.critical_speeds, extra))
    cfg = MonitorConfig()
    r = recommend(2010.0, stable_windows(fm, cfg), fm, cfg)
    assert r.recommended_rpm == pytest.approx(2175.0) and r.direction == 1
    assert r.crossing == ""
    # Without the extra critical speed the nearer edge below is taken, as before.
    r0 = recommend(2010.0, stable_windows(base, cfg), base, cfg)
    assert r0.recommended_rpm == pytest.approx(1925.0) and r0.crossing == ""
