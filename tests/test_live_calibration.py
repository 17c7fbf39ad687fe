"""Live calibration (monitor/live_calibration.py, ``replay --calibrate-fit``) and the
``heating`` scenario.

The pure class first, on peaks of a disk that is not its model (the default saw with its
rim 2 K hot; the peaks are that disk's eigenfrequencies). Then the must-show run: the
simulator cuts at one speed while the rim of the saw it simulates heats up by 3 K, so its
first zone moves down onto the operating speed, which the monitor's nominal map calls
stable. Without calibration the monitor cannot say it is in a zone; calibrating from the
saw's own spectra, it reports FLUTTER inside the zone of the heated saw. The truth (the
heating and the heated saw's zone) is what the simulator integrated, from the bag's
ground truth.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from disk_flutter_ros.errors import ConfigError
from disk_flutter_ros.monitor.live_calibration import (
    CalibrationSettings,
    Completed,
    LiveCalibration,
    run_now,
)
from disk_flutter_ros.solver.calibration import model_frequencies
from disk_flutter_ros.solver.prestress import hot_rim
from disk_flutter_ros.vocabulary import State

CLI = str(Path(sys.executable).with_name("disk-flutter"))
NS = 1_000_000_000
SPEED_RPM = 2000.0


def _assessment(t_s: float, peaks_hz: list[float], state: State = State.OK) -> SimpleNamespace:
    """What LiveCalibration reads of an Assessment: stamp, state, speed, spectrum, peaks."""
    stamp = round(t_s * NS)
    return SimpleNamespace(
        stamp_ns=stamp,
        state=state,
        speed_rpm=SPEED_RPM,
        spectrum=SimpleNamespace(end_stamp_ns=stamp),
        peaks=tuple(SimpleNamespace(kind="line", freq_hz=f) for f in peaks_hz),
    )


@pytest.fixture(scope="module")
def hot_peaks(default_model) -> list[float]:
    g = default_model.geometry
    hot = dataclasses.replace(
        default_model, thermal=hot_rim(g.inner_radius_m, g.outer_radius_m, 2.0)
    )
    f = model_frequencies(hot, [SPEED_RPM])[0]
    return [float(x) for x in f[(f > 5.0) & (f < 400.0)]][:10]


def test_calibrates_follows_and_keeps_a_map_within_its_uncertainty(default_map, hot_peaks) -> None:
    settings = CalibrationSettings(window_s=3.0, interval_s=2.0, min_peaks=12)
    cal = LiveCalibration(default_map, settings, run_now, first_order=False)
    assert cal.status().state == "collecting"
    adopted = []
    for k in range(40):  # 8 s of updates at 5 Hz
        t = 0.2 * k
        cal.observe(_assessment(t, hot_peaks))
        new = cal.poll(round(t * NS))
        if new is not None:
            adopted.append((t, new))
    assert len(adopted) == 1, [t for t, _ in adopted]  # the second fit moved nothing
    t, fmap = adopted[0]
    st = cal.status()
    est = st.estimates["rim_temperature_rise_k"]
    assert abs(est["value"] - 2.0) <= max(2 * est["std"], 1e-3), est
    assert est["nominal"] == 0.0 and est["in_use"] == pytest.approx(est["value"])
    assert st.state == "calibrated" and st.fits >= 3 and st.maps == 1
    assert fmap.model.thermal is not None and cal.flutter_map is fmap
    # a hot rim moves the first zone down
    assert fmap.flutter_zones[0].start_rpm < default_map.flutter_zones[0].start_rpm - 50
    kv = st.key_values()
    assert kv["calibration_state"] == "calibrated"
    assert float(kv["calibration_rim_temperature_rise_k"]) == pytest.approx(est["value"], 1e-5)
    assert cal.history and cal.history[0]["zones_rpm"][0][0] == fmap.flutter_zones[0].start_rpm


def test_zones_move_first_to_first_order_then_to_the_exact_map(default_map, hot_peaks) -> None:
    """With first_order (the node), a fit that moved gives a map at once, its zones moved
    by the sensitivities of the map in use; the exact map of the fitted disk follows. The
    first-order zones agree with the exact ones (the solver's map of the fitted disk) to a
    few rpm for a 2 K hotter rim (a shift of about 100 rpm)."""
    pending = []

    def later(fn, *args):  # a worker that finishes each job at the next poll
        done = run_now(fn, *args)
        pending.append(done)
        return _Later(done, pending)

    settings = CalibrationSettings(window_s=3.0, interval_s=2.0, min_peaks=12)
    cal = LiveCalibration(default_map, settings, later)
    adopted = []
    for k in range(60):  # 12 s: the shift, then three fits that move nothing, the exact map
        t = 0.2 * k
        cal.observe(_assessment(t, hot_peaks))
        new = cal.poll(round(t * NS))
        if new is not None:
            adopted.append(new)
    assert len(adopted) >= 2
    first, exact = adopted[0], adopted[1]
    assert any("first order" in w for w in first.warnings)
    assert not any("first order" in w for w in exact.warnings)
    assert first.model == exact.model  # both describe the fitted disk
    z_first = first.flutter_zones[0]
    z_exact = exact.flutter_zones[0]
    nominal = default_map.flutter_zones[0]
    assert nominal.start_rpm - z_exact.start_rpm > 80
    assert abs(z_first.start_rpm - z_exact.start_rpm) < 5.0
    assert abs(z_first.end_rpm - z_exact.end_rpm) < 5.0
    assert [h["first_order"] for h in cal.history][:2] == [True, False]
    assert cal.status().shifts >= 1


class _Later:
    """A job that reads as running until the poll after the one that submitted it."""

    def __init__(self, done: Completed, pending: list) -> None:
        self._done, self._pending, self._polls = done, pending, 0

    def done(self) -> bool:
        self._polls += 1
        return self._polls > 1

    def result(self):
        return self._done.result()


def test_a_failing_worker_or_unsteady_data_change_nothing(default_map, hot_peaks) -> None:
    def broken(fn, *args):
        return Completed(error=RuntimeError("worker died"))

    cal = LiveCalibration(default_map, CalibrationSettings(min_peaks=12), broken)
    for k in range(30):
        cal.observe(_assessment(0.2 * k, hot_peaks))
        assert cal.poll(round(0.2 * k * NS)) is None
    st = cal.status()
    assert st.state == "refused" and "worker died" in st.message
    assert cal.flutter_map is default_map
    # stale or faulty data give no peaks at all
    cal = LiveCalibration(default_map, CalibrationSettings(min_peaks=12), run_now)
    for k in range(30):
        cal.observe(_assessment(0.2 * k, hot_peaks, State.SENSOR_FAULT))
        assert cal.poll(round(0.2 * k * NS)) is None
    assert cal.status().state == "collecting" and cal.status().peaks_at_hand == 0


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"fit": ()}, "calibrate_fit"),
        ({"fit": ("stiffness",)}, "unknown parameter"),
        ({"window_s": 0.0}, "calibrate_window_s"),
        ({"fit": ("youngs_modulus_pa", "thickness_m"), "min_peaks": 4}, "calibrate_min_peaks"),
    ],
)
def test_bad_settings_are_named(kwargs, match) -> None:
    with pytest.raises(ConfigError, match=match):
        CalibrationSettings(**kwargs)


def test_a_parameter_the_disk_lacks_is_refused(default_map) -> None:
    with pytest.raises(ConfigError, match="tensioning"):
        LiveCalibration(default_map, CalibrationSettings(fit=("tensioning_eigenstrain",)), run_now)


# -- the heating scenario, replayed ----------------------------------------------------------
def _run(args: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    p = subprocess.run([CLI, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stderr
    return p


@pytest.fixture(scope="module")
def heating_bag(tmp_path_factory) -> tuple[Path, dict]:
    from disk_flutter_ros.bag import PROJECT_METADATA, read_metadata

    tmp = tmp_path_factory.mktemp("heating")
    sim = ["sim", "--scenario", "heating", "--probes", "2", "--sample-rate-hz", "10000"]
    _run([*sim, "--seed", "3", "--out", "heat.mcap"], tmp)
    meta = read_metadata(tmp / "heat.mcap")[PROJECT_METADATA]
    return tmp / "heat.mcap", json.loads(meta["ground_truth"])


def test_heating_scenario_truth(heating_bag, default_map) -> None:
    _, truth = heating_bag
    heat = truth["heating"]
    speed, hot = heat["speed_rpm"], heat["hot_zone"]
    assert hot["start_rpm"] < speed < hot["end_rpm"]
    # the nominal map calls the operating speed stable, well clear of its zones
    assert default_map.zone_at(speed) is None
    assert default_map.nearest_zone(speed)[1] >= 60.0
    assert 0 < heat["onset_k"] < 3.0 and heat["onset_s"] < truth["duration_s"] - 8.0
    assert [e["expected_state"] for e in truth["events"]] == ["OK", "FLUTTER"]


@pytest.fixture(scope="module")
def true_zones(heating_bag, default_model) -> tuple[dict, dict]:
    """The heated saw's zone around the operating speed when it turns unstable (the rim
    at the onset rise) and when fully hot: the solver's maps of the heated disk."""
    from disk_flutter_ros.sim.scenarios import heated_model
    from disk_flutter_ros.solver.analysis import compute_map

    _, truth = heating_bag
    heat = truth["heating"]
    onset = compute_map(heated_model(default_model, heat["onset_k"]))
    speed = heat["speed_rpm"]
    zone = min(onset.flutter_zones, key=lambda z: abs(z.peak_rpm - speed))
    return zone.to_dict(), heat["hot_zone"]


def _right_zone(zone: dict, zones: tuple[dict, dict], speed: float, tol: float = 0.005) -> bool:
    """The zone of the heated saw the monitor should name: it holds the operating speed,
    and each edge lies where the true zone's edge was between the onset of the flutter
    and the end of the heating (within ``tol``): the saw flutters from the onset on, so
    its stable spectra cannot tell more than the temperature it had then."""
    onset, hot = zones
    if not zone["start_rpm"] <= speed <= zone["end_rpm"]:
        return False
    for k in ("start_rpm", "end_rpm"):
        lo, hi = sorted((onset[k], hot[k]))
        if not lo * (1 - tol) <= zone[k] <= hi * (1 + tol):
            return False
    return True


@pytest.fixture(scope="module")
def calibrated_replay(heating_bag) -> dict:
    bag, _ = heating_bag
    args = ["replay", str(bag), "--json", "--calibrate-fit", "rim_temperature_rise_k"]
    args += ["--report", str(bag.parent / "report")]
    return json.loads(_run(args, bag.parent).stdout)


def test_the_report_shows_nominal_and_calibrated_zones(heating_bag, calibrated_replay) -> None:
    bag, _ = heating_bag
    page = (bag.parent / "report" / "index.html").read_text()
    assert "Live calibration: nominal and calibrated zones" in page
    cal = calibrated_replay["calibration"]
    nominal = cal["nominal_zones_rpm"][0]
    final = cal["zones_rpm"][0]
    assert f"{nominal[0]:.0f}-{nominal[1]:.0f}" in page and f"{final[0]:.0f}-{final[1]:.0f}" in page
    assert "first order" in page and "exact" in page  # each map adopted, and how
    assert (bag.parent / "report" / "timeline.png").stat().st_size > 10_000


def test_the_dashboard_takes_the_calibration_status(default_map, hot_peaks) -> None:
    from disk_flutter_ros.dashboard.viewmodel import DashboardHub, calibration_view

    cal = LiveCalibration(default_map, CalibrationSettings(window_s=3.0, min_peaks=12), run_now)
    for k in range(20):
        cal.observe(_assessment(0.2 * k, hot_peaks))
        cal.poll(round(0.2 * k * NS))
    hub = DashboardHub(["/saw1"])
    hub.on_calibration("/saw1", json.dumps(cal.status().to_dict()), 1.0)
    view = hub.snapshot(1.0)["saws"][0]["calibration"]
    assert view["state"] == "calibrated"
    assert view["zones_rpm"][0][0] == pytest.approx(cal.flutter_map.flutter_zones[0].start_rpm)
    assert view["nominal_zones_rpm"][0][0] == pytest.approx(default_map.flutter_zones[0].start_rpm)
    assert "rim_temperature_rise_k" in view["text"]
    # what is not a calibration status is not shown (and does not raise)
    for junk in ("", "not json", "[1, 2]", "{" * 5000, json.dumps({"zones_rpm": [["a", 1]]})):
        v = calibration_view(junk)
        assert v is None or (v["zones_rpm"] == [] and v["state"] == "")


def test_calibrating_replay_reports_flutter_in_the_heated_zone(
    heating_bag, calibrated_replay, true_zones
) -> None:
    bag, truth = heating_bag
    speed = truth["heating"]["speed_rpm"]
    plain = json.loads(_run(["replay", str(bag), "--json"], bag.parent).stdout)
    cal = calibrated_replay
    # without calibration: never in a zone of its map (any alarm it raises names no zone
    # the saw is in: missed or mislabelled)
    assert not [z for z in plain["zones_entered"] if z["start_rpm"] <= speed <= z["end_rpm"]]
    # calibrating: FLUTTER inside the heated saw's zone, after the physics' onset
    entered = [z for z in cal["zones_entered"] if z["max_state"] in ("FLUTTER", "LOCKED_IN")]
    assert entered, cal["zones_entered"]
    assert any(_right_zone(z, true_zones, speed) for z in entered), (entered, true_zones)
    flutter = [e for e in cal["events"] if e["state"] in ("FLUTTER", "LOCKED_IN")]
    assert flutter and flutter[0]["t_s"] >= truth["heating"]["onset_s"] - 0.5
    assert any(e["state"] == "FLUTTER" for e in cal["events"])
    final = cal["calibration"]["final"]
    est = final["estimates"]["rim_temperature_rise_k"]
    # within 2 std of a temperature the rim had in the stable data fitted (onset to 3 K)
    onset_k = truth["heating"]["onset_k"]
    assert onset_k - 2 * est["std"] <= est["value"] <= 3.0 + 2 * est["std"], est
    assert cal["calibration"]["nominal_zones_rpm"][0][0] > speed + 60
    assert np.isfinite(final["residual_hz_rms"])


# -- the live node over DDS (domain 110), against the replay -----------------------------------
DOMAIN = 110
NODE_NS = "/saw1"  # the bag's namespace


@pytest.mark.serial  # ROS 2 processes on a timeline: make test's serial pass
def test_live_node_calibrates_and_agrees_with_the_replay(
    heating_bag, calibrated_replay, true_zones, default_map, tmp_path
) -> None:
    """The heating bag played onto the topics (``replay --republish``, with /clock) and the
    node with calibrate:=true and use_sim_time:=true, over real DDS: the node's worker
    process fits while it monitors; the node reports FLUTTER (or LOCKED_IN) inside the
    heated saw's zone, publishes its estimate on the latched calibration topic and in
    /diagnostics, and its zone and estimate agree with the calibrating replay of the same
    data. (Played from the bag rather than simulated live: the simulator would compete for
    the CPU with the node and its worker.)"""
    from diagnostic_msgs.msg import DiagnosticArray
    from disk_flutter_msgs.msg import FlutterStatus
    from std_msgs.msg import String

    from disk_flutter_ros.ros import qos

    from rosproc import Listener, monitor_args, processes, ros_env

    bag, truth = heating_bag
    speed = truth["heating"]["speed_rpm"]
    map_file = tmp_path / "map.json"
    default_map.save(map_file)
    env = ros_env(DOMAIN, tmp_path / "log")
    listener = Listener(DOMAIN)
    status_topic, cal_topic = f"{NODE_NS}/flutter_status", f"{NODE_NS}/calibration"
    listener.subscribe(FlutterStatus, status_topic, qos.LATCHED)
    listener.subscribe(String, cal_topic, qos.LATCHED)
    listener.subscribe(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
    node_log, sim_log = tmp_path / "node.log", tmp_path / "sim.log"

    def in_hot_zone(m) -> bool:  # LOCKED_IN: flutter the saw is held in
        return m.state in ("FLUTTER", "LOCKED_IN") and _right_zone(
            {"start_rpm": m.zone_start_rpm, "end_rpm": m.zone_end_rpm}, true_zones, speed
        )

    try:
        with processes() as start:
            params = {
                "map_file": map_file,
                "calibrate": "true",
                "calibrate_fit": "rim_temperature_rise_k",
                "use_sim_time": "true",
            }
            start(monitor_args(params, NODE_NS), env, node_log)
            listener.wait_for_first(status_topic, 30.0, node_log)
            pub = start(
                ["-m", "disk_flutter_ros.cli", "replay", "--republish", str(bag)], env, sim_log
            )
            statuses = listener.received[status_topic]
            seen = listener.spin_until(
                lambda: any(in_hot_zone(m) for _, m in statuses) or pub.poll() is not None,
                truth["duration_s"] + 40.0,
            )
            listener.spin_until(lambda: False, 1.0)  # the last messages in flight
            tail = "\n".join(node_log.read_text().splitlines()[-20:])
            assert seen and any(in_hot_zone(m) for _, m in statuses), (
                [(m.state, m.zone) for _, m in statuses[-5:]],
                tail,
                sim_log.read_text()[-2000:],
            )
            # the newest calibrated status (a refit may be running at the very end)
            cal_msgs = [json.loads(m.data) for _, m in listener.received[cal_topic]]
            diag = [
                {v.key: v.value for v in m.status[0].values}
                for _, m in listener.received["/diagnostics"]
                if m.status and m.status[0].name.startswith(NODE_NS)
            ]
    finally:
        listener.close()
    # its zones moved: by a recomputed map, or (while that still runs on a loaded
    # machine) by the first-order shift from the sensitivities
    done = [c for c in cal_msgs if c["state"] == "calibrated" and c["maps"] + c["shifts"] >= 1]
    assert done, [(c["state"], c.get("job"), c["maps"], c["shifts"]) for c in cal_msgs]
    live = done[-1]
    est = live["estimates"]["rim_temperature_rise_k"]
    assert any(d.get("calibration_state") == "calibrated" for d in diag)
    assert any("calibration_rim_temperature_rise_k_std" in d for d in diag)
    # replay and the live node agree: the zone they report FLUTTER in, and the estimate
    flutter = next(m for _, m in statuses if in_hot_zone(m))
    replayed = [
        z
        for z in calibrated_replay["zones_entered"]
        if z["max_state"] in ("FLUTTER", "LOCKED_IN") and _right_zone(z, true_zones, speed)
    ]
    assert replayed
    for key, live_rpm in (("start_rpm", flutter.zone_start_rpm), ("end_rpm", flutter.zone_end_rpm)):
        # the first zone each reports the flutter in, within 1.5 % of each other
        ref = replayed[0][key]
        assert abs(live_rpm - ref) <= 0.015 * ref, (key, live_rpm, replayed[0])
    rep = calibrated_replay["calibration"]["final"]["estimates"]["rim_temperature_rise_k"]
    # the live node fits the last 5 s whenever its worker is free, replay at fixed bag
    # times: the two fits see different windows of the heating rim and agree within their
    # spread (0.33 K apart with 2 sigma = 0.24 K seen on a loaded machine), not exactly
    assert abs(est["value"] - rep["value"]) <= max(3 * np.hypot(est["std"], rep["std"]), 0.5)
