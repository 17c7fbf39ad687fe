"""The dashboard's pure view model: states -> colours, staleness on injected time, text
passed through as text, no NaN in the JSON, safe-speed advice, history, peaks, the map."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from disk_flutter_ros.dashboard import viewmodel as vm
from disk_flutter_ros.dashboard.app import namespaces
from disk_flutter_ros.errors import ConfigError
from disk_flutter_ros.vocabulary import STATE_LEVEL, Level, State

STATIC = Path(vm.__file__).parent / "static"


def status(state: str = "OK", **kw):
    f = {
        "saw_id": "saw1",
        "level": int(STATE_LEVEL[State(state)]) if state in set(State) else int(Level.ERROR),
        "state": state,
        "speed_rpm": 2000.0,
        "zone": "RW(2,0)+ST(0,0) 2417-2474 rpm",
        "zone_start_rpm": 2417.0,
        "zone_end_rpm": 2474.0,
        "distance_to_zone_rpm": 417.0,
        "dominant_freq_hz": 33.3,
        "matched_line": "ST(0,0)",
        "matched_line_freq_hz": 33.0,
        "growth_rate_1_s": -0.1,
        "amplitude_m": 5e-6,
        "locked_in": False,
        "message": f"{state} at 2000 rpm",
    }
    f.update(kw)
    return f


def safe(direction: int = 0, rec: float = 2000.0, stop: bool = False, reason: str = "stay"):
    return {
        "saw_id": "saw1",
        "recommended_rpm": rec,
        "window_start_rpm": 1450.0,
        "window_end_rpm": 2380.0,
        "margin_rpm": 380.0,
        "direction": direction,
        "stop_recommended": stop,
        "reason": reason,
    }


EXPECTED = {
    State.OK: "ok",
    State.APPROACHING: "warn",
    State.RESONANCE: "warn",
    State.FLUTTER: "error",
    State.LOCKED_IN: "error",
    State.SENSOR_FAULT: "fault",  # a fault of the monitoring, not flutter: its own colour
    State.STALE: "stale",
}


def test_expected_table_covers_every_state():
    assert set(EXPECTED) == set(State)


@pytest.mark.parametrize("state", list(State))
def test_every_state_maps_to_its_colour(state):
    t = vm.SawTracker("/saw1")
    t.on_status(status(state.value), now=10.0)
    v = t.view(now=10.5)
    assert v["indicator"] == EXPECTED[state]
    assert (
        v["label"]
        == {"ok": "OK", "warn": "WARN", "error": "ERROR", "stale": "STALE", "fault": "FAULT"}[
            EXPECTED[state]
        ]
    )
    assert v["state"] == state.value
    assert v["fresh"] is True
    assert v["headline"] == vm.HEADLINE[state]
    assert v["reason"][0] == f"{state.value} at 2000 rpm"


@pytest.mark.parametrize("bad", ["", "EXPLODED", "ok", "<b>OK</b>", None, 3])
def test_unknown_state_is_an_error_never_ok(bad):
    t = vm.SawTracker("/saw1")
    f = status("OK")
    f.update(state=bad, level=0)
    t.on_status(f, now=1.0)
    v = t.view(now=1.1)
    assert v["indicator"] == "error"
    assert "Unknown state" in v["reason"][0]


def test_no_status_yet_is_stale():
    v = vm.SawTracker("/saw3").view(now=5.0)
    assert v["indicator"] == "stale" and v["fresh"] is False and v["state"] == "NO STATUS"
    assert "/saw3/flutter_status" in v["reason"][0]
    assert v["details"] == [] and v["speed_rpm"] is None


def test_stale_after_two_seconds_without_status_then_back_on_restart():
    t = vm.SawTracker("/saw1")
    t.on_status(status("FLUTTER"), now=100.0)
    t.on_safe_speed(safe(-1, 2339.0), now=100.0)
    assert t.view(now=101.0)["indicator"] == "error"
    v = t.view(now=101.999)
    assert v["indicator"] == "error" and v["fresh"]
    v = t.view(now=102.001)  # > 2 s: grey, whatever the last state said
    assert v["indicator"] == "stale" and v["label"] == "STALE" and not v["fresh"]
    assert v["state"] == "NO STATUS"
    assert "No flutter status for 2.0 s" in v["reason"][0] and "FLUTTER" in v["reason"][0]
    assert v["advice"] == "" and v["recommended_rpm"] is None  # no advice from old data
    assert v["peaks"]["dominant"] is None
    assert t.view(now=200.0)["age_s"] == 100.0
    # The node restarts: its (latched) status comes back and the saw is live again.
    t.on_status(status("STALE"), now=205.0)
    t.on_safe_speed(safe(-1, 2339.0), now=205.0)
    v = t.view(now=205.1)
    assert v["indicator"] == "stale" and v["fresh"] and v["state"] == "STALE"
    assert v["advice"] == "Data stale; last advice: Lower by 339 rpm to 2339 rpm"
    assert v["speed_stale"] and v["details_stale"]  # the node's values are old: greyed
    t.on_status(status("OK"), now=206.0)
    assert t.view(now=206.2)["indicator"] == "ok"


def test_stale_after_is_configurable():
    t = vm.SawTracker("/saw1", stale_after_s=0.5)
    t.on_status(status("OK"), now=0.0)
    assert t.view(0.4)["indicator"] == "ok"
    assert t.view(0.6)["indicator"] == "stale"


def test_markup_is_passed_through_as_plain_text():
    evil = '<script>alert("x")</script><img src=x onerror="alert(1)">&amp;'
    t = vm.SawTracker("/saw1")
    t.on_status(status("FLUTTER", message=evil, saw_id=evil, zone=evil), now=1.0)
    t.on_safe_speed(safe(-1, 2339.0, reason=evil), now=1.0)
    v = t.view(now=1.1)
    # Unchanged (not escaped twice, not stripped): the page shows it with textContent.
    assert v["reason"] == [evil]  # the message once; the safe-speed reason under the advice
    assert v["advice_reason"] == evil
    assert v["saw_id"] == evil[:100]
    assert v["details"][0][1].startswith(evil[:100])
    text = json.dumps(v, allow_nan=False)
    assert json.loads(text)["reason"][0] == evil


def test_long_text_is_cut():
    t = vm.SawTracker("/saw1")
    t.on_status(status("OK", message="x" * 10_000), now=1.0)
    msg = t.view(now=1.0)["reason"][0]
    assert len(msg) == vm.TEXT_MAX and msg.endswith("…")


def test_page_never_parses_data_as_markup():
    js = (STATIC / "dashboard.js").read_text()
    for sink in ("innerHTML", "outerHTML", "insertAdjacentHTML", "document.write", "eval("):
        assert sink not in js, sink
    assert "textContent" in js
    html = (STATIC / "index.html").read_text()
    assert "<script>" not in html and "http://" not in html and "https://" not in html
    assert "onclick" not in html  # no inline handlers (the CSP forbids them anyway)


def test_non_finite_numbers_become_none():
    t = vm.SawTracker("/saw1")
    t.on_status(
        status(
            "STALE",
            speed_rpm=math.nan,
            dominant_freq_hz=math.inf,
            growth_rate_1_s=-math.inf,
            amplitude_m=math.nan,
            zone_start_rpm=math.nan,
        ),
        now=1.0,
    )
    t.on_safe_speed(safe(0, math.nan), now=1.0)
    v = t.view(now=1.5)
    json.dumps(v, allow_nan=False)
    assert v["speed_rpm"] is None and v["speed_text"] == "—"
    assert v["peaks"]["dominant"] is None and v["zone"] is None
    assert v["advice"] == "No speed recommendation (speed unknown)"
    assert dict(v["details"])["Growth rate"] == "—"
    assert vm.num(True) is None and vm.num("3.5") == 3.5 and vm.num(object()) is None


@pytest.mark.parametrize(
    ("direction", "stop", "advice"),
    [
        (-1, False, "Lower by 339 rpm to 2339 rpm"),
        (1, False, "Raise by 339 rpm to 2339 rpm"),
        (0, False, "Keep this speed"),
        (-1, True, "STOP THE SAW: no stable speed within the operating limits"),
    ],
)
def test_safe_speed_advice(direction, stop, advice):
    t = vm.SawTracker("/saw1")
    t.on_status(status("FLUTTER"), now=1.0)
    t.on_safe_speed(safe(direction, 2339.0, stop=stop, reason="because"), now=1.0)
    v = t.view(now=1.2)
    assert v["advice"] == advice
    assert v["stop"] is stop
    assert v["recommended_rpm"] == 2339.0 and v["recommended_text"] == "2339 rpm"
    assert v["window_rpm"] == (1450.0, 2380.0) and v["window_text"] == "1450 – 2380 rpm"
    assert v["advice_reason"] == "because" and "because" not in v["reason"]


def test_old_safe_speed_is_not_shown():
    t = vm.SawTracker("/saw1")
    t.on_safe_speed(safe(-1, 2339.0), now=1.0)
    t.on_status(status("FLUTTER"), now=5.0)
    v = t.view(now=5.1)
    assert v["advice"] == "" and v["recommended_rpm"] is None


def test_current_speed_prefers_fresh_spindle_speed():
    t = vm.SawTracker("/saw1")
    t.on_status(status("OK", speed_rpm=2000.0), now=1.0)
    t.on_speed(2010.4, now=1.5)
    assert t.view(now=1.6)["speed_text"] == "2010 rpm"
    t.on_status(status("OK", speed_rpm=2020.0), now=3.8)
    assert t.view(now=3.9)["speed_rpm"] == 2020.0  # the spindle speed is 2.4 s old


def test_history_records_states_and_the_greys_of_missing_data():
    t = vm.SawTracker("/saw1")
    for k, st in enumerate(["STALE", "OK", "OK", "APPROACHING", "FLUTTER", "FLUTTER"]):
        t.on_status(status(st), now=10.0 + k * 0.1)
        t.view(now=10.0 + k * 0.1 + 0.01)
    v = t.view(now=13.0)  # 2.5 s after the last status: stale
    states = [(h["cls"], h["state"]) for h in v["history"]]
    assert states == [
        ("stale", "STALE"),
        ("ok", "OK"),
        ("warn", "APPROACHING"),
        ("error", "FLUTTER"),
        ("stale", "NO STATUS"),
    ]
    h = v["history"]
    assert h[-1]["end_ago_s"] == 0.0
    assert all(a["start_ago_s"] >= b["start_ago_s"] for a, b in itertools.pairwise(h))
    # Old history is dropped.
    v = t.view(now=13.0 + vm.HISTORY_S + 10.0)
    assert [x["state"] for x in v["history"]] == ["NO STATUS"]


def test_measured_peaks_and_trail():
    t = vm.SawTracker("/saw1")
    for k in range(5):
        t.on_status(status("FLUTTER", speed_rpm=2450.0, dominant_freq_hz=6.4), now=k * 0.1)
    f = np.arange(0, 100, 0.5)
    a = 1e-6 + 8e-4 * np.exp(-(((f - 6.5) / 0.6) ** 2)) + 2e-4 * np.exp(-(((f - 40.5) / 0.6) ** 2))
    t.on_spectrum(2450.0, f, a, now=0.4)
    p = t.view(now=0.5)["peaks"]
    assert p["dominant"] == [2450.0, 6.4]
    assert len(p["trail"]) == 5
    assert [round(x[1], 1) for x in p["spectrum"]] == [6.5, 40.5]
    assert p["spectrum"][0][2] == 1.0 and 0.2 < p["spectrum"][1][2] < 0.3
    assert t.view(now=3.0)["peaks"]["spectrum"] == []  # old spectrum is not drawn
    assert t.view(now=100.0)["peaks"]["trail"] == []


def test_spectrum_peaks_edge_cases():
    assert vm.spectrum_peaks([], []) == []
    assert vm.spectrum_peaks([0, 1, 2], [0, 0, 0]) == []
    assert vm.spectrum_peaks([0, 1, 2, 3], [0, 1]) == []
    f = np.arange(10.0)
    a = np.array([9, 0, 1, 0, 3, 0, np.nan, 0, 2, 0], dtype=float)
    peaks = vm.spectrum_peaks(f, a, count=2, rel_floor=0.0)
    assert [p[0] for p in peaks] == [4.0, 8.0]  # 0 Hz skipped, NaN ignored, largest first


def test_hub_routes_by_namespace_and_diagnostics_by_name():
    hub = vm.DashboardHub(["/saw1", "/saw10"])
    hub.on_status("/saw10", status("FLUTTER"), now=1.0)
    hub.on_status("/elsewhere", status("OK"), now=1.0)  # ignored
    hub.on_diagnostic(b"\x02", "/saw10/flutter_monitor: flutter", "FLUTTER!", now=1.0)
    hub.on_diagnostic(b"\x00", "/saw1/flutter_monitor: flutter", "fine", now=1.0)
    hub.on_diagnostic(0, "/other/node: x", "not ours", now=1.0)
    hub.on_speed("/saw1", 1500.0, now=1.0)
    hub.on_safe_speed("/saw10", safe(-1, 2339.0), now=1.0)
    hub.on_spectrum("/saw10", 2450.0, [0, 1, 2, 3], [0, 0, 1, 0], now=1.0)
    snap = hub.snapshot(now=1.5)
    json.dumps(snap, allow_nan=False)
    assert snap["type"] == "update" and snap["stale_after_s"] == 2.0
    s1, s10 = snap["saws"]
    assert (s1["namespace"], s1["indicator"], s1["speed_text"]) == ("/saw1", "stale", "1500 rpm")
    assert (s10["namespace"], s10["indicator"]) == ("/saw10", "error")
    # /saw10 has a status: its /diagnostics message (the status message of its moment) is
    # not repeated; /saw1 has none, so its /diagnostics message is all there is.
    assert s10["diagnostic"]["name"].startswith("/saw10/")
    assert s10["diagnostic"]["message"] == "" and s10["diagnostic"]["indicator"] == "error"
    assert s1["diagnostic"]["message"] == "fine" and s1["diagnostic"]["indicator"] == "ok"
    assert s10["peaks"]["spectrum"] == [[2450.0, 2.0, 1.0]]
    with pytest.raises(ValueError, match="namespace"):
        vm.DashboardHub([])


def test_campbell_view_of_the_default_map(default_map):
    c = vm.campbell_view(default_map)
    json.dumps(c, allow_nan=False)
    assert c["max_rpm"] == default_map.max_rpm
    assert len(c["branches"]) == len(default_map.branches)
    b = c["branches"][0]
    assert len(b["rpm"]) == len(b["freq"]) == len(b["wave"])
    assert {w for br in c["branches"] for w in br["wave"]} <= {"FW", "BW", "RW", "ST"}
    zone = next(z for z in default_map.flutter_zones if not z.open_start and not z.open_end)
    cz = c["zones"][list(default_map.zones).index(zone)]
    assert cz["kind"] == "flutter"
    assert abs(cz["start_rpm"] - zone.start_rpm) < 0.1 and abs(cz["end_rpm"] - zone.end_rpm) < 0.1
    assert len(c["critical"]) == len(default_map.critical_speeds)
    top_zone_f = max(z.frequency_hz for z in default_map.zones)
    assert 3 * top_zone_f <= c["default_freq_max_hz"] < 6 * top_zone_f
    assert c["freq_max_hz"] >= max(max(br.freq_hz) for br in default_map.branches)


@pytest.mark.parametrize(
    ("x", "ceil"), [(52.0, 60.0), (0.7, 0.8), (100.0, 100.0), (101.0, 120.0), (0.0, 1.0)]
)
def test_nice_ceiling(x, ceil):
    assert vm.nice_ceiling(x) == pytest.approx(ceil)


def test_namespace_option():
    assert namespaces(None) == ("/saw1",)
    assert namespaces(["saw2", "/saw3/", "/saw2", "saw4,saw5"]) == (
        "/saw2",
        "/saw3",
        "/saw4",
        "/saw5",
    )
    for bad in (["/saw 1"], ["/1saw"], ["/saw<script>"], [","]):
        with pytest.raises(ConfigError, match="--namespace"):
            namespaces(bad)


def test_old_values_of_a_blind_node_are_greyed_with_their_age():
    """The node keeps publishing (STALE) after the saw stopped: its status is fresh, its
    values are not; they are marked stale with the age of the last live data."""
    t = vm.SawTracker("/saw1")
    t.on_status(status("OK", speed_rpm=2532.0, dominant_freq_hz=4.57), now=10.0)
    t.on_speed(2532.0, now=10.0)
    v = t.view(now=10.1)
    assert v["live"] and not v["speed_stale"] and not v["details_stale"]
    assert v["peaks"]["dominant"] == [2532.0, 4.57]
    for k in range(1, 30):  # 29 s of STALE statuses at 1 Hz, no speed messages
        t.on_status(status("STALE", speed_rpm=2532.0, dominant_freq_hz=4.57), now=10.0 + k)
    v = t.view(now=39.0)
    assert v["fresh"] and not v["live"] and v["indicator"] == "stale"
    assert v["speed_text"] == "2532 rpm" and v["speed_stale"]
    assert v["speed_age_text"] == "29.0 s old"
    assert v["details_stale"] and v["details_age_text"] == "values 29.0 s old"
    rows = dict(v["details"])
    assert rows["Measured values"].startswith("29.0 s old")
    assert rows["Last status"] == "0.0 s ago"
    assert v["peaks"]["dominant"] is None  # no old operating point on the Campbell panel


def test_map_of_another_disk_is_a_fault():
    t = vm.SawTracker("/saw1", map_id="aaaaaaaaaaaaaaaa")
    t.on_status(status("FLUTTER", map_id="aaaaaaaaaaaaaaaa"), now=1.0)
    v = t.view(now=1.1)
    assert v["indicator"] == "error" and not v["map_mismatch"] and v["zone"] is not None
    t.on_status(status("OK", map_id="bbbbbbbbbbbbbbbb"), now=2.0)
    v = t.view(now=2.1)
    assert v["map_mismatch"] and v["indicator"] == "fault" and v["state"] == "MAP MISMATCH"
    assert "bbbbbbbbbbbbbbbb" in v["reason"][0] and "aaaaaaaaaaaaaaaa" in v["reason"][0]
    assert v["zone"] is None and v["peaks"]["dominant"] is None  # nothing drawn on it
    # A node without a map id (older node) is not a mismatch.
    t.on_status(status("OK", map_id=""), now=3.0)
    assert not t.view(now=3.1)["map_mismatch"]


def test_headline_in_words_state_once_and_no_sentence_repeated():
    hub = vm.DashboardHub(["/saw1"])
    hub.on_status("/saw1", status("OK"), now=1.0)
    hub.on_safe_speed("/saw1", safe(0, 2000.0, reason="2000 rpm is in the stable window"), 1.0)
    hub.on_diagnostic(0, "/saw1/flutter_monitor", "OK at 2000 rpm", now=1.0)
    v = hub.snapshot(1.1)["saws"][0]
    assert v["headline"] == "Running normally" and v["state_line"] == "OK"
    texts = [*v["reason"], v["advice_reason"], v["diagnostic"]["message"]]
    assert texts.count("OK at 2000 rpm") == 1 and v["diagnostic"]["message"] == ""
    hub.on_status("/saw1", status("APPROACHING"), now=2.0)
    hub.on_diagnostic(
        1, "/saw1/flutter_monitor", "APPROACHING at 2000 rpm Node input: late.", now=2.0
    )
    v = hub.snapshot(2.1)["saws"][0]
    assert v["state_line"] == "APPROACHING · WARN"
    assert v["diagnostic"]["message"] == "Node input: late."


def test_mode_labels_get_words():
    assert vm.mode_words("RW(2,0)").startswith("reflected wave")
    assert "2 nodal diameters" in vm.mode_words("RW(2,0)")
    assert "1 nodal circle" in vm.mode_words("BW(3,1)")
    assert vm.mode_words("ST(0,0)").startswith("umbrella")
    assert vm.mode_words("runout") == ""
    words = vm.zone_words("RW(2,0)+ST(0,0) 2417-2474 rpm")
    assert words == "where the reflected wave meets the umbrella mode"
    t = vm.SawTracker("/saw1")
    t.on_status(status("FLUTTER", matched_line="RW(2,0)"), now=1.0)
    rows = dict(t.view(now=1.1)["details"])
    assert rows["Matched line"].startswith("RW(2,0) (predicted 33.00 Hz): reflected wave")
    assert "where the reflected wave meets the umbrella mode" in rows["Nearest zone"]


def test_map_mismatch_is_one_history_segment():
    t = vm.SawTracker("/saw1", map_id="aaaaaaaaaaaaaaaa")
    for k in range(5):
        t.on_status(status("OK", map_id="bbbbbbbbbbbbbbbb"), now=1.0 + 0.1 * k)
        v = t.view(now=1.05 + 0.1 * k)
    assert [h["state"] for h in v["history"]] == ["MAP MISMATCH"]
    assert v["peaks"]["trail"] == []


def test_the_crossing_is_said_once():
    crossing = "on the way: critical speed 2384 rpm; no stable speed short of it: pass quickly"
    t = vm.SawTracker("/saw1")
    msg = f"FLUTTER at 2453 rpm: lower the speed to 2339 rpm ({crossing}) now."
    t.on_status(status("FLUTTER", message=msg), now=1.0)
    s = safe(-1, 2339.0, reason=f"2453 rpm is inside the zone; nearest 2339 rpm; {crossing}")
    s["crossing"] = crossing
    t.on_safe_speed(s, now=1.0)
    t.on_diagnostic(2, "/saw1/flutter_monitor", "FLUTTER at 2452 rpm: older words", now=1.0)
    v = t.view(now=1.1)
    v["diagnostic"] = t.diagnostic_view(1.1)
    assert v["crossing"] == crossing
    assert v["reason"] == ["FLUTTER at 2453 rpm: lower the speed to 2339 rpm now."]
    assert v["advice_reason"] == "2453 rpm is inside the zone; nearest 2339 rpm"
    assert v["diagnostic"]["message"] == ""
    t.on_diagnostic(2, "/saw1/flutter_monitor", "FLUTTER old. Node input: behind.", now=1.2)
    assert t.diagnostic_view(1.3)["message"] == "Node input: behind."
