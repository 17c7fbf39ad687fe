"""Replay of the recorded bags in bags/: ground truth, the JSON contract, the report, and
the live node fed by --republish against the offline replay."""

from __future__ import annotations

import itertools
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from test_monitor_support import toy_map

from disk_flutter_ros.bag import PROJECT_METADATA, read_metadata
from disk_flutter_ros.replay import ReplayResult, replay
from disk_flutter_ros.replay.run import SPECTROGRAM_MAX_ROWS, TIMELINE_MAX_ROWS, _Collector
from disk_flutter_ros.vocabulary import STATE_LEVEL, State

from rosproc import REPO, Listener, monitor_args, processes, ros_env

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
        if e.t_s <= t:
            current = e.state
    return current


def states_between(events, t0, t1):
    out = {state_at(events, t0)}
    out |= {e.state for e in events if t0 <= e.t_s <= t1}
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
        assert not any(z.max_state in ("FLUTTER", "LOCKED_IN") for z in zones)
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
    assert (
        d["message_counts"]["/saw1/probes"]["analysed"] == 554
    )  # every probe frame of the recorded bag (make bags)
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


@pytest.mark.serial  # ROS 2 processes on a timeline: make test's serial pass
def test_live_node_fed_by_republish_matches_the_offline_replay(bag_map, tmp_path):
    from disk_flutter_msgs.msg import FlutterStatus

    from disk_flutter_ros.ros import qos

    bag = BAGS / "runup-through-zone.mcap"
    offline = replay([bag], bag_map).state_sequence()
    domain = 71
    env = ros_env(domain, tmp_path / "log")
    map_file = tmp_path / "map.json"
    bag_map.save(map_file)
    listener = Listener(domain)
    topic = "/saw1/flutter_status"
    listener.subscribe(FlutterStatus, topic, qos.LATCHED)
    try:
        with processes() as start:
            start(
                monitor_args({"map_file": map_file, "use_sim_time": "true"}),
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


def _assessment(k: int, state: str, rng) -> SimpleNamespace:
    """A stand-in for the Monitor's Assessment at update ``k`` (0.1 s apart), with a new
    spectrum each time: what the collector reads of it, nothing else."""
    amp = rng.uniform(1e-7, 2e-7, 300)
    if k == PEAK_AT:
        amp[100] = 5e-5  # one strong line in one spectrum only
    speed = math.nan if k < 50 else 1000.0 + 0.01 * k
    return SimpleNamespace(
        stamp_ns=k * 100_000_000,
        state=State(state),
        level=STATE_LEVEL[State(state)],
        speed_rpm=speed,
        message=f"state {state}",
        amplitude_m=3e-5 if k == SPIKE_AT else 1e-6,
        recommendation=SimpleNamespace(
            recommended_rpm=speed,
            direction=0,
            stop_recommended=False,
            reason="",
            window_start_rpm=0.0,
            window_end_rpm=3000.0,
            crossing="",
        ),
        in_zone=False,
        zone_label="",
        locked_in=False,
        dominant_freq_hz=10.0,
        peaks=(),
        spectrum=SimpleNamespace(
            end_stamp_ns=k * 100_000_000,
            freq_hz=np.arange(300, dtype=float),  # 1 Hz bins: 251 up to 250 Hz
            amplitude_m=amp,
        ),
    )


PEAK_AT, SPIKE_AT = 12_345, 7_777


def test_the_collected_findings_stay_bounded_on_a_long_bag():
    """Ten times more spectra and five times more updates than the caps (a 35-minute bag,
    one spectrum per update), with state changes at long and very short intervals: the
    spectrogram keeps at most SPECTROGRAM_MAX_ROWS rows, the timeline at most
    TIMELINE_MAX_ROWS between state changes; times stay increasing, each row sits at the
    mean time and speed of the updates merged in it, a peak of one spectrum survives (max
    pooling), and every state change is kept (as an event and a timeline row)."""
    n = 10 * SPECTROGRAM_MAX_ROWS + 7
    changes = {0: "STALE", 60: "OK", 5000: "APPROACHING", 5001: "FLUTTER", 5003: "OK"}
    changes |= {k: "APPROACHING" if (k // 1000) % 2 else "OK" for k in range(9000, n, 1000)}
    changes |= {15_000: "SENSOR_FAULT", 15_001: "OK"}
    result = ReplayResult(bags=[], map_source="")
    collector = _Collector(result, 0, toy_map())
    rng = np.random.default_rng(7)
    state = "STALE"
    for k in range(n):
        state = changes.get(k, state)
        collector.add(_assessment(k, state, rng))
    collector.finish((n - 1) * 100_000_000)
    keys = {"bags", "map_source", "duration_s", "events", "zones_entered", "lockins"}
    keys |= {"recommendations", "frequencies", "message_counts", "errors"}
    keys |= {"gaps"}  # issue 18: an extension (gaps in the log times), nothing renamed
    assert set(result.to_dict()) == keys  # the JSON contract is kept
    # every state change is an event, at its own time
    want = [(k / 10, s) for k, s in sorted(changes.items())]
    want = [w for i, w in enumerate(want) if i == 0 or w[1] != want[i - 1][1]]
    assert [(e.t_s, e.state) for e in result.events] == want

    sg = result.spectrogram
    assert 0 < len(sg.rows) <= SPECTROGRAM_MAX_ROWS
    assert len(sg.t_s) == len(sg.speed_rpm) == len(sg.merged) == len(sg.rows)
    assert sum(sg.merged) == n and all(r.shape == (251,) for r in sg.rows)
    _check_rows(sg.t_s, sg.speed_rpm, sg.merged)
    amp = np.vstack(sg.rows)
    i, j = np.unravel_index(np.argmax(amp), amp.shape)
    assert amp[i, j] == np.float32(5e-5) and j == 100  # the peak survived
    first = int(np.sum(sg.merged[:i]))
    assert first <= PEAK_AT < first + sg.merged[i]  # in the row that holds its spectrum
    assert np.max(np.delete(amp, i, axis=0)) <= 2e-7  # and only there

    tl = result.timeline
    columns = [tl.t_s, tl.speed_rpm, tl.level, tl.state, tl.amplitude_m, tl.recommended_rpm]
    assert {len(c) for c in columns} == {len(tl.merged)} and sum(tl.merged) == n
    assert len(tl.t_s) <= TIMELINE_MAX_ROWS + 2 * len(result.events)
    assert len(tl.t_s) < n / 4
    _check_rows(tl.t_s, tl.speed_rpm, tl.merged)
    assert max(tl.amplitude_m) == 3e-5  # the largest amplitude of a merged row
    rows = dict(zip(tl.t_s, tl.state, strict=True))
    for e in result.events:  # each state change is a row of its own
        assert rows[e.t_s] == e.state
    for t, s, lv in zip(tl.t_s, tl.state, tl.level, strict=True):
        assert s == state_at(result.events, t) and lv == STATE_LEVEL[State(s)]


def _check_rows(t_s: list[float], speed_rpm: list[float], merged: list[int]) -> None:
    """Rows of merged updates (update k at 0.1 k s, speed 1000 + 0.01 k rpm from k = 50):
    increasing times, each row at the mean time and speed of its updates."""
    t = np.asarray(t_s)
    assert np.all(np.diff(t) > 0)
    start = np.concatenate([[0], np.cumsum(merged)[:-1]])
    mid = start + (np.asarray(merged) - 1) / 2  # mean index of the updates in a row
    np.testing.assert_allclose(t, 0.1 * mid, rtol=1e-9, atol=1e-9)
    known = start >= 50  # rows without an update before the first speed
    np.testing.assert_allclose(np.asarray(speed_rpm)[known], 1000.0 + 0.01 * mid[known])


def test_report_summary_first_advice_on_change_and_words_not_codes(bag_map, tmp_path):
    import re

    from disk_flutter_ros.plots.report import summary_line, write_report

    result = replay([BAGS / "runup-through-zone.mcap"], bag_map)
    line = summary_line(result)
    peak_um = max(a for a in result.timeline.amplitude_m if a == a) * 1e6
    assert line.startswith("1 zone entered, worst FLUTTER, peak ")
    assert f"peak {peak_um:.0f} µm" in line and "no lock-in" in line
    # Recommendations only on a change of advice: far fewer than the updates, and no two
    # neighbours alike.
    recs = result.recommendations
    assert 1 <= len(recs) <= 10 < len(result.timeline.t_s)
    keys = [(r["direction"], r["recommended_rpm"], r["crossing"]) for r in recs]
    assert all(a != b for a, b in itertools.pairwise(keys))
    page = write_report(result, bag_map, tmp_path / "r").read_text()
    body = page.split("<body>", 1)[1]
    first = re.sub(r"<[^>]+>", " ", body).split()
    assert " ".join(first[:8]).startswith("Flutter replay report 1 zone entered, worst FLUTTER")
    # The state, zone, lock-in and advice tables: words, no raw level / direction codes.
    part = page.split("<h2>State timeline", 1)[1].split("<h2>Measured", 1)[0]
    cells = re.findall(r"<td>([^<]*)</td>", part)
    assert cells and "False" not in cells and "True" not in cells
    assert not any(c in ("-1", "0", "1", "2", "3") for c in cells)
    # The advice in words, at the speed the recommendation gave, below the zone entered.
    first_zone = min(bag_map.flutter_zones, key=lambda z: z.start_rpm)
    lower = [r for r in recs if r["recommended_rpm"] < first_zone.start_rpm]
    assert lower and any(f"lower to {r['recommended_rpm']:.0f} rpm" in page for r in lower)
    locked = replay([BAGS / "lock-in.mcap"], bag_map)
    assert locked.lockins
    zone = locked.lockins[0]["zone"]
    assert any(z.zone == zone and z.max_state == "LOCKED_IN" for z in locked.zones_entered)
    assert "1 lock-in" in summary_line(locked)
