"""MonitorConfig: documented defaults, every invalid value rejected naming the field."""

from __future__ import annotations

import math
from dataclasses import fields

import pytest

from disk_flutter_ros.errors import ConfigError
from disk_flutter_ros.monitor import MonitorConfig
from disk_flutter_ros.monitor.config import ranges

FLOAT_FIELDS = sorted(n for n, r in ranges().items() if not r.integer)
INT_FIELDS = sorted(n for n, r in ranges().items() if r.integer)


def _bad_values() -> list[tuple[str, object]]:
    cases: list[tuple[str, object]] = []
    for name in FLOAT_FIELDS:
        cases += [(name, math.nan), (name, -1.0), (name, "1.0"), (name, True), (name, None)]
        if name != "operating_max_rpm":
            cases.append((name, math.inf))
        cases.append((name, -math.inf))
    for name in INT_FIELDS:
        lo, hi = int(ranges()[name].lo), int(ranges()[name].hi)
        cases += [(name, lo - 1), (name, hi + 1), (name, 2.5), (name, True), (name, "3")]
    cases += [
        ("peak_snr", 0.5),
        ("match_tolerance_rel", 0.5),
        ("amplitude_hysteresis_ratio", 1.0),
        ("spectrum_rate_hz", 0.0),
        ("window_s", 0.0),
        ("saturation_m", 0.0),
        ("expected_probes", ("p0", "p0")),
        ("expected_probes", ("",)),
        ("expected_probes", ["p0"]),
        ("expected_probes", "p0"),
        ("expected_probes", (1,)),
    ]
    return cases


def test_every_field_is_checked():
    checked = set(FLOAT_FIELDS) | set(INT_FIELDS) | {"expected_probes"}
    assert checked == {f.name for f in fields(MonitorConfig)}


def test_defaults_are_valid_and_documented():
    cfg = MonitorConfig()
    doc = MonitorConfig.__doc__ or ""
    for f in fields(MonitorConfig):
        assert f"{f.name} :" in doc, f"{f.name} is not documented"
        default = getattr(cfg, f.name)
        line = doc.split(f"{f.name} :", 1)[1].split("\n", 1)[0]
        documented = line.split("default ", 1)[1].strip()
        if isinstance(default, tuple):
            assert documented == repr(default), f.name
        else:
            assert float(documented) == default, f.name


@pytest.mark.parametrize(("name", "value"), _bad_values())
def test_invalid_value_names_the_field(name, value):
    with pytest.raises(ConfigError) as info:
        MonitorConfig(**{name: value})
    assert info.value.field == name
    assert name in str(info.value)
    assert repr(value) in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"window_s": 0.5}, "segment_s"),
        ({"min_freq_hz": 2000.0}, "min_freq_hz"),
        ({"operating_min_rpm": 3000.0, "operating_max_rpm": 2000.0}, "operating_min_rpm"),
        ({"recommend_margin_rpm": 60.0}, "recommend_margin_rpm"),
        ({"hysteresis_rpm": 30.0}, "recommend_margin_rpm"),
        ({"recommend_critical_margin_rpm": 30.0}, "recommend_critical_margin_rpm"),
        ({"max_probes": 1, "expected_probes": ("a", "b")}, "expected_probes"),
    ],
)
def test_inconsistent_fields_are_rejected(kwargs, field):
    with pytest.raises(ConfigError) as info:
        MonitorConfig(**kwargs)
    assert info.value.field == field


def test_from_dict_round_trip_and_conversions():
    cfg = MonitorConfig(expected_probes=("p0", "p1"), window_s=4.0, operating_max_rpm=2800.0)
    assert MonitorConfig.from_dict(cfg.to_dict()) == cfg
    got = MonitorConfig.from_dict({"window_s": 3, "expected_probes": ["a"], "max_peaks": 4})
    assert got.window_s == 3.0 and isinstance(got.window_s, float)
    assert got.expected_probes == ("a",)
    assert got.max_peaks == 4
    assert MonitorConfig.from_dict({}) == MonitorConfig()


def test_from_dict_rejects_unknown_keys_and_bad_values():
    with pytest.raises(ConfigError) as info:
        MonitorConfig.from_dict({"window_sec": 2.0})
    assert info.value.field == "window_sec"
    with pytest.raises(ConfigError) as info:
        MonitorConfig.from_dict({"max_peaks": 2.0})
    assert info.value.field == "max_peaks"
    with pytest.raises(ConfigError):
        MonitorConfig.from_dict(["window_s", 2.0])  # type: ignore[arg-type]


def test_config_is_frozen():
    cfg = MonitorConfig()
    with pytest.raises(AttributeError):
        cfg.window_s = 5.0  # type: ignore[misc]


def test_match_tolerance_is_absolute_or_relative():
    cfg = MonitorConfig(match_tolerance_hz=1.0, match_tolerance_rel=0.02)
    assert cfg.match_tolerance(10.0) == 1.0
    assert cfg.match_tolerance(1000.0) == pytest.approx(20.0)


def test_every_setting_has_a_description_and_every_number_a_range():
    from disk_flutter_ros.monitor.config import descriptions

    docs = descriptions()
    assert set(docs) == {f.name for f in fields(MonitorConfig)}
    assert all(len(text) > 15 for text in docs.values()), docs
    assert set(FLOAT_FIELDS) | set(INT_FIELDS) == set(docs) - {"expected_probes"}
