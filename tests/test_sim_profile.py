"""The speed-profile language: parsing, errors that name the segment and the token, files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from disk_flutter_ros.errors import ConfigError
from disk_flutter_ros.sim.profile import (
    Segment,
    SpeedProfile,
    load_profile,
    parse_profile,
    profile_from_data,
)

EXAMPLE = "hold 1500 2s; ramp 1500 2600 10s; hold 2600 5s; cut 3s -2e6; ramp 2600 0 8s"


def test_example_parses_to_the_intended_speed_and_traction():
    p = parse_profile(EXAMPLE)
    assert [s.kind for s in p.segments] == ["hold", "ramp", "hold", "cut", "ramp"]
    assert p.duration_s == pytest.approx(28.0)
    t = np.array([0.0, 1.0, 2.0, 7.0, 12.0, 17.0, 18.5, 20.0, 24.0, 28.0])
    np.testing.assert_allclose(
        p.speed_rpm(t), [1500, 1500, 1500, 2050, 2600, 2600, 2600, 2600, 1300, 0]
    )
    np.testing.assert_allclose(p.traction_pa([16.9, 17.0, 19.9, 20.0]), [0, -2e6, -2e6, 0])
    assert p.cutting([16.9, 18.0, 20.5]).tolist() == [False, True, False]


def test_units_comments_newlines_and_short_ramp():
    p = parse_profile("# warm-up\nhold 1500rpm 500ms\nramp 1800 0.1min ; cut 1s -2MPa # cutting")
    assert p.segments[0] == Segment("hold", 0.5, 1500.0, 1500.0)
    assert p.segments[1] == Segment("ramp", 6.0, 1500.0, 1800.0)
    assert p.segments[2] == Segment("cut", 1.0, 1800.0, 1800.0, -2e6)
    cut = parse_profile("hold 10 1s; cut 1s 1.5e3kPa").segments[1]
    assert cut.traction_pa == pytest.approx(1.5e6)


@pytest.mark.parametrize(
    ("text", "segment", "token", "value"),
    [
        ("hold 1500 2s; spin 1500 2s", "segment 2", "keyword", "'spin'"),
        ("hold fast 2s", "segment 1", "RPM", "'fast'"),
        ("hold 1500 2x", "segment 1", "DURATION", "'2x'"),
        ("hold 1500 -2s", "segment 1", "DURATION", "'-2s'"),
        ("hold 1500 0s", "segment 1", "DURATION", "'0s'"),
        ("hold -5 2s", "segment 1", "RPM", "'-5'"),
        ("hold 1500", "segment 1", "hold", "'1500'"),
        ("hold 1500 2s 3s", "segment 1", "hold", "'1500 2s 3s'"),
        ("hold 1500 2s; ramp 1400 2000 3s", "segment 2", "FROM", "'1400'"),
        ("hold 1500 2s; ramp 1500 abc 3s", "segment 2", "TO", "'abc'"),
        ("hold 1500 2s; ramp 1500 nan 3s", "segment 2", "TO", "'nan'"),
        ("cut 2s -1e6", "segment 1", "keyword", "'cut'"),
        ("hold 1500 2s; cut 2s lots", "segment 2", "TRACTION_PA", "'lots'"),
        ("hold 1500 2s; cut -1e6", "segment 2", "cut", "'-1e6'"),
        ("hold 1500 1s;; hold 1500 inf", "segment 2", "DURATION", "'inf'"),
    ],
)
def test_errors_name_segment_token_and_value(text, segment, token, value):
    with pytest.raises(ConfigError) as info:
        parse_profile(text)
    msg = str(info.value)
    assert f"profile {segment} (" in msg
    assert token in info.value.field
    assert value in msg


def test_empty_profile_and_non_string_rejected():
    for text in ("", " ; ;", "# only a comment"):
        with pytest.raises(ConfigError, match="no segment"):
            parse_profile(text)
    with pytest.raises(ConfigError, match="must be a string"):
        parse_profile(42)  # type: ignore[arg-type]


def test_segments_must_join_without_jumps():
    with pytest.raises(ConfigError, match="no jumps"):
        SpeedProfile((Segment("hold", 1.0, 100.0, 100.0), Segment("hold", 1.0, 200.0, 200.0)))
    with pytest.raises(ConfigError, match="at least one segment"):
        SpeedProfile(())


segment_st = st.tuples(
    st.sampled_from(["hold", "ramp", "cut"]),
    st.floats(1e-3, 1e4, allow_nan=False),
    st.floats(0, 1e5, allow_nan=False),
    st.floats(-1e9, 1e9, allow_nan=False),
)


@settings(max_examples=60, deadline=None)
@given(st.floats(0, 1e5, allow_nan=False), st.lists(segment_st, min_size=1, max_size=6))
def test_text_round_trip_is_exact(start, parts):
    segs, speed = [], start
    for i, (kind, dur, rpm, traction) in enumerate(parts):
        if kind == "hold" or (kind == "cut" and i == 0):  # a cut needs a speed before it
            segs.append(Segment("hold", dur, speed, speed))
        elif kind == "ramp":
            segs.append(Segment("ramp", dur, speed, rpm))
            speed = rpm
        else:
            segs.append(Segment("cut", dur, speed, speed, traction))
    p = SpeedProfile(tuple(segs))
    assert parse_profile(p.to_text()) == p


def test_toml_and_text_files(tmp_path):
    (tmp_path / "a.toml").write_text(f'profile = "{EXAMPLE}"\n')
    assert load_profile(tmp_path / "a.toml") == parse_profile(EXAMPLE)
    (tmp_path / "b.toml").write_text(
        "[[segments]]\nkind = 'hold'\nrpm = 1500\nduration_s = 2\n"
        "[[segments]]\nkind = 'ramp'\nto_rpm = 2600\nduration_s = 10\n"
        "[[segments]]\nkind = 'cut'\nduration_s = 3\ntraction_pa = -2e6\n"
    )
    assert load_profile(tmp_path / "b.toml") == parse_profile(
        "hold 1500 2s; ramp 1500 2600 10s; cut 3s -2e6"
    )
    (tmp_path / "c.txt").write_text("# run-up\nhold 1500 2s\nramp 1500 2600 10s\n")
    assert load_profile(tmp_path / "c.txt").duration_s == 12.0


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"segments": [{"kind": "spin", "duration_s": 1}]}, "segments[0].kind"),
        ({"segments": [{"kind": "hold", "rpm": 10}]}, "segments[0].duration_s"),
        ({"segments": [{"kind": "hold", "rpm": "x", "duration_s": 1}]}, "segments[0].rpm"),
        (
            {"segments": [{"kind": "hold", "rpm": 1, "duration_s": 1, "speed": 2}]},
            "segments[0].speed",
        ),
        ({"segments": [{"kind": "ramp", "to_rpm": 1, "duration_s": 1}]}, "segments[0].from_rpm"),
        ({"profile": "hold 1 1s", "segments": []}, "profile"),
    ],
)
def test_toml_data_errors_name_the_key(data, field):
    with pytest.raises(ConfigError) as info:
        profile_from_data(data)
    assert info.value.field == field


def test_unreadable_and_invalid_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_profile(tmp_path / "missing.txt")
    (tmp_path / "bad.toml").write_text("profile = [")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_profile(tmp_path / "bad.toml")
