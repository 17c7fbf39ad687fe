"""Replay of the recorded bags in bags/: ground truth, the JSON contract, the report, and
the live node fed by --republish against the offline replay."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from disk_flutter_ros.bag import PROJECT_METADATA, read_metadata
from disk_flutter_ros.replay import replay

from rosproc import REPO, Listener, processes, ros_env

BAGS = REPO / "bags"
SCENARIOS = ["runup-through-zone", "steady-stable", "lock-in", "sensor-fault", "critical-pass"]
LEVEL = {
    "OK": 0,
    "APPROACHING": 1,
    "RESONANCE": 1,
    "FLUTTER": 2,
    "LOCKED_IN": 2,
    "SENSOR_FAULT": 2,
    "STALE": 3,
}
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}


def truth_of(bag: Path) -> dict:
    return json.loads(read_metadata(bag)[PROJECT_METADATA]["ground_truth"])


def state_at(events, t):
    current = None
    for e in events:
        if e["t_s"] <= t:
            current = e["state"]
    return current


def states_between(events, t0, t1):
    out = {state_at(events, t0)}
    out |= {e["state"] for e in events if t0 <= e["t_s"] <= t1}
    return out - {None}


@pytest.fixture(scope="module")
def bag_map():
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.model import DiskModel

    record = read_metadata(BAGS / "runup-through-zone.mcap")[PROJECT_METADATA]
    return compute_map(DiskModel.from_dict(json.loads(record["disk_model"])))


@pytest.mark.parametrize("name", SCENARIOS)
def test_replay_of_each_bag_gives_its_ground_truth(name, bag_map):
    bag = BAGS / f"{name}.mcap"
    assert bag.stat().st_size < 5e6
    truth = truth_of(bag)
    assert truth["scenario"] == name
    result = replay([bag], bag_map)
    ev = result.events
    assert not result.errors
    for c in result.message_counts.values():
        assert c["analysed"] == c["present"] > 0
    t_end = result.duration_s
    tevents = truth["events"]
    for i, te in enumerate(tevents):
        t, want = te["t_s"], te["expected_state"]
        t_next = tevents[i + 1]["t_s"] if i + 1 < len(tevents) else t_end
        if want in ("FLUTTER", "LOCKED_IN", "SENSOR_FAULT"):
            ok = {"FLUTTER", "LOCKED_IN"} if want == "FLUTTER" else {want}
            assert states_between(ev, t - 1.0, t + 3.0) & ok, (name, te, ev)
            # ... and never OK while the truth is an ERROR state.
            assert "OK" not in states_between(ev, min(t + 3.0, t_next), t_next), (name, te)
        elif want in ("APPROACHING", "RESONANCE"):
            seen = states_between(ev, t - 3.0, min(t + 3.0, t_end))
            assert any(LEVEL[s] in (1, 2) for s in seen), (name, te, ev)
        elif want == "OK" and t_next - t > 8.0:
            # De-escalation takes the fault hold + dwell + a spectrum window.
            assert "OK" in states_between(ev, t, t + 8.0), (name, te, ev)
    zones = [z for z in result.zones_entered]
    if truth["zones_crossed"]:
        assert zones, name
    else:
        assert not any(z["max_state"] in ("FLUTTER", "LOCKED_IN") for z in zones)
    if name == "lock-in":
        assert result.lockins


def test_replay_cli_json_contract_and_report(tmp_path):
    bag = BAGS / "runup-through-zone.mcap"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "disk_flutter_ros.cli",
            "replay",
            str(bag),
            "--json",
            "--report",
            str(tmp_path / "report"),
        ],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert d["map_source"] == "disk model recorded in the bag"
    assert {"t_s", "state", "level", "speed_rpm"} <= set(d["events"][0])
    assert [e["state"] for e in d["events"]].count("FLUTTER") >= 1
    assert d["message_counts"]["/saw1/probes"]["analysed"] == 550
    assert d["zones_entered"] and d["recommendations"] and d["frequencies"]
    page = (tmp_path / "report" / "index.html").read_text()
    for png in ("campbell_overlay.png", "timeline.png", "envelope.png"):
        assert (tmp_path / "report" / png).read_bytes()[:4] == b"\x89PNG"
        assert png in page
    assert "FLUTTER" in page


def test_replay_is_much_faster_than_real_time(bag_map):
    import time

    bag = BAGS / "lock-in.mcap"
    t0 = time.perf_counter()
    result = replay([bag], bag_map)
    wall = time.perf_counter() - t0
    assert result.duration_s / wall > 5.0  # the benchmark has the real figures


def test_live_node_fed_by_republish_matches_the_offline_replay(bag_map, tmp_path):
    from disk_flutter_msgs.msg import FlutterStatus

    from disk_flutter_ros.ros import qos

    bag = BAGS / "runup-through-zone.mcap"
    offline = replay([bag], bag_map).state_sequence()
    domain = 68
    env = ros_env(domain, tmp_path / "log")
    map_file = tmp_path / "map.json"
    bag_map.save(map_file)
    listener = Listener(domain)
    topic = "/saw1/flutter_status"
    listener.subscribe(FlutterStatus, topic, qos.LATCHED)
    try:
        with processes() as start:
            start(
                [
                    "-m",
                    "disk_flutter_ros.cli",
                    "monitor",
                    "--ros-args",
                    "-p",
                    f"map_file:={map_file}",
                    "-p",
                    "use_sim_time:=true",
                ],
                env,
                tmp_path / "node.log",
            )
            assert listener.spin_until(lambda: bool(listener.received[topic]), 60.0)
            pub = start(
                ["-m", "disk_flutter_ros.cli", "replay", "--republish", str(bag), "--speedup", "2"],
                env,
                tmp_path / "pub.log",
            )
            listener.spin_until(lambda: pub.poll() is not None, 60.0)
            assert pub.returncode == 0, (tmp_path / "pub.log").read_text()
            listener.spin_until(lambda: False, 1.0)
    finally:
        listener.close()
    live = []
    for _, m in listener.received[topic]:
        if not live or live[-1] != m.state:
            live.append(m.state)
    # The live node starts STALE before the data and may go STALE after it: compare the
    # sequence while data flowed.
    while live and live[0] == "STALE":
        live.pop(0)
    while live and live[-1] == "STALE":
        live.pop()
    offline_core = list(offline)
    while offline_core and offline_core[0] == "STALE":
        offline_core.pop(0)
    assert live == offline_core, (live, offline)
