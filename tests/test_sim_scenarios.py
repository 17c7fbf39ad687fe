"""Named scenarios: placement on the disk's own map, ground truth, and what the runs show."""

from __future__ import annotations

import json

import numpy as np
import pytest

from disk_flutter_ros.errors import ConfigError
from disk_flutter_ros.sim import SCENARIOS, SimConfig, Simulator, build_scenario, collect
from disk_flutter_ros.vocabulary import SCENARIO_NAMES

FS = 10_000.0


def _states(truth: dict) -> list[str]:
    return [e["expected_state"] for e in truth["events"]]


def _rms_per_s(y: np.ndarray) -> np.ndarray:
    n = y.shape[1] // int(FS)
    return np.sqrt(np.nanmean(y[:, : n * int(FS)].reshape(y.shape[0], n, -1) ** 2, axis=(0, 2)))


def test_the_command_lines_offer_exactly_the_simulator_scenarios():
    assert tuple(SCENARIOS) == SCENARIO_NAMES


def test_every_scenario_builds_and_its_truth_is_plain_json(default_map):
    for name in SCENARIOS:
        sc = build_scenario(name, default_map)
        truth = sc.ground_truth()
        assert json.loads(json.dumps(truth)) == truth
        assert truth["scenario"] == name and truth["source"] == "plan"
        assert truth["events"][0]["t_s"] == 0.0
        assert set(truth["events"][0]) == {"t_s", "expected_state", "speed_rpm", "note"}
        times = [e["t_s"] for e in truth["events"]]
        assert times == sorted(times) and times[-1] < sc.profile.duration_s
    with pytest.raises(ConfigError, match="unknown"):
        build_scenario("warp-speed", default_map)


def test_runup_is_placed_around_the_first_zone(default_map, zone):
    sc = build_scenario("runup-through-zone", default_map, ramp_rpm_s=10.0)
    start, end = sc.profile.segments[0].start_rpm, sc.profile.segments[-1].end_rpm
    assert start < zone.start_rpm and end > zone.end_rpm
    assert default_map.zone_at(start) is None and default_map.zone_at(end) is None
    truth = sc.ground_truth()
    assert [z["start_rpm"] for z in truth["zones_crossed"]] == [zone.start_rpm]
    flutter = [e for e in truth["events"] if e["expected_state"] == "FLUTTER"]
    assert len(flutter) == 1
    t_entry = sc.profile.segments[0].duration_s + (zone.start_rpm - start) / 10.0
    assert flutter[0]["t_s"] == pytest.approx(t_entry, abs=2e-3)
    assert _states(truth)[-1] == "OK"


def test_runup_flutter_grows_in_the_zone_and_decays_above(default_model, default_map, system, zone):
    sc = build_scenario("runup-through-zone", default_map)
    sim = Simulator(
        default_model, config=sc.sim_config(SimConfig(sample_rate_hz=FS)), seed=1, system=system
    )
    rec = collect(sim.run(sc.profile))
    rms = _rms_per_s(rec.samples_m)
    speed = np.interp(np.arange(rms.size) + 0.5, rec.speed_t_s, rec.speed_rpm)
    before = rms[speed < zone.start_rpm - 20].mean()
    assert rms.max() > 5 * before
    peak_speed = speed[np.argmax(rms)]
    assert zone.start_rpm < peak_speed < zone.end_rpm + 20  # lags the zone a little
    assert rms[-2:].mean() < 2 * before  # above the zone it has died away


def test_steady_and_critical_pass_are_placed_on_the_map(default_map):
    st = build_scenario("steady-stable", default_map)
    rpm = st.profile.segments[0].start_rpm
    assert default_map.nearest_zone(rpm)[1] >= 50 and default_map.nearest_critical(rpm)[1] >= 50
    assert _states(st.ground_truth()) == ["OK"]
    cp = build_scenario("critical-pass", default_map)
    first = min(c.rpm for c in default_map.critical_speeds)
    assert cp.profile.min_rpm < first < cp.profile.max_rpm
    assert not cp.zones_crossed()
    truth = cp.ground_truth()
    assert "RESONANCE" in _states(truth) and _states(truth)[-1] == "OK"
    assert any(c["rpm"] == pytest.approx(first) for c in truth["critical_speeds_crossed"])


def test_sensor_fault_nan_burst_saturation_flat_line_recovery(default_model, default_map, system):
    sc = build_scenario("sensor-fault", default_map, fault_probe_id="p1", hold_s=3.0)
    truth = _states(sc.ground_truth())
    assert truth == ["OK", "SENSOR_FAULT", "OK", "SENSOR_FAULT", "OK", "SENSOR_FAULT", "OK"]
    cfg = sc.sim_config(SimConfig(sample_rate_hz=FS))
    rec = collect(Simulator(default_model, config=cfg, seed=3, system=system).run(sc.profile))
    t, p1 = rec.t_s, rec.probe("p1")
    nan_f, sat_f, flat_f = sc.probe_faults
    in_nan = (t >= nan_f.start_s) & (t < nan_f.end_s)
    assert np.isnan(p1[in_nan]).all() and not np.isnan(p1[~in_nan]).any()
    in_sat = (t >= sat_f.start_s) & (t < sat_f.end_s)
    assert np.all(p1[in_sat] == np.float32(cfg.probe_range_m))
    in_flat = (t >= flat_f.start_s) & (t < flat_f.end_s)
    before = p1[np.flatnonzero(in_flat)[0] - 1]
    assert np.all(p1[in_flat] == before)
    after = p1[t >= flat_f.end_s]
    assert np.isfinite(after).all() and np.std(after) > 1e-7 and np.abs(after).max() < 1e-3
    others = np.delete(rec.samples_m, rec.probe_ids.index("p1"), axis=0)
    assert np.isfinite(others).all() and np.abs(others).max() < 1e-3


def test_lock_in_holds_the_speed_in_the_zone_until_the_run_down(
    default_model, default_map, system, zone
):
    sc = build_scenario("lock-in", default_map)
    base = SimConfig(sample_rate_hz=FS)
    cfg = sc.sim_config(base)
    assert cfg.lock_in_amplitude_m is not None and cfg.lock_in_amplitude_m > 0
    sim = Simulator(default_model, config=cfg, seed=2, system=system)
    rec = collect(sim.run(sc.profile))
    cmd = sc.profile.speed_rpm(rec.speed_t_s)
    held = cmd > zone.end_rpm + 10  # a strong drive would be out of the zone here
    assert held.sum() > 50 * 10  # > 10 s of samples at 50 Hz
    inside = (rec.speed_rpm[held] >= zone.start_rpm) & (rec.speed_rpm[held] <= zone.end_rpm)
    assert inside.all()
    assert rec.speed_rpm[-1] == pytest.approx(sc.profile.segments[-1].end_rpm)
    rms = _rms_per_s(rec.samples_m)
    t_held = rec.speed_t_s[held]
    locked = rms[int(t_held[0]) + 1 : int(t_held[-1])]
    assert locked.min() > 10 * rms[:2].mean()  # a persisting limit cycle
    assert rms[-2:].mean() < 2 * rms[:2].mean()  # gone after the run-down
    notes = [e["note"] for e in sim.last_run.truth_events]
    assert notes[0].startswith("lock-in engaged") and notes[-1].startswith("lock-in released")
    observed = sc.ground_truth(sim.last_run)
    assert observed["source"] == "simulation"
    states = _states(observed)
    assert "LOCKED_IN" in states and states[-1] == "OK"
    i = states.index("LOCKED_IN")
    assert states[i - 1] == "FLUTTER"
    lock_t = observed["events"][i]["t_s"]
    assert lock_t == pytest.approx(sim.last_run.truth_events[0]["t_s"])
    # the same command with a strong drive passes through
    strong = Simulator(default_model, config=base, seed=2, system=system)
    rec2 = collect(strong.run(sc.profile))
    # (to within a segment boundary's rounding to a sample: 1/20000 s at 20 rpm/s)
    np.testing.assert_allclose(rec2.speed_rpm, sc.profile.speed_rpm(rec2.speed_t_s), atol=2e-3)
