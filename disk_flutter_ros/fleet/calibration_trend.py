"""Per-saw trend of the calibrated parameters (``fleet --calibrate-fit``), shift to shift.

Each bag's task fitted the parameters to the bag's own peaks (``task.calibrate_bag``: the
same fit as ``disk-flutter calibrate``). For each saw and parameter the estimates are put in
time order; a saw whose estimate moved from its first estimated bag to its last by more
than ``SIGMAS`` combined standard deviations (sqrt(std_first^2 + std_last^2): two
independent fits) AND by more than the parameter's physical threshold (``THRESHOLDS``) is
flagged ``drifting``, with the words a saw filer reads. Both conditions: a change the fits
resolve can still be too small to matter (long bags give tiny stds), and a large change
within the scatter is not a measurement.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

#: A change must exceed this many combined standard deviations.
SIGMAS = 3.0

#: The physical threshold of each parameter: (kind, size). "absolute" in the parameter's
#: SI unit; "relative": a fraction of the first estimate.
#:
#: - ``rim_temperature_rise_k``, 0.5 K: on the default 560 mm x 1.7 mm saw the first
#:   flutter zone's edges move by about -54 and -50 rpm per K of rim temperature
#:   (``disk-flutter sensitivity``), so 0.5 K moves the zone by about 25-27 rpm, 1.1 % of its
#:   2407 rpm: as much as the monitor's line matching tolerates (2 %) within a factor of two,
#:   and a map that far off starts to mislabel the saw's lines.
#: - ``youngs_modulus_pa``, 3 %: steel's modulus does not change in service, so a change of
#:   the fitted E is a change of the saw's stiffness of another origin (lost tension, a
#:   crack, a body running hot): 3 % of stiffness is 1.5 % in frequency and moves the first
#:   zone's edges by about 35 rpm, half its width. Not less: short bags scatter. On the
#:   fleet demo's six steady 8 s bags (2 probes at 10 kHz, true E 200 GPa) the estimates are
#:   197.9-201.5 GPa (std 0.5-1.2 GPa; before calibration kept only persistent peaks:
#:   197.8-201.6 GPa with std 0.3-0.4 %, and a steady saw moved -1.9 % at 3.6 combined
#:   std, which 1 % flagged): the difference of two such bags has about 1 % sd, and 3 % is 3
#:   sd of it. Bags of a minute scatter 0.1 % (README, fleet section).
#: - ``thickness_m``, 1.5 %: the frequencies go as sqrt(E) h, so 1.5 % of gauge is the
#:   frequency change of 3 % in E (25 µm on a 1.7 mm saw).
#: - ``tensioning_eigenstrain``, 10 %: a tenth of the rolled-in stretch (3e-5 of a 3e-4
#:   band): a saw filer re-tensions a saw that has lost that much of its tension.
THRESHOLDS: dict[str, tuple[str, float]] = {
    "rim_temperature_rise_k": ("absolute", 0.5),
    "youngs_modulus_pa": ("relative", 0.03),
    "thickness_m": ("relative", 0.015),
    "tensioning_eigenstrain": ("relative", 0.10),
}
#: Units of the parameters (the SI unit of their values).
UNITS = {
    "rim_temperature_rise_k": "K",
    "youngs_modulus_pa": "Pa",
    "thickness_m": "m",
    "tensioning_eigenstrain": "strain",
}


def _point(r: dict[str, Any], name: str) -> dict[str, Any]:
    cal = r.get("calibration")
    point: dict[str, Any] = {
        "path": r["path"],
        "shift": r["shift"],
        "start_ns": r.get("start_ns", -1),
        "value": None,
        "std": None,
        "peaks_used": 0,
        "residual_hz_rms": None,
        "note": "",
    }
    if not isinstance(cal, dict):
        point["note"] = "not calibrated: " + "; ".join(r.get("errors") or ["no result"])
        return point
    est = (cal.get("estimates") or {}).get(name)
    point["peaks_used"] = cal.get("peaks_used", 0)
    point["residual_hz_rms"] = cal.get("residual_hz_rms")
    if cal.get("refused"):
        point["note"] = f"refused: {cal['refused']}"
    elif est is None:
        point["note"] = "not fitted"
    else:
        point["value"] = float(est["value"])
        point["std"] = float(est["std"])
        point["nominal"] = float(est["nominal"])
        point["note"] = "; ".join(cal.get("warnings") or [])
    return point


def threshold(name: str, first: float) -> float:
    """The physical threshold of ``name`` (SI) for a saw whose first estimate is ``first``."""
    kind, size = THRESHOLDS[name]
    return size if kind == "absolute" else size * abs(first)


def _words(name: str, first: dict[str, Any], last: dict[str, Any]) -> str:
    """What a drift means, for the saw filer."""
    v0, v1 = first["value"], last["value"]
    when = f"from shift {first['shift']} to shift {last['shift']}"
    rel = 100.0 * (v1 / v0 - 1.0) if v0 else math.nan
    if name == "rim_temperature_rise_k":
        if v1 > v0:
            return (
                f"the rim runs {v1 - v0:.1f} K hotter {when} ({v0:.1f} -> {v1:.1f} K above the "
                "eye): check the feed, the guides' cooling and the saw's tension (saw filer)"
            )
        return (
            f"the rim runs {v0 - v1:.1f} K cooler {when} ({v0:.1f} -> {v1:.1f} K): "
            "lighter cutting or a re-tensioned saw; check the saw's record"
        )
    if name == "tensioning_eigenstrain":
        if v1 < v0:
            return (
                f"the saw lost {-rel:.0f} % of its rolled tension {when} ({v0:.3g} -> "
                f"{v1:.3g}): re-tension it (saw filer)"
            )
        return f"more tension than before {when} (+{rel:.0f} %): re-tensioned? check the record"
    what = "Young's modulus" if name == "youngs_modulus_pa" else "gauge"
    shown = (
        f"{v0 / 1e9:.1f} -> {v1 / 1e9:.1f} GPa"
        if name == "youngs_modulus_pa"
        else f"{v0 * 1e3:.3f} -> {v1 * 1e3:.3f} mm"
    )
    stiffness = rel if name == "youngs_modulus_pa" else 100.0 * ((v1 / v0) ** 2 - 1.0)
    if v1 < v0:
        return (
            f"the saw is {-stiffness:.1f} % less stiff {when} (fitted {what} {shown}): it has "
            "lost tension, runs hot in its body or is cracked: send it to the saw filer"
        )
    return (
        f"the saw is {stiffness:.1f} % stiffer {when} (fitted {what} {shown}): re-tensioned "
        "or another saw? check the saw's record"
    )


def parameter_trend(name: str, rs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The trend of one parameter over a saw's bags (in the order given: time order)."""
    points = [_point(r, name) for r in rs]
    for p in points:
        if p["start_ns"] < 0:
            p["note"] = "; ".join(x for x in ("time unknown: not in the trend", p["note"]) if x)
    # a bag of unknown time (no readable stamp) cannot be put in order: not in the trend
    est = [p for p in points if p["value"] is not None and p["start_ns"] >= 0]
    out: dict[str, Any] = {
        "unit": UNITS[name],
        "nominal": est[0]["nominal"] if est else None,
        "points": points,
        "first": None,
        "last": None,
        "change": None,
        "change_relative": None,
        "change_std": None,
        "change_sigmas": None,
        "threshold": None,
        "threshold_rule": _rule(name),
        "drifting": False,
        "verdict": f"no trend: {len(est)} of {len(points)} bags calibrated (and of known time)",
    }
    if len(est) < 2:
        return out
    first, last = est[0], est[-1]
    change = last["value"] - first["value"]
    change_std = math.hypot(first["std"], last["std"])
    sigmas = abs(change) / change_std if change_std > 0 else math.inf
    limit = threshold(name, first["value"])
    drifting = sigmas > SIGMAS and abs(change) > limit
    if drifting:
        verdict = "DRIFTING: " + _words(name, first, last)
    elif sigmas > SIGMAS:
        verdict = f"steady: the change is measured ({sigmas:.1f} std) but under {_rule(name)}"
    else:
        verdict = f"steady: the change is within the fits' scatter ({sigmas:.1f} std)"
    out.update(
        {
            "first": first["value"],
            "last": last["value"],
            "change": change,
            "change_relative": change / first["value"] if first["value"] else None,
            "change_std": change_std,
            "change_sigmas": sigmas if math.isfinite(sigmas) else None,
            "threshold": limit,
            "drifting": drifting,
            "verdict": verdict,
        }
    )
    return out


def _rule(name: str) -> str:
    kind, size = THRESHOLDS[name]
    if kind == "absolute":
        return f"{size:g} {UNITS[name]}"
    return f"{100 * size:g} % of the first estimate"


def calibration_trends(
    results: Sequence[dict[str, Any]], fit: Sequence[str]
) -> dict[str, dict[str, Any]]:
    """``{saw: {"fit", "parameters": {NAME: trend}, "drifting", "advice"}}`` of the per-bag
    results (``task.analyse_bag`` with ``calibrate_fit``); bags in time order (those of
    unknown time, e.g. damaged before their first stamp, last and out of the trend)."""
    by_saw: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        by_saw.setdefault(r["saw"], []).append(r)
    out: dict[str, dict[str, Any]] = {}
    for saw, rs in sorted(by_saw.items()):
        # time order; bags of unknown time (start_ns -1) after the others
        rs = sorted(rs, key=lambda r: (r.get("start_ns", -1) < 0, r.get("start_ns", -1), r["path"]))
        params = {name: parameter_trend(name, rs) for name in fit}
        advice = [t["verdict"] for t in params.values() if t["drifting"]]
        out[saw] = {
            "fit": list(fit),
            "parameters": params,
            "drifting": bool(advice),
            "advice": advice,
        }
    return out


def add_calibration_trends(
    saws: dict[str, dict[str, Any]], results: Sequence[dict[str, Any]], fit: Sequence[str]
) -> dict[str, dict[str, Any]]:
    """``saws`` (``trend.saw_trends``) with ``saws[SAW]["calibration"]`` added; returns it."""
    for saw, t in calibration_trends(results, fit).items():
        if saw in saws:
            saws[saw]["calibration"] = t
    return saws
