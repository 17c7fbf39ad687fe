"""Benchmark: calibration (issue 12).

1. ``disk-flutter calibrate`` on a 60 s bag (4 probes x 20 kHz): a true saw with its rim
   3 K hot and E 2 % low, held at five speeds; the time of each stage (the replay that
   collects the steady peaks, the least-squares fit of two parameters, the calibrated
   map), in-process as the command runs them.
2. The node's background work: the heating scenario (40 s, 4 probes x 10 kHz) replayed
   with live calibration of the rim temperature; every job the node would hand to its
   worker is timed (the nominal map's sensitivities once; fits of the last 5 s of peaks;
   exact maps of fitted disks with their sensitivities).
3. The node's update latency while it recalibrates, side by side with the figure of
   bench_node.py (the same trials, one node without and one with ``calibrate:=true``, run
   one after the other): the speed steps into the first zone while a component at the
   zone's frequency grows, latency from the first frame in the zone to the ERROR status.
   The background carries the nominal disk's own lines (1 um each, wandering by 0.1 Hz
   with a continuous phase), so the
   node's worker fits all the time (``calibrate_interval_s:=0.5``); the estimates stay
   within their uncertainty, so the zones stay where the trials expect them.

Figures and met / NOT met against the goals: a 60 s bag calibrated in under 60 s; a
background fit shorter than the node's fit interval (2 s) and a map in under 10 s; the
update latency while recalibrating within 1.2x of the same node's without (side by side),
and bench_node's goal (p99 under 100 ms) for both.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from node_driver import RATE, TRIAL_PARAMS, ProbeDriver, cpu_seconds, start_node, stop_node

NS = "/benchcal"
DOMAIN = 111
#: A trial whose zone edge moved by more than this (rpm) under it is left out (the trials
#: step 30 rpm below the zone, then into its middle).
MOVED_RPM = 10.0
PROFILE_60S = (
    "hold 900 10s; ramp 900 1300 2s; hold 1300 10s; ramp 1300 1700 2s; hold 1700 10s; "
    "ramp 1700 2000 2s; hold 2000 10s; ramp 2000 2150 2s; hold 2150 12s"
)


def verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


def bag_calibration(tmp: Path) -> None:
    from disk_flutter_ros.replay.peaks import bag_peaks
    from disk_flutter_ros.sim import SimConfig, Simulator
    from disk_flutter_ros.sim.to_bag import run_metadata, write_sim_bag
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.calibration import calibrate
    from disk_flutter_ros.solver.diskfile import load_disk
    from disk_flutter_ros.solver.prestress import hot_rim

    model = load_disk()
    g = model.geometry
    true = dataclasses.replace(
        model,
        thermal=hot_rim(g.inner_radius_m, g.outer_radius_m, 3.0),
        material=dataclasses.replace(model.material, youngs_modulus_pa=0.98 * 2.0e11),
    )
    cfg = SimConfig(sample_rate_hz=RATE)
    sim = Simulator(true, config=cfg, seed=5)
    bag = tmp / "cal60.mcap"
    events = sim.run(PROFILE_60S)
    write_sim_bag(bag, events, "/saw1", "saw1", lambda: run_metadata(model, "profile", cfg, 5, {}))
    t0 = time.perf_counter()
    fmap = compute_map(model)
    t_map0 = time.perf_counter() - t0
    t0 = time.perf_counter()
    obs, _ = bag_peaks([bag], fmap)
    t_peaks = time.perf_counter() - t0
    t0 = time.perf_counter()
    cal = calibrate(model, obs, ["rim_temperature_rise_k", "youngs_modulus_pa"], 0.5)
    t_fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    compute_map(cal.model, max_rpm=fmap.max_rpm)
    t_map = time.perf_counter() - t0
    total = t_map0 + t_peaks + t_fit + t_map
    est = cal.estimates
    print("calibrate on a 60 s bag (4 probes x 20 kHz, 5 holds; true saw +3 K rim, E -2 %)")
    print(
        f"  nominal map {t_map0:.2f} s + replay for the peaks {t_peaks:.2f} s "
        f"({len(obs)} peaks) + fit of 2 parameters {t_fit:.2f} s + calibrated map "
        f"{t_map:.2f} s = {total:.1f} s (goal < 60 s: {verdict(total < 60)})"
    )
    print(
        f"  estimates: rim {est['rim_temperature_rise_k'].value:.3f} +- "
        f"{est['rim_temperature_rise_k'].std:.3f} K (true 3), E "
        f"{est['youngs_modulus_pa'].value / 1e9:.2f} +- "
        f"{est['youngs_modulus_pa'].std / 1e9:.2f} GPa (true 196)"
    )


def background_jobs(tmp: Path) -> None:
    from disk_flutter_ros.monitor import MonitorConfig
    from disk_flutter_ros.monitor.live_calibration import (
        CalibrationSettings,
        LiveCalibration,
        run_now,
    )
    from disk_flutter_ros.replay import replay
    from disk_flutter_ros.sim import SimConfig, Simulator, build_scenario
    from disk_flutter_ros.sim.to_bag import run_metadata, write_sim_bag
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.diskfile import load_disk

    model = load_disk()
    fmap = compute_map(model)
    sc = build_scenario("heating", fmap)
    cfg = sc.sim_config(SimConfig(sample_rate_hz=10_000.0, excitation_bandwidth_hz=2000.0))
    sim = Simulator(model, config=cfg, seed=3)
    bag = tmp / "heat.mcap"
    write_sim_bag(
        bag,
        sim.run(sc.profile),
        "/saw1",
        "saw1",
        lambda: run_metadata(model, "heating", cfg, 3, sc.ground_truth(sim.last_run)),
    )
    times: dict[str, list[float]] = {"fit_job": [], "map_job": [], "sensitivity_job": []}
    sizes: list[int] = []

    def timed(fn: Any, *args: Any) -> Any:
        t0 = time.perf_counter()
        out = run_now(fn, *args)
        times.setdefault(fn.__name__, []).append(time.perf_counter() - t0)
        if fn.__name__ == "fit_job":
            sizes.append(len(args[1]))
        return out

    settings = CalibrationSettings(spectrum_window_s=MonitorConfig().window_s)
    cal = LiveCalibration(fmap, settings, timed)
    t0 = time.perf_counter()
    replay([bag], fmap, calibration=cal)
    wall = time.perf_counter() - t0
    fits, maps = np.array(times["fit_job"]), np.array(times["map_job"])
    est = cal.status().estimates["rim_temperature_rise_k"]
    print("node background work (heating scenario, fit of the rim temperature)")
    if fits.size:
        print(
            f"  {fits.size} fits of {min(sizes)}-{max(sizes)} peaks: median {np.median(fits):.2f}"
            f" s, max {fits.max():.2f} s (goal < fit interval {settings.interval_s:g} s: "
            f"{verdict(float(fits.max()) < settings.interval_s)})"
        )
    if maps.size:
        print(
            f"  {maps.size} exact maps of fitted disks (with their sensitivities): median "
            f"{np.median(maps):.2f} s, max {maps.max():.2f} s (goal < 10 s: "
            f"{verdict(float(maps.max()) < 10.0)}); zones moved to first order "
            f"{cal.status().shifts} times meanwhile"
        )
    sens = times["sensitivity_job"]
    if sens:
        print(f"  sensitivities of the nominal map (once, at start): {sens[0]:.2f} s")
    print(
        f"  replay with calibration {wall:.1f} s for {sc.profile.duration_s:g} s of bag; final "
        "estimate "
        f"{est['value']:.2f} +- {est['std']:.2f} K (the rim reaches 3 K; the saw flutters "
        "from +2.4 K on, and flutter is not fitted)"
    )


def latency_trials(tmp: Path, calibrating: bool, trials: int) -> dict[str, Any]:
    """bench_node.py's latency trials against one node (see the module docstring)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from disk_flutter_msgs.msg import FlutterStatus
    from std_msgs.msg import String

    from disk_flutter_ros.ros import qos
    from disk_flutter_ros.solver.flutter_map import FlutterMap

    from rosproc import Listener

    map_file = tmp / "map.json"
    fmap = FlutterMap.load(map_file)
    zone = next(z for z in fmap.flutter_zones if not z.open_start and not z.open_end)
    params: dict[str, Any] = {"map_file": map_file, **TRIAL_PARAMS}
    if calibrating:
        params |= {"calibrate": "true", "calibrate_interval_s": "0.5"}
    proc = start_node(params, NS)
    node = rclpy.create_node("bench_cal_publisher", namespace=NS)
    status_topic = f"{NS}/flutter_status"
    listener = Listener(DOMAIN, "bench_cal_listener")
    listener.subscribe(FlutterStatus, status_topic, qos.LATCHED)
    listener.subscribe(String, f"{NS}/calibration", qos.LATCHED)
    listener.subscribe(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
    lines: dict[float, np.ndarray] = {}

    def own_lines(rpm: float) -> np.ndarray:
        if rpm not in lines:
            f = np.array([ln.freq_hz for ln in fmap.predicted_lines(rpm)])
            lines[rpm] = np.sort(f[(f > 5.0) & (f < 400.0)])[:10]
        return lines[rpm]

    drive = ProbeDriver(node, listener, status_topic, zone.frequency_hz, own_lines)
    out: dict[str, Any] = {}
    try:
        listener.wait_for_first(status_topic, 60.0)
        drive.start()
        t = drive.run_for(8.0, zone.start_rpm - 30.0, 0.0, 0.0)  # the worker starts and fits
        c0, w0 = cpu_seconds(proc.pid), time.monotonic()
        latencies = []
        moved = 0
        began_in_alarm = 0
        for _ in range(trials):
            # the zone the node runs on now (a calibrating node may have moved it)
            last = listener.received[status_topic][-1][1]
            start, end = last.zone_start_rpm, last.zone_end_rpm
            if not (math.isfinite(start) and math.isfinite(end)):
                start, end = zone.start_rpm, zone.end_rpm
            entry = drive.zone_entry(start - 30.0, 0.5 * (start + end), t)
            t = entry.t
            now_zone = listener.received[status_topic][-1][1]
            if entry.began_in_alarm:
                began_in_alarm += 1  # FLUTTER / LOCKED_IN before the entry: no latency
            elif abs(now_zone.zone_start_rpm - start) > MOVED_RPM:
                moved += 1  # the zone moved under the trial: not a latency figure
            elif entry.hits:
                latencies.append(entry.hits[0] - entry.t_first)
        out["cpu"] = (cpu_seconds(proc.pid) - c0) / (time.monotonic() - w0)
        out["moved"] = moved
        out["began_in_alarm"] = began_in_alarm
        ups = [
            float(kv["update_max_time_s"])
            for _, m in listener.received["/diagnostics"]
            for kv in [{v.key: v.value for v in m.status[0].values}]
            if m.status and m.status[0].name.startswith(NS) and "update_max_time_s" in kv
        ]
        out["update_ms"] = np.array(ups) * 1e3
        arrivals = np.array([tr for tr, _ in listener.received[status_topic]])
        out["gaps_ms"] = np.diff(arrivals[arrivals >= w0]) * 1e3
        out["latency_ms"] = np.array(latencies) * 1e3
        out["trials"] = trials
        cal = listener.received.get(f"{NS}/calibration", [])
        if cal:
            import json

            last = json.loads(cal[-1][1].data)
            out["fits"] = last["fits"]
            out["maps"] = last["maps"]
            out["state"] = last["state"]
    finally:
        listener.close()
        node.destroy_node()
        stop_node(proc)
    return out


def node_latency(tmp: Path, trials: int = 15) -> None:
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN))
    os.environ["ROS_LOG_DIR"] = str(tmp / "log")
    import rclpy

    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.diskfile import load_disk

    compute_map(load_disk()).save(tmp / "map.json")
    rclpy.init()
    try:
        plain = latency_trials(tmp, False, trials)
        calibrating = latency_trials(tmp, True, trials)
    finally:
        rclpy.shutdown()
    print("node update latency while it recalibrates (zone entry -> ERROR, 4 probes x 20 kHz)")
    for name, r in (
        ("bench_node figure (no calibration)", plain),
        ("calibrate:=true", calibrating),
    ):
        lat = r["latency_ms"]
        extra = ""
        if "fits" in r:
            extra = f"; the worker fitted {r['fits']} times, {r['maps']} maps ({r['state']})"
        if r["moved"]:
            extra += f"; {r['moved']} trials left out: the zone moved under them"
        if r["began_in_alarm"]:
            extra += f"; {r['began_in_alarm']} left out: the node in alarm before the entry"
        if lat.size:
            print(
                f"  {name}: median {np.median(lat):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms "
                f"over {lat.size}/{r['trials']} trials; node CPU {100 * r['cpu']:.1f} % "
                f"(without its worker){extra}"
            )
        else:
            print(f"  {name}: no ERROR in {r['trials']} trials{extra}")
        up, gaps = r["update_ms"], r["gaps_ms"]
        if up.size and gaps.size:
            print(
                f"    one update (timer callback): max per 0.5 s window median "
                f"{np.median(up):.1f} ms, p99 {np.percentile(up, 99):.1f} ms; status every "
                f"{np.median(gaps):.0f} ms, p99 gap {np.percentile(gaps, 99):.0f} ms"
            )
    a, b = plain["latency_ms"], calibrating["latency_ms"]
    if a.size and b.size:
        p99a, p99b = np.percentile(a, 99), np.percentile(b, 99)
        ua, ub = np.percentile(plain["update_ms"], 99), np.percentile(calibrating["update_ms"], 99)
        print(
            f"  p99 with / without calibration: latency {p99b / p99a:.2f}x, update time "
            f"{ub / ua:.2f}x (goal: within the node's own figure, <= 1.2x: "
            f"{verdict(p99b <= 1.2 * p99a and ub <= 1.2 * ua)}); bench_node's goal p99 < 100 ms: "
            f"{verdict(p99a < 100)} without, {verdict(p99b < 100)} with calibration"
        )


def main() -> None:
    tmp = Path(tempfile.mkdtemp(prefix="bench_calibration_"))
    print("(machine shared with other work: figures are noisy)")
    bag_calibration(tmp)
    background_jobs(tmp)
    node_latency(tmp)


if __name__ == "__main__":
    main()
