"""Operator messages: what is happening, where (speed, zone, frequency), what to do."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..vocabulary import State
from .assessment import Peak, Recommendation
from .conditions import SpeedPosition
from .lockin import LockIn
from .recommend import zone_label


@dataclass(frozen=True)
class Situation:
    """Everything a message may mention (NaN / None when unknown)."""

    state: State
    position: SpeedPosition
    vibration: Peak | None
    zone_component: Peak | None
    lockin: LockIn
    faults: tuple[str, ...]
    stale: tuple[str, ...]
    recommendation: Recommendation
    flutter_amplitude_m: float
    min_dwell_s: float
    map_max_rpm: float
    #: Probes saturated by the vibration (amplitude beyond their range), and that range (m).
    beyond_range: tuple[str, ...] = ()
    probe_range_m: float = math.nan


def _um(x_m: float) -> str:
    return f"{x_m * 1e6:.1f} µm" if math.isfinite(x_m) else "unknown amplitude"


def _rpm(x: float) -> str:
    if not math.isfinite(x):
        return "unknown speed"
    text = f"{x:.0f}"
    return "0 rpm" if text == "-0" else f"{text} rpm"  # -0.0 (or -0.3) is at rest, not "-0"


def action(rec: Recommendation) -> str:
    """What to do about the speed, from the recommendation."""
    if rec.stop_recommended:
        return "stop the saw: no stable speed lies within the operating limits"
    if not math.isfinite(rec.recommended_rpm):
        return "check the speed signal"
    through = f" ({rec.crossing})" if rec.crossing else ""
    if rec.direction < 0:
        return f"lower the speed to {rec.recommended_rpm:.0f} rpm{through}"
    if rec.direction > 0:
        return f"raise the speed to {rec.recommended_rpm:.0f} rpm{through}"
    return "keep this speed"


def _list(items: tuple[str, ...]) -> str:
    if not items:
        return "unknown"
    more = f" (and {len(items) - 1} more)" if len(items) > 1 else ""
    return items[0] + more


def _approach_text(s: Situation) -> str:
    p = s.position
    if p.speed_rpm > s.map_max_rpm:
        return (
            f"BEYOND THE MAP: {_rpm(p.speed_rpm)} is above the flutter map's range "
            f"({s.map_max_rpm:.0f} rpm), stability is unknown: {action(s.recommendation)}."
        )
    if p.in_zone and p.zone is not None:
        return (
            f"INSIDE {p.zone.kind} zone {zone_label(p.zone)} at {_rpm(p.speed_rpm)}, no "
            f"growing flutter measured yet: {action(s.recommendation)}."
        )
    if p.heading:
        rec = s.recommendation
        todo = action(rec)
        if rec.direction == 0 and math.isfinite(rec.window_end_rpm):
            todo = (
                f"keep the speed inside the stable window {rec.window_start_rpm:.0f}-"
                f"{rec.window_end_rpm:.0f} rpm"
            )
        return f"APPROACHING: {p.heading}: {todo}."
    if p.zone is not None and p.distance_to_zone_rpm <= p.distance_to_critical_rpm:
        side = "below" if p.speed_rpm < p.zone.start_rpm else "above"
        return (
            f"APPROACHING {p.zone.kind} zone {zone_label(p.zone)}: {_rpm(p.speed_rpm)} is "
            f"{p.distance_to_zone_rpm:.0f} rpm {side} it: {action(s.recommendation)}."
        )
    if p.critical is not None:
        return (
            f"APPROACHING critical speed {p.critical.rpm:.0f} rpm (n={p.critical.n}, "
            f"s={p.critical.s}): {_rpm(p.speed_rpm)} is {p.distance_to_critical_rpm:.0f} rpm "
            f"from it: {action(s.recommendation)}."
        )
    return f"APPROACHING an unstable speed at {_rpm(p.speed_rpm)}: {action(s.recommendation)}."


def _beyond_text(s: Situation) -> str:
    """``"amplitude beyond the probe's range (...)"`` when probes saturate with the flutter."""
    if not s.beyond_range:
        return ""
    which = ", ".join(s.beyond_range)
    probes = "probe" if len(s.beyond_range) == 1 else "probes"
    return (
        f"amplitude beyond the probe's range ({probes} {which} saturated at "
        f"{_um(s.probe_range_m)}: the vibration is larger than that)"
    )


def compose(s: Situation) -> str:
    """The operator message for situation ``s``."""
    st = s.state
    text = _compose(s)
    beyond = _beyond_text(s)
    if beyond and st in (State.FLUTTER, State.LOCKED_IN):
        head, sep, rest = text.partition(": ")
        return f"{head}: {beyond}; {rest}" if sep else f"{text} {beyond}."
    return text


def _compose(s: Situation) -> str:
    p = s.position
    st = s.state
    if st in (State.SENSOR_FAULT, State.STALE) and not (
        s.faults if st is State.SENSOR_FAULT else s.stale
    ):
        what = "SENSOR FAULT" if st is State.SENSOR_FAULT else "NO DATA"
        return (
            f"{what} until recently: the data looks good again; it is being confirmed for "
            f"{s.min_dwell_s:g} s before the flutter status is trusted."
        )
    if st is State.SENSOR_FAULT:
        return (
            f"SENSOR FAULT: {_list(s.faults)}. Flutter monitoring is unreliable: check that "
            "sensor, its cable and its settings."
        )
    if st is State.STALE:
        return (
            f"NO DATA: {_list(s.stale)}. The monitor is blind: check the sensors and their "
            "connection; do not rely on this saw's flutter status."
        )
    if st is State.LOCKED_IN:
        zone = f" (frequency of zone {zone_label(s.lockin.zone)})" if s.lockin.zone else ""
        return (
            f"LOCKED-IN FLUTTER at {s.lockin.freq_hz:.1f} Hz{zone} at {_rpm(p.speed_rpm)}: "
            f"the vibration stays on the zone's frequency "
            + (
                f"although the speed left the zone, changing by {s.lockin.speed_change_rpm:.0f} rpm"
                if s.lockin.how == "left"
                else (
                    f"and the speed is held in the zone (within "
                    f"{s.lockin.speed_change_rpm:.0f} rpm for {s.lockin.held_s:.1f} s): the "
                    "drive does not get the saw out"
                )
            )
            + f". Stop feeding, then {action(s.recommendation)}; stop the saw if it persists."
        )
    if st is State.FLUTTER:
        c, v = s.zone_component, s.vibration
        if c is not None and p.zone is not None and math.isfinite(c.growth_rate_1_s):
            if p.in_zone:
                where = f" in zone {zone_label(p.zone)}"
            else:
                side = "below" if p.speed_rpm < p.zone.start_rpm else "above"
                where = f", {p.distance_to_zone_rpm:.0f} rpm {side} zone {zone_label(p.zone)}"
            rate = c.growth_rate_1_s
            trend = f"growing at {rate:.2f} 1/s" if rate >= 0 else f"decaying at {-rate:.2f} 1/s"
            return (
                f"FLUTTER at {_rpm(p.speed_rpm)}{where}: {c.freq_hz:.1f} Hz component "
                f"{trend} ({_um(c.amplitude_m)}): {action(s.recommendation)} now."
            )
        if v is not None:
            return (
                f"FLUTTER: {v.freq_hz:.1f} Hz vibration of {_um(v.amplitude_m)} at "
                f"{_rpm(p.speed_rpm)} (alarm level {_um(s.flutter_amplitude_m)}): "
                f"{action(s.recommendation)}, reduce the feed; stop if it grows."
            )
        return (
            f"FLUTTER alarm held at {_rpm(p.speed_rpm)} while it clears: "
            f"{action(s.recommendation)}."
        )
    if st is State.RESONANCE:
        crit = (
            f"critical speed {p.critical.rpm:.0f} rpm (n={p.critical.n}, s={p.critical.s})"
            if p.critical is not None
            else "a critical speed"
        )
        v = s.vibration
        what = f"{_um(v.amplitude_m)} at {v.freq_hz:.1f} Hz" if v is not None else "large vibration"
        return f"RESONANCE near {crit} at {_rpm(p.speed_rpm)}: {what}: {action(s.recommendation)}."
    if st is State.APPROACHING:
        return _approach_text(s)
    where = (
        f"{p.distance_to_zone_rpm:.0f} rpm from the nearest zone {zone_label(p.zone)}"
        if p.zone is not None
        else "no instability zone in the map"
    )
    return f"OK at {_rpm(p.speed_rpm)}: {where}."
