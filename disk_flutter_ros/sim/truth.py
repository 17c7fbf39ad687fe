"""Ground truth: the alarm state a correct monitor should show, as a function of time.

The state at each instant follows from the achieved speed and the disk's flutter map,
plus what the scenario scripts (probe faults) and what the simulation observed (drive
lock-in), in this priority:

- SENSOR_FAULT while a scripted probe fault is active;
- LOCKED_IN while the drive is held in a zone by the flutter (weak drive);
- FLUTTER inside a predicted instability zone (the map's prediction: the measured
  amplitude starts to grow there at the zone's rate);
- RESONANCE within ``critical_margin_rpm`` of a critical speed;
- APPROACHING within ``approach_margin_rpm`` of a zone;
- OK otherwise.

Events are the transitions: plain dicts ``{t_s, expected_state, speed_rpm, note}``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from ..solver.flutter_map import FlutterMap
from ..vocabulary import State
from .config import ProbeFault

FloatArray = npt.NDArray[np.float64]

_PRIORITY = (
    State.OK,
    State.APPROACHING,
    State.RESONANCE,
    State.FLUTTER,
    State.LOCKED_IN,
    State.SENSOR_FAULT,
)


def _intervals_mask(t: FloatArray, intervals: Sequence[tuple[float, float]]) -> FloatArray:
    mask = np.zeros(t.shape, dtype=bool)
    for lo, hi in intervals:
        mask |= (t >= lo) & (t < hi)
    return mask


def expected_timeline(
    t_s: npt.ArrayLike,
    speed_rpm: npt.ArrayLike,
    flutter_map: FlutterMap,
    approach_margin_rpm: float,
    critical_margin_rpm: float,
    locked_s: Sequence[tuple[float, float]] = (),
    faults: Sequence[ProbeFault] = (),
    speed_note: str = "",
) -> list[dict[str, Any]]:
    """Transitions of the expected state along a sampled speed trajectory.

    Parameters
    ----------
    t_s, speed_rpm : array_like
        Times (s, increasing) and the achieved speed there (rpm), finely sampled.
    flutter_map : FlutterMap
    approach_margin_rpm, critical_margin_rpm : float
        Distances (rpm) that count as approaching a zone / at a critical speed.
    locked_s : sequence of (start, end)
        Intervals (s) in which the drive is locked in.
    faults : sequence of ProbeFault
    speed_note : str
        Appended to every note (e.g. how the speed was obtained).

    Returns
    -------
    list of dict
        ``{t_s, expected_state, speed_rpm, note}``, the first at ``t_s[0]``.
    """
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(speed_rpm, dtype=float)
    zones = flutter_map.zones
    level = np.zeros(t.shape, dtype=np.int64)
    zone_idx = np.full(t.shape, -1)
    dist = np.full(t.shape, np.inf)
    near_zone = np.full(t.shape, -1)
    for i, z in enumerate(zones):
        inside = (v >= z.start_rpm) & (v <= z.end_rpm)
        zone_idx = np.where(inside & (zone_idx < 0), i, zone_idx)
        d = np.maximum(np.maximum(z.start_rpm - v, v - z.end_rpm), 0.0)
        near_zone = np.where(d < dist, i, near_zone)
        dist = np.minimum(dist, d)
    crit = np.array([c.rpm for c in flutter_map.critical_speeds])
    if crit.size:
        cd = np.abs(v[:, None] - crit[None, :])
        crit_idx = np.argmin(cd, axis=1)
        crit_dist = cd[np.arange(v.size), crit_idx]
    else:
        crit_idx = np.zeros(v.shape, dtype=np.int64)
        crit_dist = np.full(v.shape, np.inf)
    level[dist <= approach_margin_rpm] = 1
    level[crit_dist <= critical_margin_rpm] = 2
    level[zone_idx >= 0] = 3
    level[_intervals_mask(t, locked_s)] = 4
    fault_at = np.full(t.shape, -1)
    for i, f in enumerate(faults):
        on = (t >= f.start_s) & (t < f.end_s) & (fault_at < 0)
        fault_at[on] = i
    level[fault_at >= 0] = 5

    def note(j: int) -> str:
        state = _PRIORITY[level[j]]
        if state is State.SENSOR_FAULT:
            f = faults[int(fault_at[j])]
            text = f"probe {f.probe_id}: scripted {f.kind} fault for {f.duration_s:g} s"
        elif state is State.LOCKED_IN:
            text = "the drive is held in the zone by the flutter (lock-in)"
        elif state is State.FLUTTER:
            z = zones[int(zone_idx[j])]
            text = (
                f"in predicted {z.kind} zone {z.start_rpm:.1f}-{z.end_rpm:.1f} rpm "
                f"({'/'.join(z.modes)}, {z.frequency_hz:.2f} Hz, growth up to "
                f"{z.max_growth_rate_1_s:.3g} 1/s)"
            )
        elif state is State.RESONANCE:
            c = flutter_map.critical_speeds[int(crit_idx[j])]
            text = (
                f"within {critical_margin_rpm:g} rpm of critical speed ({c.n},{c.s}) "
                f"{c.rpm:.1f} rpm"
            )
        elif state is State.APPROACHING:
            z = zones[int(near_zone[j])]
            text = (
                f"within {approach_margin_rpm:g} rpm of zone {z.start_rpm:.1f}-{z.end_rpm:.1f} rpm"
            )
        else:
            text = "stable: clear of zones and critical speeds"
        return text + speed_note

    events: list[dict[str, Any]] = []
    if t.size == 0:
        return events
    key = level * 1000 + np.where(level == 3, zone_idx, 0) + np.where(level == 5, fault_at, 0)
    change = np.flatnonzero(np.diff(key)) + 1
    for j in np.concatenate([[0], change]).astype(int).tolist():
        events.append(
            {
                "t_s": float(t[j]),
                "expected_state": _PRIORITY[level[j]].value,
                "speed_rpm": float(v[j]),
                "note": note(j),
            }
        )
    return events
