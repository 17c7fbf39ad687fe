"""foxglove/disk_flutter_layout.json: a Foxglove layout (configById + mosaic layout tree)
whose every panel is placed, and whose every message path names a real topic and field."""

from __future__ import annotations

import json
import re

import pytest

from disk_flutter_ros import vocabulary as voc

from rosproc import REPO

LAYOUT = REPO / "foxglove" / "disk_flutter_layout.json"
MSG_DIR = REPO / "msg_schemas" / "msg"
NS = voc.DEFAULT_NAMESPACE
TOPIC_TYPES = {
    f"{NS}/{voc.STATUS_TOPIC}": "FlutterStatus",
    f"{NS}/{voc.SAFE_SPEED_TOPIC}": "SafeSpeed",
    f"{NS}/{voc.SPECTRUM_TOPIC}": "Spectrum",
    f"{NS}/{voc.SPEED_TOPIC}": "SpindleSpeed",
    f"{NS}/{voc.PROBE_TOPIC}": "ProbeFrame",
}
PANEL_TYPES = {
    "Indicator",
    "StateTransitions",
    "DiagnosticSummary",
    "DiagnosticStatusPanel",
    "Plot",
    "RawMessages",
}


@pytest.fixture(scope="module")
def layout():
    return json.loads(LAYOUT.read_text())


def msg_fields(type_name: str) -> set[str]:
    fields = set()
    for line in (MSG_DIR / f"{type_name}.msg").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if not line or "=" in line:  # constants
            continue
        fields.add(line.split()[1])
    return fields


def leaves(node):
    if isinstance(node, str):
        return [node]
    assert node["direction"] in ("row", "column")
    assert 0 < node.get("splitPercentage", 50) < 100
    return leaves(node["first"]) + leaves(node["second"])


def test_layout_has_the_foxglove_shape(layout):
    assert set(layout) >= {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
    placed = leaves(layout["layout"])
    assert sorted(placed) == sorted(layout["configById"]), "every panel placed exactly once"
    for pid, cfg in layout["configById"].items():
        kind, _, suffix = pid.partition("!")
        assert kind in PANEL_TYPES and suffix, pid
        assert isinstance(cfg, dict) and cfg.get("foxglovePanelTitle"), pid


def message_paths(layout):
    for pid, cfg in layout["configById"].items():
        for key in ("path", "topicPath"):
            if key in cfg:
                yield pid, cfg[key]
        for p in cfg.get("paths", []):
            yield pid, p["value"]
        if "xAxisPath" in cfg:
            yield pid, cfg["xAxisPath"]["value"]


PATH_RE = re.compile(r"^(?P<topic>/[A-Za-z0-9_/]+)(?:\{(?P<filter>[^}]*)\})?(?:\.(?P<field>\w+))?")


def test_every_message_path_names_a_topic_and_a_field(layout):
    seen = set()
    for pid, path in message_paths(layout):
        m = PATH_RE.match(path)
        assert m, (pid, path)
        topic = m["topic"]
        if topic == voc.DIAGNOSTICS_TOPIC:
            continue
        assert topic in TOPIC_TYPES, (pid, path)
        fields = msg_fields(TOPIC_TYPES[topic])
        if m["filter"]:
            assert m["filter"].split("==")[0] in fields, (pid, path)
        if m["field"]:
            assert m["field"] in fields, (pid, path)
        seen.add((topic, m["field"]))
    # What the layout is for.
    assert (f"{NS}/flutter_status", "speed_rpm") in seen
    assert (f"{NS}/flutter_status", "growth_rate_1_s") in seen
    assert (f"{NS}/flutter_status", "state") in seen
    assert (f"{NS}/safe_speed", None) in seen
    assert (f"{NS}/probes", "samples_m") in seen


def test_state_indicator_covers_every_state(layout):
    ind = layout["configById"]["Indicator!flutterstate"]
    assert {r["rawValue"] for r in ind["rules"]} == {s.value for s in voc.State}
    for r in ind["rules"]:
        assert r["operator"] == "=" and re.fullmatch(r"#[0-9a-f]{6}", r["color"])
    diag = [c for k, c in layout["configById"].items() if k.startswith("Diagnostic")]
    assert diag and all(c["topicToRender"] == voc.DIAGNOSTICS_TOPIC for c in diag)
