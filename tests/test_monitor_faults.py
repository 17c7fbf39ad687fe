"""Sensor faults, gaps and stale data: named, never OK, and recovering by themselves."""

from __future__ import annotations

import numpy as np
from test_monitor_support import NS, Feeder, constant, fast_config, noise, states, toy_map

from disk_flutter_ros.monitor import Monitor
from disk_flutter_ros.vocabulary import Level, State

SPEED = 1200.0  # far from the toy map's zone and critical speed


_NOISE = noise(1e-6, seed=5)


def _healthy(pid, t):
    return _NOISE(t.size) + 5e-6 * np.sin(2 * np.pi * SPEED / 60.0 * t)


def _running(probes=("p0", "p1"), **cfg):
    mon = Monitor(toy_map(), fast_config(**cfg))
    feeder = Feeder(mon, _healthy, constant(SPEED), probes=probes)
    out = feeder.run(3.5)
    assert out[-1].state is State.OK, out[-1].message  # the healthy baseline
    return mon, feeder


def test_before_any_data_is_stale_never_ok():
    mon = Monitor(toy_map())
    for now in (0, NS, 100 * NS):
        a = mon.update(now)
        assert a.state is State.STALE and a.level is Level.STALE
        assert "no speed received" in " ".join(a.faults)
        assert "no probe data" in " ".join(a.faults)
        assert a.message.startswith("NO DATA")


def test_speed_only_or_probes_only_is_stale():
    mon = Monitor(toy_map(), fast_config())
    f = Feeder(mon, _healthy, constant(SPEED))
    f.send_probes = False
    assert set(states(f.run(5.0))) == {"STALE"}
    mon = Monitor(toy_map(), fast_config())
    f = Feeder(mon, _healthy, constant(SPEED))
    f.send_speed = False
    out = f.run(5.0)
    assert set(states(out)) == {"STALE"}
    assert any("speed: no speed received" in x for x in out[-1].faults)


def test_expected_probe_that_never_reports_is_stale():
    mon = Monitor(toy_map(), fast_config(expected_probes=("p0", "p9")))
    out = Feeder(mon, _healthy, constant(SPEED)).run(5.0)
    assert set(states(out)) == {"STALE"}
    assert "probe p9: no data received" in out[-1].faults


def test_data_older_than_timeout_is_stale_then_recovers():
    _, f = _running()
    f.send_probes = False
    out = f.run(3.0)
    first_stale = next(i for i, a in enumerate(out) if a.state is State.STALE)
    # probe_timeout_s = 1 s: not before, and soon after.
    assert 0.9 <= (out[first_stale].stamp_ns - out[0].stamp_ns) / NS <= 1.3
    assert any("probe p0: no data for" in x for x in out[-1].faults)
    f.send_probes = True
    out = f.run(5.0)
    assert out[-1].state is State.OK
    f.send_speed = False
    out = f.run(2.0)
    assert out[-1].state is State.STALE
    assert any(x.startswith("speed: no data for") for x in out[-1].faults)


def _inject(feeder, duration_s, bad):
    """Run with probe p1's samples replaced by ``bad(t)``."""
    good = feeder.signal
    feeder.signal = lambda pid, t: bad(t) if pid == "p1" else good(pid, t)
    out = feeder.run(duration_s)
    feeder.signal = good
    return out


def _check_fault_and_recovery(bad, word, duration_s=0.5):
    _, f = _running()
    out = _inject(f, duration_s, bad)
    assert out[-1].state is State.SENSOR_FAULT and out[-1].level is Level.ERROR
    named = [x for x in out[-1].faults if word in x]
    assert named and all(x.startswith("probe p1:") for x in named), out[-1].faults
    assert not any(x.startswith("probe p0") for x in out[-1].faults)
    assert "p1" in out[-1].message
    out = f.run(6.0)
    assert out[-1].state is State.OK, out[-1].message
    assert out[-1].faults == ()
    return out


def test_nan_burst_is_a_fault_of_that_probe_and_recovers():
    def bad(t):
        x = np.zeros(t.size)
        x[::7] = np.nan
        return x

    _check_fault_and_recovery(bad, "NaN")


def test_inf_is_a_fault():
    _check_fault_and_recovery(lambda t: np.full(t.size, np.inf), "NaN/inf")


def test_saturation_is_a_fault():
    _check_fault_and_recovery(lambda t: 3e-3 * np.sign(np.sin(2 * np.pi * 5 * t)), "saturated")


def test_flat_line_is_a_fault():
    # Needs flat_window_s (0.5 s) of flat data to be seen.
    _check_fault_and_recovery(lambda t: np.full(t.size, 1.234e-4), "flat line", 0.8)


def test_impossible_speed_is_a_fault():
    for bad in (-10.0, 1e6, float("nan"), float("inf")):
        _, f = _running(probes=("p0",))
        f.speed = constant(bad)
        out = f.run(0.3)
        assert out[-1].state is State.SENSOR_FAULT
        assert any(x.startswith("speed: impossible value") for x in out[-1].faults)
        f.speed = constant(SPEED)
        assert f.run(4.0)[-1].state is State.OK


def test_gaps_are_detected_and_named():
    mon, f = _running(probes=("p0",))
    t = f.t_ns
    x = 1e-6 * np.random.default_rng(0).standard_normal(100)
    fs = f.fs
    # Frames are 50 ms: skip one (bridged), later leave 300 ms out (restart).
    mon.on_probe_frame("p0", t + 50_000_000, fs, x)
    mon.on_probe_frame("p0", t + 150_000_000, fs, x)
    a = mon.update(t + 160_000_000)
    assert a.state is State.SENSOR_FAULT
    assert any(x.startswith("probe p0: gap of 0.050") and "bridged" in x for x in a.faults)
    mon.on_probe_frame("p0", t + 500_000_000, fs, x)
    a = mon.update(t + 510_000_000)
    assert any("gap of 0.300" in x and "restarted" in x for x in a.faults)


def test_out_of_order_duplicate_and_rate_change_are_faults():
    mon, f = _running(probes=("p0",))
    t = f.t_ns
    x = 1e-6 * np.random.default_rng(0).standard_normal(100)
    mon.on_probe_frame("p0", t, f.fs, x)  # the feeder already sent this stamp
    a = mon.update(t + 1)
    assert a.state is State.SENSOR_FAULT
    assert any("probe p0: duplicate frame stamp" in x for x in a.faults)
    mon.on_probe_frame("p0", t - 10 * NS // 100, f.fs, x)
    assert any("probe p0: out-of-order" in x for x in mon.update(t + 2).faults)
    mon.on_probe_frame("p0", t + 50_000_000, 4000.0, x)
    a = mon.update(t + 3)
    assert any("probe p0: sample rate changed from 2000 to 4000 Hz" in x for x in a.faults)
    for rate in (0.0, -2000.0, float("nan"), 1e9):
        mon.on_probe_frame("p0", t + 60_000_000, rate, x)
        a = mon.update(t + 4)
        assert any("probe p0: impossible sample rate" in x for x in a.faults)
        assert a.state is State.SENSOR_FAULT
    mon.on_speed(f.t_ns - NS, SPEED)
    assert any("speed: out-of-order stamp" in x for x in mon.update(t + 5).faults)


def test_too_many_probes_is_bounded_and_reported():
    mon, f = _running(probes=("p0",), max_probes=2)
    x = 1e-6 * np.ones(10)
    for i in range(50):
        mon.on_probe_frame(f"extra{i}", f.t_ns, f.fs, x)
    a = mon.update(f.t_ns + 1)
    assert len(mon._probes) == 2
    assert any("more than max_probes = 2" in x for x in a.faults)
    assert a.state is State.SENSOR_FAULT


def test_a_stamp_far_in_the_future_is_refused_and_does_not_lock_the_stream_out():
    for source in ("probe", "speed"):
        mon, f = _running()
        future = f.t_ns + 3600 * NS
        if source == "probe":
            mon.on_probe_frame("p1", future, f.fs, 1e-6 * np.ones(100))
        else:
            mon.on_speed(future, SPEED)
        a = mon.update(f.t_ns)
        assert a.state is State.SENSOR_FAULT
        name = "probe p1" if source == "probe" else "speed"
        text = f"{name}: data stamped 3600.0 s ahead of the clock: refused; "
        assert any(x.startswith(text) for x in a.faults), a.faults
        # It names the clock disagreement and the setting that removes it.
        assert any("clock and the data's stamps disagree" in x for x in a.faults)
        assert any("use_sim_time:=true" in x for x in a.faults)
        # The good data that follows is taken: no out-of-order lock-out, OK again.
        out = f.run(4.0)
        assert not any("out-of-order" in x for x in out[-1].faults)
        assert out[-1].state is State.OK, out[-1].message


def test_a_stamp_ahead_by_less_than_the_timeout_is_taken():
    mon, f = _running(probes=("p0",))
    ahead = f.t_ns + NS // 2  # 0.5 s ahead, timeout 1 s
    mon.on_speed(ahead, SPEED)
    assert not any("ahead" in x for x in mon.update(f.t_ns).faults)


def test_unconfigured_probe_id_is_refused_and_never_learned():
    mon, f = _running(expected_probes=("p0", "p1"))
    x = 1e-6 * np.random.default_rng(1).standard_normal(200)
    for i in range(3):
        mon.on_probe_frame("p9", f.t_ns + i, f.fs, x)
        for j in range(20):  # a flood of random ids stays one bounded fault
            mon.on_probe_frame(f"rnd{i}-{j}", f.t_ns, f.fs, x)
    a = mon.update(f.t_ns + 1)
    assert a.state is State.SENSOR_FAULT
    assert any("not in expected_probes (p0, p1): ignored" in x for x in a.faults), a.faults
    assert len(a.faults) == 1, a.faults
    assert set(mon._probes) == {"p0", "p1"}
    out = f.run(4.0)  # p9 stopped: OK again, never STALE on its account
    assert out[-1].state is State.OK, out[-1].message
