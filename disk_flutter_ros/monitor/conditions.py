"""The alarm rules: what the monitor observed -> entry / hold test of each alarm state.

``entry`` raises a state, ``hold`` (relaxed by the hysteresis) keeps it raised; the
:class:`~disk_flutter_ros.monitor.alarm.AlarmStateMachine` adds the dwell and priority.

- SENSOR_FAULT: any fault listed (active, or cleared less than ``fault_hold_s`` ago).
- STALE: no speed / probe data, or older than its timeout, or no spectrum yet.
- LOCKED_IN: see :mod:`~disk_flutter_ros.monitor.lockin`.
- FLUTTER: inside a zone with its component (on an unstable line or at the zone's
  frequency) present and growing at ``growth_threshold_1_s`` or more; or any non-runout
  component at ``flutter_amplitude_m``; or a probe saturated by the vibration (the
  amplitude is beyond the probe's range, see the monitor). Kept while within
  ``hysteresis_rpm`` of the zone with the component present (growing or not), or the
  amplitude above the threshold times ``1 - amplitude_hysteresis_ratio``, or saturated.
- RESONANCE: within ``critical_margin_rpm`` of a critical speed with a component at
  ``resonance_amplitude_m``; kept with margin + hysteresis and the relaxed amplitude.
- APPROACHING: within ``approach_margin_rpm`` of a zone (or inside it), within
  ``critical_margin_rpm`` of a critical speed, heading into one within
  ``approach_horizon_s`` at the current acceleration, or above the map's speed range
  (nothing is known there); kept with the margins + hysteresis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..solver.critical import CriticalSpeed
from ..solver.flutter_map import FlutterMap
from ..solver.zones import Zone
from ..vocabulary import State
from .alarm import Condition
from .assessment import Peak
from .config import MonitorConfig
from .lockin import LockIn
from .recommend import zone_label


@dataclass(frozen=True)
class SpeedPosition:
    """Where the speed is on the map: the speed (rpm) and its trend (rpm/s); the zone it
    is in, else the nearest one, and the distance to it (rpm, 0 inside); the nearest
    critical speed and the distance to it (rpm); the zone or critical speed the trend
    reaches soon, in words (``""``: none). Unknown: NaN, inf distances, None."""

    speed_rpm: float = math.nan
    speed_trend_rpm_s: float = math.nan
    zone: Zone | None = None
    in_zone: bool = False
    distance_to_zone_rpm: float = math.inf
    critical: CriticalSpeed | None = None
    distance_to_critical_rpm: float = math.inf
    heading: str = ""

    @classmethod
    def locate(
        cls, speed_rpm: float, speed_trend_rpm_s: float, fmap: FlutterMap, horizon_s: float
    ) -> SpeedPosition:
        """The position of ``speed_rpm`` (rpm) moving at ``speed_trend_rpm_s`` (rpm/s) on
        ``fmap``, looking ``horizon_s`` (s) ahead."""
        if not math.isfinite(speed_rpm):
            return cls(speed_rpm, speed_trend_rpm_s)
        inside = fmap.zone_at(speed_rpm)
        near, dist = fmap.nearest_zone(speed_rpm)
        crit, crit_dist = fmap.nearest_critical(speed_rpm)
        return cls(
            speed_rpm,
            speed_trend_rpm_s,
            zone=inside if inside is not None else near,
            in_zone=inside is not None,
            distance_to_zone_rpm=dist,
            critical=crit,
            distance_to_critical_rpm=crit_dist,
            heading=heading_into(speed_rpm, speed_trend_rpm_s, fmap, horizon_s),
        )


@dataclass(frozen=True)
class Observed:
    """What the alarm rules look at (rpm, m, 1/s; inf / None when unknown)."""

    position: SpeedPosition
    vibration_m: float
    zone_component: Peak | None
    lockin: LockIn
    faults: bool
    stale: bool
    #: A probe saturated by the vibration (amplitude beyond its range, not a sensor fault).
    beyond_range: bool = False


def heading_into(
    speed_rpm: float, speed_trend_rpm_s: float, fmap: FlutterMap, horizon_s: float
) -> str:
    """Plain description of the zone or critical speed the current acceleration reaches
    within ``horizon_s`` (the soonest one), or ``""``."""
    a = speed_trend_rpm_s
    if not math.isfinite(a) or a == 0.0 or horizon_s == 0.0 or not math.isfinite(speed_rpm):
        return ""
    ahead = speed_rpm + a * horizon_s
    lo, hi = min(speed_rpm, ahead), max(speed_rpm, ahead)
    best: tuple[float, str] | None = None
    for z in fmap.zones:
        if z.start_rpm <= hi and z.end_rpm >= lo and not z.contains(speed_rpm):
            eta = ((z.start_rpm if a > 0 else z.end_rpm) - speed_rpm) / a
            if best is None or eta < best[0]:
                best = (eta, f"heading into {z.kind} zone {zone_label(z)}")
    for c in fmap.critical_speeds:
        if lo <= c.rpm <= hi:
            eta = (c.rpm - speed_rpm) / a
            if best is None or eta < best[0]:
                best = (eta, f"heading for critical speed {c.rpm:.0f} rpm")
    if best is None:
        return ""
    return f"{best[1]} at {a:+.0f} rpm/s, in about {max(best[0], 0.0):.1f} s"


def alarm_conditions(obs: Observed, fmap: FlutterMap, cfg: MonitorConfig) -> dict[State, Condition]:
    """Entry and hold tests of every alarm state (see module docstring)."""
    keep = 1.0 - cfg.amplitude_hysteresis_ratio
    hyst = cfg.hysteresis_rpm
    amp = obs.vibration_m
    comp = obs.zone_component
    growing = (
        comp is not None
        and math.isfinite(comp.growth_rate_1_s)
        and comp.growth_rate_1_s >= cfg.growth_threshold_1_s
    )
    pos = obs.position
    dist, crit = pos.distance_to_zone_rpm, pos.distance_to_critical_rpm
    beyond = pos.speed_rpm > fmap.max_rpm
    return {
        State.SENSOR_FAULT: Condition(obs.faults, obs.faults),
        State.STALE: Condition(obs.stale, obs.stale),
        State.LOCKED_IN: Condition(obs.lockin.entry, obs.lockin.hold),
        State.FLUTTER: Condition(
            (pos.in_zone and growing) or amp >= cfg.flutter_amplitude_m or obs.beyond_range,
            (dist <= hyst and comp is not None)
            or amp >= cfg.flutter_amplitude_m * keep
            or obs.beyond_range,
        ),
        State.RESONANCE: Condition(
            crit <= cfg.critical_margin_rpm and amp >= cfg.resonance_amplitude_m,
            crit <= cfg.critical_margin_rpm + hyst and amp >= cfg.resonance_amplitude_m * keep,
        ),
        State.APPROACHING: Condition(
            dist <= cfg.approach_margin_rpm
            or crit <= cfg.critical_margin_rpm
            or bool(pos.heading)
            or beyond,
            dist <= cfg.approach_margin_rpm + hyst
            or crit <= cfg.critical_margin_rpm + hyst
            or bool(pos.heading)
            or pos.speed_rpm > fmap.max_rpm - hyst,
        ),
    }
