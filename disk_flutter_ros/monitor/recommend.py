"""Safe-speed recommendation: the nearest speed in a stable window with margin.

The stable windows are the map's :meth:`FlutterMap.safe_windows` inside the operating
limits, ``recommend_margin_rpm`` clear of every zone and ``recommend_critical_margin_rpm``
clear of every critical speed; they depend only on the map and the configuration, so they
are computed once. At a speed inside a window the advice is to stay; otherwise it is the
nearest window edge reachable without passing through a zone or a critical speed (the
lower one on a tie); when every window lies across one, the nearest edge, with what lies
in between and how to get past it (``Recommendation.crossing``: pass through quickly, or
stop the saw and restart); with no window at all, to stop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..solver.flutter_map import FlutterMap, SpeedWindow
from ..solver.zones import Zone
from ..vocabulary import ZoneKind
from .assessment import Recommendation
from .config import MonitorConfig


def zone_label(zone: Zone) -> str:
    """Plain label of a zone, e.g. ``"BW(6,0)+RW(4,0) 2417-2474 rpm"``."""
    modes = "+".join(zone.modes) if zone.modes else "unlabelled"
    prefix = "" if zone.kind == ZoneKind.FLUTTER else f"{zone.kind} "
    return f"{prefix}{modes} {zone.start_rpm:.0f}-{zone.end_rpm:.0f} rpm"


def stable_windows(fmap: FlutterMap, config: MonitorConfig) -> tuple[SpeedWindow, ...]:
    """Stable windows inside the operating limits, with the recommendation margins."""
    hi = None if math.isinf(config.operating_max_rpm) else config.operating_max_rpm
    return tuple(
        fmap.safe_windows(
            config.recommend_margin_rpm,
            min_rpm=config.operating_min_rpm,
            max_rpm=hi,
            critical_margin_rpm=config.recommend_critical_margin_rpm,
        )
    )


def _why_not_here(speed_rpm: float, fmap: FlutterMap, config: MonitorConfig) -> str:
    """Why ``speed_rpm`` is outside every stable window, naming the zone or speed."""
    zone = fmap.zone_at(speed_rpm)
    if zone is not None:
        return f"{speed_rpm:.0f} rpm is inside {zone.kind} zone {zone_label(zone)}"
    near, dist = fmap.nearest_zone(speed_rpm)
    if near is not None and dist < config.recommend_margin_rpm:
        side = "below" if speed_rpm < near.start_rpm else "above"
        return (
            f"{speed_rpm:.0f} rpm is {dist:.0f} rpm {side} {near.kind} zone {zone_label(near)} "
            f"(margin {config.recommend_margin_rpm:.0f} rpm)"
        )
    crit, cdist = fmap.nearest_critical(speed_rpm)
    if crit is not None and cdist < config.recommend_critical_margin_rpm:
        return (
            f"{speed_rpm:.0f} rpm is {cdist:.0f} rpm from critical speed {crit.rpm:.0f} rpm "
            f"(n={crit.n}, s={crit.s})"
        )
    top = min(config.operating_max_rpm, fmap.max_rpm)
    if speed_rpm < config.operating_min_rpm or speed_rpm > top:
        return (
            f"{speed_rpm:.0f} rpm is outside the operating range "
            f"{config.operating_min_rpm:.0f}-{top:.0f} rpm"
        )
    return f"{speed_rpm:.0f} rpm is not in a stable window"


def _margin(rpm: float, fmap: FlutterMap) -> float:
    return fmap.nearest_zone(rpm)[1]


def recommend(
    speed_rpm: float,
    windows: Sequence[SpeedWindow],
    fmap: FlutterMap,
    config: MonitorConfig,
) -> Recommendation:
    """Recommendation at ``speed_rpm`` (rpm; NaN if unknown), see module docstring."""
    top = min(config.operating_max_rpm, fmap.max_rpm)
    if not windows:
        return Recommendation(
            recommended_rpm=0.0,
            window_start_rpm=math.nan,
            window_end_rpm=math.nan,
            margin_rpm=_margin(0.0, fmap),
            direction=-1 if not (speed_rpm <= 0.0) else 0,
            stop_recommended=True,
            reason=(
                f"no stable speed between {config.operating_min_rpm:.0f} and {top:.0f} rpm "
                f"keeps {config.recommend_margin_rpm:.0f} rpm from every zone and "
                f"{config.recommend_critical_margin_rpm:.0f} rpm from every critical speed: "
                "stop the saw"
            ),
        )
    if not math.isfinite(speed_rpm):
        return Recommendation(
            math.nan, math.nan, math.nan, math.nan, 0, False, "speed unknown: no recommendation"
        )
    for w in windows:
        if w.contains(speed_rpm):
            return Recommendation(
                recommended_rpm=speed_rpm,
                window_start_rpm=w.start_rpm,
                window_end_rpm=w.end_rpm,
                margin_rpm=_margin(speed_rpm, fmap),
                direction=0,
                stop_recommended=False,
                reason=(
                    f"{speed_rpm:.0f} rpm is in the stable window "
                    f"{w.start_rpm:.0f}-{w.end_rpm:.0f} rpm: stay"
                ),
            )

    # Nearest point of a window reachable without passing a zone or critical speed; if
    # there is none, the nearest point of any window (on a tie the lower speed).
    def key(w: SpeedWindow) -> tuple[bool, float, float]:
        t = w.clamp(speed_rpm)
        return (bool(obstacles(speed_rpm, t, fmap)), abs(t - speed_rpm), t)

    best = min(windows, key=key)
    target = best.clamp(speed_rpm)
    direction = -1 if target < speed_rpm else 1
    where = "below" if direction < 0 else "above"
    between = obstacles(speed_rpm, target, fmap)
    crossing = ""
    if between:
        crossing = (
            f"on the way: {_and(between)}; no stable speed short of "
            f"{'it' if len(between) == 1 else 'them'}: pass quickly with no feed, or stop the "
            "saw and restart"
        )
    reason = (
        f"{_why_not_here(speed_rpm, fmap, config)}; the nearest stable speed is "
        f"{target:.0f} rpm ({abs(target - speed_rpm):.0f} rpm {where}, window "
        f"{best.start_rpm:.0f}-{best.end_rpm:.0f} rpm)"
    )
    if crossing:
        reason += f"; {crossing}"
    return Recommendation(
        recommended_rpm=target,
        window_start_rpm=best.start_rpm,
        window_end_rpm=best.end_rpm,
        margin_rpm=_margin(target, fmap),
        direction=direction,
        stop_recommended=False,
        reason=reason,
        crossing=crossing,
    )


def obstacles(from_rpm: float, to_rpm: float, fmap: FlutterMap) -> list[str]:
    """Zones and critical speeds passed on the way from ``from_rpm`` to ``to_rpm`` (rpm).

    A zone the speed is in now is being left, not passed; a zone counts when it lies
    wholly or partly beyond the current speed, before the target.
    """
    lo, hi = min(from_rpm, to_rpm), max(from_rpm, to_rpm)
    out = []
    for z in fmap.zones:
        if z.contains(from_rpm):
            continue
        if z.start_rpm < hi and z.end_rpm > lo:
            out.append(f"{z.kind} zone {zone_label(z)}")
    for c in fmap.critical_speeds:
        if lo < c.rpm < hi:
            out.append(f"critical speed {c.rpm:.0f} rpm")
    return out


def _and(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]
