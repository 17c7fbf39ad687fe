"""Safe-speed recommendation: nearest stable speed with margin, direction, reason, stop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_monitor_support import (
    CRITICAL_RPM,
    ZONE_END,
    ZONE_START,
    Feeder,
    constant,
    fast_config,
    noise,
    real_map,
    toy_map,
)

from disk_flutter_ros.monitor import Monitor, MonitorConfig
from disk_flutter_ros.monitor.recommend import recommend, stable_windows

CFG = MonitorConfig()  # recommend margins: 75 rpm from zones, 45 rpm from critical speeds


def _rec(speed, cfg=CFG, fmap=None):
    fmap = fmap or toy_map()
    return recommend(speed, stable_windows(fmap, cfg), fmap, cfg)


def test_inside_zone_nearer_the_lower_edge_goes_below():
    r = _rec(2010.0)
    assert r.recommended_rpm == pytest.approx(ZONE_START - 75.0)
    assert r.direction == -1 and not r.stop_recommended
    assert r.window_end_rpm == pytest.approx(ZONE_START - 75.0)
    assert r.window_start_rpm == pytest.approx(CRITICAL_RPM + 45.0)
    assert r.margin_rpm == pytest.approx(75.0)
    assert "inside flutter zone BW(3,0)+RW(2,0) 2000-2100 rpm" in r.reason
    assert "below" in r.reason


def test_inside_zone_nearer_the_upper_edge_goes_above():
    r = _rec(2090.0)
    assert r.recommended_rpm == pytest.approx(ZONE_END + 75.0)
    assert r.direction == 1
    assert "BW(3,0)+RW(2,0) 2000-2100 rpm" in r.reason and "above" in r.reason


def test_within_the_margin_outside_the_zone():
    r = _rec(2150.0)  # 50 rpm above the zone, margin 75
    assert (r.recommended_rpm, r.direction) == (pytest.approx(2175.0), 1)
    assert "50 rpm above flutter zone" in r.reason


def test_in_a_stable_window_stay():
    r = _rec(1800.0)
    assert (r.recommended_rpm, r.direction, r.stop_recommended) == (1800.0, 0, False)
    assert r.window_start_rpm <= 1800.0 <= r.window_end_rpm
    assert r.margin_rpm == pytest.approx(200.0)


def test_near_a_critical_speed():
    r = _rec(CRITICAL_RPM + 10.0)  # 1545 is 35 rpm away, 1455 is 55 rpm away
    assert (r.recommended_rpm, r.direction) == (pytest.approx(1545.0), 1)
    assert "critical speed 1500 rpm" in r.reason


def test_operating_limits():
    cfg = MonitorConfig(operating_min_rpm=1000.0, operating_max_rpm=2600.0)
    r = _rec(2800.0, cfg)
    assert (r.recommended_rpm, r.direction) == (2600.0, -1)
    assert "outside the operating range 1000-2600 rpm" in r.reason
    r = _rec(500.0, cfg)
    assert (r.recommended_rpm, r.direction) == (1000.0, 1)


@pytest.mark.parametrize(("lo", "hi"), [(1950.0, 2150.0), (2000.0, 2100.0), (1460.0, 1540.0)])
def test_no_stable_window_in_the_limits_recommends_stopping(lo, hi):
    cfg = MonitorConfig(operating_min_rpm=lo, operating_max_rpm=hi)
    assert stable_windows(toy_map(), cfg) == ()
    r = _rec(2050.0, cfg)
    assert r.stop_recommended and r.recommended_rpm == 0.0 and r.direction == -1
    assert math.isnan(r.window_start_rpm) and math.isnan(r.window_end_rpm)
    assert "stop the saw" in r.reason and f"{lo:.0f} and {hi:.0f} rpm" in r.reason
    # A window just wide enough exists once the limits open up.
    assert not _rec(2050.0, MonitorConfig(operating_min_rpm=lo - 100.0)).stop_recommended


def test_unknown_speed():
    r = _rec(math.nan)
    assert math.isnan(r.recommended_rpm) and r.direction == 0 and not r.stop_recommended


def _brute_force(fmap, speed, cfg):
    """Nearest speed on a 0.25 rpm grid clear of every zone and critical speed."""
    grid = np.arange(cfg.operating_min_rpm, fmap.max_rpm + 0.25, 0.25)
    ok = np.ones(grid.size, bool)
    for z in fmap.zones:
        ok &= (grid < z.start_rpm - cfg.recommend_margin_rpm) | (
            grid > z.end_rpm + cfg.recommend_margin_rpm
        )
    for c in fmap.critical_speeds:
        ok &= np.abs(grid - c.rpm) > cfg.recommend_critical_margin_rpm
    cand = grid[ok]
    return float(cand[np.argmin(np.abs(cand - speed))])


@pytest.mark.parametrize("where", ["start", "middle", "end"])
def test_real_map_recommendation_is_the_nearest_stable_speed(where):
    fmap = real_map()
    for zone in fmap.flutter_zones:
        speed = {
            "start": zone.start_rpm + 2.0,
            "middle": 0.5 * (zone.start_rpm + zone.end_rpm),
            "end": zone.end_rpm - 2.0,
        }[where]
        r = _rec(speed, CFG, fmap)
        expect = _brute_force(fmap, speed, CFG)
        assert r.recommended_rpm == pytest.approx(expect, abs=0.5), (zone, r)
        assert r.direction == (-1 if expect < speed else 1)
        assert fmap.zone_at(r.recommended_rpm) is None
        assert "flutter zone" in r.reason


def test_assessment_carries_the_recommendation():
    mon = Monitor(toy_map(), fast_config())
    quiet = noise(1e-6, seed=41)
    last = Feeder(mon, lambda pid, t: quiet(t.size), constant(2010.0)).run(3.0)[-1]
    assert last.recommendation == _rec(2010.0)
    assert "lower the speed to 1925 rpm" in last.message
    d = last.to_dict()
    assert d["recommendation"]["direction"] == -1
    assert d["state"] == "APPROACHING" and d["level"] == 1
