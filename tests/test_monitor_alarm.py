"""Alarm state machine: priority, escalation, dwell, hysteresis; APPROACHING and RESONANCE."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from test_monitor_support import (
    CRITICAL_RPM,
    NS,
    ZONE_START,
    Feeder,
    constant,
    fast_config,
    noise,
    ramp,
    toy_map,
)

from disk_flutter_ros.monitor import Monitor
from disk_flutter_ros.monitor.alarm import AlarmStateMachine, Condition
from disk_flutter_ros.vocabulary import STATE_LEVEL, State

ON, OFF = Condition(True, True), Condition(False, False)


def test_machine_starts_stale_and_orders_by_priority():
    m = AlarmStateMachine(min_dwell_s=1.0, confirm_count=1)
    assert m.state is State.STALE
    assert m.step(0, {}) is State.STALE  # stays raised for the dwell
    assert m.step(NS, {}) is State.OK
    assert m.step(2 * NS, {State.APPROACHING: ON, State.FLUTTER: ON}) is State.FLUTTER
    all_on = {s: ON for s in State if s is not State.OK}
    assert m.step(3 * NS, all_on) is State.SENSOR_FAULT
    # De-escalation one level at a time as each clears for the dwell.
    rest = dict(all_on)
    rest[State.SENSOR_FAULT] = OFF
    assert m.step(4 * NS, rest) is State.SENSOR_FAULT
    assert m.step(5 * NS, rest) is State.STALE


def test_machine_dwell_and_hold_condition():
    m = AlarmStateMachine(min_dwell_s=2.0, confirm_count=1)
    m.step(0, {})
    m.step(3 * NS, {})
    assert m.step(4 * NS, {State.APPROACHING: Condition(True, True)}) is State.APPROACHING
    # entry false but hold true (inside the hysteresis band): stays, dwell not started
    for k in range(5, 20):
        assert m.step(k * NS, {State.APPROACHING: Condition(False, True)}) is State.APPROACHING
    assert m.step(20 * NS, {}) is State.APPROACHING
    assert m.step(21 * NS, {}) is State.APPROACHING
    assert m.step(22 * NS, {}) is State.OK


def test_machine_confirm_count_delays_signal_states_but_not_faults():
    m = AlarmStateMachine(min_dwell_s=0.0, confirm_count=3)
    m.step(0, {})
    assert m.step(1, {State.FLUTTER: ON}) is State.OK
    assert m.step(2, {State.FLUTTER: ON}) is State.OK
    assert m.step(3, {State.FLUTTER: ON}) is State.FLUTTER
    assert m.step(4, {}) is State.OK
    assert m.step(5, {State.SENSOR_FAULT: ON}) is State.SENSOR_FAULT


_QUIET_NOISE = noise(1e-6, seed=11)


def _quiet(pid, t):
    return _QUIET_NOISE(t.size)


def _run(speed, duration_s, signal=_quiet, **cfg):
    mon = Monitor(toy_map(), fast_config(**cfg))
    f = Feeder(mon, signal, speed)
    return f, f.run(duration_s)


def test_levels_follow_state_level():
    _, out = _run(constant(1200.0), 4.0)
    for a in out:
        assert a.level is STATE_LEVEL[a.state]


def test_approaching_within_margin_and_ok_outside():
    _, out = _run(constant(ZONE_START - 60.0), 4.0)
    assert out[-1].state is State.OK
    assert out[-1].distance_to_zone_rpm == pytest.approx(60.0)
    _, out = _run(constant(ZONE_START - 40.0), 4.0)
    a = out[-1]
    assert a.state is State.APPROACHING
    assert a.zone_label == "BW(3,0)+RW(2,0) 2000-2100 rpm"
    assert (a.zone_start_rpm, a.zone_end_rpm, a.in_zone) == (2000.0, 2100.0, False)
    assert "40 rpm below" in a.message and "lower the speed to 1925 rpm" in a.message


def test_approaching_near_a_critical_speed():
    _, out = _run(constant(CRITICAL_RPM + 15.0), 4.0)
    assert out[-1].state is State.APPROACHING
    assert out[-1].critical_rpm == pytest.approx(CRITICAL_RPM)
    assert "critical speed 1500 rpm" in out[-1].message


def test_approaching_from_the_speed_trend_before_the_margin():
    # 25 rpm/s towards the zone, horizon 5 s: warned ~125 rpm before the zone,
    # well before the 50 rpm margin.
    _, out = _run(ramp(1800.0, 25.0), 6.0)
    first = next(a for a in out if a.state is State.APPROACHING)
    assert 100.0 < first.distance_to_zone_rpm < 140.0
    assert first.speed_trend_rpm_s == pytest.approx(25.0, rel=0.05)
    assert "heading into" in first.message
    # Without the horizon, only at the margin.
    _, out = _run(ramp(1800.0, 25.0), 8.0, approach_horizon_s=0.0)
    first = next(a for a in out if a.state is State.APPROACHING)
    assert first.distance_to_zone_rpm <= 50.0


def _count_changes(out):
    changes = [out[i].stamp_ns for i in range(1, len(out)) if out[i].state is not out[i - 1].state]
    return changes


def _wobble(kind):
    boundary = ZONE_START - 50.0  # approach margin 50 rpm
    rng = np.random.default_rng(4)
    if kind == "fast":
        return lambda t: boundary + 30.0 * math.sin(2 * math.pi * t / 1.0)
    if kind == "slow":
        return lambda t: boundary + 30.0 * math.sin(2 * math.pi * t / 7.0)
    return lambda t: boundary + 25.0 * rng.standard_normal()  # noisy speed signal


@pytest.mark.parametrize("kind", ["fast", "slow", "noisy"])
def test_no_chatter_around_the_margin_boundary(kind):
    dwell = 1.0
    f, _ = _run(_wobble(kind), 4.0, min_dwell_s=dwell)  # warm-up (STALE -> ...)
    out = f.run(30.0)
    changes = _count_changes(out)
    assert {a.state for a in out} <= {State.OK, State.APPROACHING}
    # At most one transition per dwell period.
    assert all(b - a >= dwell * NS for a, b in itertools.pairwise(changes)), changes
    if kind != "slow":
        # The same speed with neither dwell nor hysteresis does chatter.
        f, _ = _run(_wobble(kind), 4.0, min_dwell_s=0.0, hysteresis_rpm=0.0)
        fast = _count_changes(f.run(30.0))
        assert len(fast) >= 40
        assert min(np.diff(fast)) < dwell * NS


def _tone(freq, amp):
    n = noise(1e-6, seed=12)
    return lambda pid, t: n(t.size) + amp * np.sin(2 * np.pi * freq * t)


def test_resonance_near_a_critical_speed_with_a_large_component():
    _, out = _run(constant(CRITICAL_RPM + 10.0), 4.0, signal=_tone(12.0, 200e-6))
    assert out[-1].state is State.RESONANCE
    assert "RESONANCE near critical speed 1500 rpm" in out[-1].message
    # Same vibration far from critical speeds: not resonance (and below the flutter level).
    _, out = _run(constant(1200.0), 4.0, signal=_tone(12.0, 200e-6))
    assert out[-1].state is State.OK
    # Small vibration near the critical speed: only approaching.
    _, out = _run(constant(CRITICAL_RPM + 10.0), 4.0, signal=_tone(12.0, 20e-6))
    assert out[-1].state is State.APPROACHING


def test_large_amplitude_is_flutter_anywhere():
    _, out = _run(constant(1200.0), 4.0, signal=_tone(12.0, 600e-6))
    assert out[-1].state is State.FLUTTER
    assert out[-1].amplitude_m == pytest.approx(600e-6, rel=0.05)
    assert "FLUTTER" in out[-1].message
