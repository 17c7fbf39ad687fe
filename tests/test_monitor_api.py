"""The Monitor API contract: signatures, exports, frozen JSON-able output, purity."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import json
import math
from pathlib import Path

import numpy as np
import pytest
from test_monitor_support import NS, Feeder, constant, fast_config, noise, toy_map

import disk_flutter_ros.monitor as monitor_pkg
from disk_flutter_ros.monitor import Assessment, Monitor, MonitorConfig, Recommendation
from disk_flutter_ros.vocabulary import State

PKG = Path(monitor_pkg.__file__).parent


def test_exports():
    assert {"Monitor", "MonitorConfig", "Assessment", "Recommendation"} <= set(monitor_pkg.__all__)


def test_signatures():
    assert list(inspect.signature(Monitor).parameters) == ["fmap", "config"]
    assert list(inspect.signature(Monitor.on_speed).parameters) == [
        "self",
        "stamp_ns",
        "speed_rpm",
    ]
    p = inspect.signature(Monitor.on_probe_frame).parameters
    assert list(p) == [
        "self",
        "probe_id",
        "stamp_ns",
        "sample_rate_hz",
        "samples_m",
        "radius_m",
        "angle_rad",
    ]
    assert math.isnan(p["radius_m"].default) and math.isnan(p["angle_rad"].default)
    assert list(inspect.signature(Monitor.update).parameters) == ["self", "now_ns"]


def test_assessment_and_recommendation_fields():
    names = {f.name for f in dataclasses.fields(Assessment)}
    assert {
        "stamp_ns", "state", "level", "speed_rpm", "zone_label", "zone_start_rpm",
        "zone_end_rpm", "distance_to_zone_rpm", "in_zone", "dominant_freq_hz", "matched_line",
        "matched_line_freq_hz", "growth_rate_1_s", "amplitude_m", "locked_in", "message",
        "faults", "recommendation", "peaks", "spectrum",
    } <= names  # fmt: skip
    assert [f.name for f in dataclasses.fields(Recommendation)] == [
        "recommended_rpm", "window_start_rpm", "window_end_rpm", "margin_rpm", "direction",
        "stop_recommended", "reason", "crossing",
    ]  # fmt: skip


def _running_assessments():
    mon = Monitor(toy_map(), fast_config())
    n = noise(1e-6, seed=51)
    sig = lambda pid, t: n(t.size) + 8e-6 * np.sin(2 * np.pi * 62.5 * t)  # noqa: E731
    f = Feeder(mon, sig, constant(1200.0))
    return mon, f, f.run(3.0)


def test_output_is_frozen_and_json_serialisable():
    _, _, out = _running_assessments()
    a = out[-1]
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.state = State.OK  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.recommendation.direction = 1  # type: ignore[misc]
    assert a.spectrum is not None
    with pytest.raises(ValueError):
        a.spectrum.amplitude_m[0] = 1.0
    d = a.to_dict(include_spectrum=True)
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["state"] == "OK" and back["level"] == 0
    assert back["peaks"][0]["label"] == "BW(3,0)"
    assert len(back["spectrum"]["freq_hz"]) == len(back["spectrum"]["amplitude_m"]) > 100
    assert a.to_dict()["spectrum"] is None
    # Unknown numbers are NaN in the dataclass and None in JSON.
    early = Monitor(toy_map()).update(0)
    assert math.isnan(early.speed_rpm) and math.isnan(early.dominant_freq_hz)
    assert json.loads(json.dumps(early.to_dict(), allow_nan=False))["speed_rpm"] is None


def test_update_is_cheap_when_nothing_new():
    mon, f, _ = _running_assessments()
    before = mon.update(f.t_ns + NS // 4)  # takes in the samples still pending
    again = [mon.update(f.t_ns + k * NS // 4) for k in range(2, 6)]
    # No new samples: the spectrum is not recomputed (same object), the result is stable.
    assert all(a.spectrum is before.spectrum for a in again)
    assert all(a.peaks == before.peaks for a in again)
    # New samples after the spectrum period: recomputed.
    f.run(0.5)
    assert f.history[-1].spectrum is not before.spectrum


def test_beyond_the_map_range_is_not_ok():
    mon = Monitor(toy_map(), fast_config())
    n = noise(1e-6, seed=52)
    out = Feeder(mon, lambda pid, t: n(t.size), constant(3200.0)).run(3.0)
    assert out[-1].state is State.APPROACHING
    assert "above the flutter map's range (3000 rpm)" in out[-1].message
    assert out[-1].recommendation.direction == -1


def test_config_defaults_when_omitted():
    assert Monitor(toy_map()).config == MonitorConfig()
    with pytest.raises(TypeError):
        Monitor(toy_map(), {"window_s": 2.0})  # type: ignore[arg-type]


FORBIDDEN_MODULES = {"rclpy", "mcap", "mcap_ros2", "rosbags", "time", "datetime", "threading"}


@pytest.mark.parametrize("path", sorted(PKG.glob("*.py")), ids=lambda p: p.name)
def test_monitor_core_is_pure(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                assert alias.name.split(".")[0] not in FORBIDDEN_MODULES, alias.name
            assert all(alias.name != "*" for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert (node.module or "").split(".")[0] not in FORBIDDEN_MODULES, node.module
            assert all(alias.name != "*" for alias in node.names), "star import"
    # No mutable defaults in function signatures.
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for d in node.args.defaults + node.args.kw_defaults:
                assert not isinstance(d, ast.List | ast.Dict | ast.Set), node.name
