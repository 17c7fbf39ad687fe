"""Per-saw trend of the measured mode frequencies at a reference speed, shift to shift.

A saw that lost its tension (or runs hot at the rim) is softer: its mode frequencies at a
given speed fall relative to the map's (the stiffness goes as the frequency squared). For
each saw the bags' measured/predicted frequency ratios at the reference speed (the median
over the lines measured in every bag) are put in time order; a saw whose ratio moved by at
least ``drift_fraction`` from its first bag to its last is flagged ``drifting``.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from typing import Any

from ..errors import ConfigError
from .task import SPEED_BIN_RPM

#: Default threshold of a drifting saw: 1 % in frequency (about 2 % in stiffness).
DRIFT_FRACTION = 0.01


def _bins(result: dict[str, Any]) -> dict[float, dict[str, Any]]:
    return {m["speed_rpm"]: m for m in result.get("modes") or [] if m["lines"]}


def reference_speed(results: Sequence[dict[str, Any]]) -> float | None:
    """The speed bin (rpm) measured in the most bags (then: with the most rows)."""
    score: dict[float, tuple[int, int]] = {}
    for r in results:
        for rpm, m in _bins(r).items():
            n, rows = score.get(rpm, (0, 0))
            score[rpm] = (n + 1, rows + m["rows"])
    return max(score, key=lambda k: score[k]) if score else None


def saw_trends(
    results: Sequence[dict[str, Any]],
    reference_rpm: float | None = None,
    drift_fraction: float = DRIFT_FRACTION,
) -> dict[str, dict[str, Any]]:
    """``{saw: trend}`` of the per-bag results (``task.analyse_bag``).

    A trend: ``reference_rpm`` (the given one, else the saw's own most measured speed
    bin), ``lines`` (the labels compared), ``points`` (per bag in time order: path, shift,
    ``frequency_ratio`` = median measured/predicted, ``measured_hz`` per line; bags without
    a measurement there are left out), ``frequency_change`` (last/first - 1),
    ``stiffness_change`` ((last/first)^2 - 1), ``drifting`` and ``bags`` (all the saw's).
    """
    if not (math.isfinite(drift_fraction) and drift_fraction > 0):
        raise ConfigError("drift_fraction", drift_fraction, "must be a number > 0")
    by_saw: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        by_saw.setdefault(r["saw"], []).append(r)
    out: dict[str, dict[str, Any]] = {}
    for saw, rs in sorted(by_saw.items()):
        rs = sorted(rs, key=lambda r: (r.get("start_ns", -1), r["path"]))
        ref = reference_rpm if reference_rpm is not None else reference_speed(rs)
        at_ref = []
        for r in rs:
            bins = _bins(r)
            if ref is not None and bins:
                nearest = min(bins, key=lambda k: abs(k - ref))
                if abs(nearest - ref) <= 0.5 * SPEED_BIN_RPM:
                    at_ref.append((r, bins[nearest]["lines"]))
        common = set.intersection(*(set(lines) for _r, lines in at_ref)) if at_ref else set()
        points = []
        for r, lines in at_ref:
            use = sorted(common) or sorted(lines)
            ratios = [lines[k]["measured_hz"] / lines[k]["predicted_hz"] for k in use]
            points.append(
                {
                    "path": r["path"],
                    "shift": r["shift"],
                    "start_ns": r.get("start_ns", -1),
                    "frequency_ratio": statistics.median(ratios),
                    "measured_hz": {k: lines[k]["measured_hz"] for k in use},
                }
            )
        change = None
        if len(points) >= 2:
            change = points[-1]["frequency_ratio"] / points[0]["frequency_ratio"] - 1.0
        out[saw] = {
            "reference_rpm": ref,
            "lines": sorted(common),
            "points": points,
            "frequency_change": change,
            "stiffness_change": None if change is None else (1.0 + change) ** 2 - 1.0,
            "drifting": change is not None and abs(change) >= drift_fraction,
            "bags": [r["path"] for r in rs],
        }
    return out
