"""The fleet report: ``index.html`` (tables per saw and shift, the trend figure),
``fleet.json`` (everything, machine-readable) and ``fleet.csv`` (one row per bag, for a
spreadsheet). Everything shown in the page is escaped."""

from __future__ import annotations

import csv
import html
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..vocabulary import State

#: The per-bag keys of the ``--json`` contract (plus the extras after them).
BAG_KEYS = ("path", "saw", "shift", "message_counts", "worst_state", "zones_entered", "errors")
BAG_EXTRAS = (
    "start_ns",
    "duration_s",
    "time_in_state_s",
    "lockins",
    "alarms",
    "worst_amplitude_m",
)
CSV_COLUMNS = [
    "saw",
    "shift",
    "path",
    "start_utc",
    "duration_s",
    "worst_state",
    *(f"time_{s.value}_s" for s in State),
    "zones_entered",
    "time_in_zones_s",
    "lockins",
    "alarms",
    "worst_amplitude_m",
    "messages_present",
    "messages_analysed",
    "damaged",
    "errors",
    "frequency_ratio",
]


#: Extras of a bag calibrated (``--calibrate-fit``), only in its entry then.
BAG_CALIBRATION = ("calibrate_fit", "calibration")


def bag_entry(r: dict[str, Any]) -> dict[str, Any]:
    """A bag's entry in the fleet JSON: the contract keys, then the extras (and the
    calibration, if the bag was calibrated)."""
    entry = {k: r.get(k) for k in (*BAG_KEYS, *BAG_EXTRAS)}
    entry.update({k: r[k] for k in BAG_CALIBRATION if k in r})
    return entry


def calibrated_names(results: Sequence[dict[str, Any]]) -> list[str]:
    """The parameters calibrated in any of the results (in the order asked), else []."""
    names: list[str] = []
    for r in results:
        for n in r.get("calibrate_fit") or []:
            if n not in names:
                names.append(n)
    return names


def calibration_columns(names: Sequence[str]) -> list[str]:
    """The CSV columns a calibrated run adds after ``CSV_COLUMNS``."""
    cols = [c for n in names for c in (f"calibrated_{n}", f"calibrated_{n}_std")]
    return [*cols, "calibration_peaks_used", "calibration_residual_hz_rms", "calibration_note"]


def fleet_document(
    scheduler: str, workers: int, results: Sequence[dict[str, Any]], saws: dict[str, Any]
) -> dict[str, Any]:
    """``{"scheduler", "workers", "bags": [...], "saws": {...}}`` (the ``--json`` output)."""
    return {
        "scheduler": scheduler,
        "workers": workers,
        "bags": [bag_entry(r) for r in results],
        "saws": saws,
    }


def _utc(ns: Any) -> str:
    if not isinstance(ns, int) or ns < 0:
        return ""
    return time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(ns / 1e9))


def _ratio_of(path: str, saws: dict[str, Any]) -> float | None:
    for trend in saws.values():
        for p in trend["points"]:
            if p["path"] == path:
                return float(p["frequency_ratio"])
    return None


def _calibration_cells(r: dict[str, Any], names: Sequence[str]) -> dict[str, Any]:
    got = r.get("calibration")
    cal: dict[str, Any] = got if isinstance(got, dict) else {}
    est = cal.get("estimates") or {}
    row: dict[str, Any] = {}
    for n in names:
        row[f"calibrated_{n}"] = est[n]["value"] if n in est else None
        row[f"calibrated_{n}_std"] = est[n]["std"] if n in est else None
    row["calibration_peaks_used"] = cal.get("peaks_used") if cal else None
    row["calibration_residual_hz_rms"] = cal.get("residual_hz_rms")
    if not cal:
        note = "not calibrated"
    elif cal.get("refused"):
        note = f"refused: {cal['refused']}"
    else:
        note = " | ".join(cal.get("warnings") or [])
    row["calibration_note"] = note
    return row


def csv_rows(results: Sequence[dict[str, Any]], saws: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    names = calibrated_names(results)
    for r in results:
        counts = r.get("message_counts") or {}
        zones = r.get("zones_entered") or []
        times = r.get("time_in_state_s") or {}
        row: dict[str, Any] = {
            "saw": r["saw"],
            "shift": r["shift"],
            "path": r["path"],
            "start_utc": _utc(r.get("start_ns")),
            "duration_s": r.get("duration_s"),
            "worst_state": r.get("worst_state") or "",
            "zones_entered": len(zones),
            "time_in_zones_s": sum(z["time_s"] for z in zones),
            "lockins": len(r.get("lockins") or []),
            "alarms": len(r.get("alarms") or []),
            "worst_amplitude_m": r.get("worst_amplitude_m"),
            "messages_present": sum(c["present"] for c in counts.values()),
            "messages_analysed": sum(c["analysed"] for c in counts.values()),
            "damaged": "yes" if r.get("errors") else "no",
            "errors": " | ".join(r.get("errors") or []),
            "frequency_ratio": _ratio_of(r["path"], saws),
        }
        for s in State:
            row[f"time_{s.value}_s"] = times.get(s.value, 0.0)
        if names:
            row.update(_calibration_cells(r, names))
        rows.append(row)
    return rows


def write_fleet_report(
    out_dir: str | Path,
    scheduler: str,
    workers: int,
    results: Sequence[dict[str, Any]],
    saws: dict[str, Any],
) -> Path:
    """Write ``index.html``, ``fleet.json``, ``fleet.csv`` (and ``trend.png`` with
    matplotlib; for calibrated results also ``calibration_<NAME>.png`` per parameter and
    the CSV's ``calibration_columns``) into ``out_dir``; returns the HTML path."""
    from ..plots import INSTALL_HINT, matplotlib_available
    from ..plots.fleet import plot_trend

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = fleet_document(scheduler, workers, results, saws)
    doc["bags"] = [dict(r) for r in results]  # the file keeps everything (modes too)
    (out / "fleet.json").write_text(json.dumps(doc, indent=1) + "\n")
    rows = csv_rows(results, saws)
    names = calibrated_names(results)
    columns = CSV_COLUMNS + (calibration_columns(names) if names else [])
    with open(out / "fleet.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=columns)
        w.writeheader()
        w.writerows(rows)
    e = html.escape
    drawn = matplotlib_available() and any(t["points"] for t in saws.values())
    if drawn:
        plot_trend(saws, out / "trend.png")
    figure = (
        '<figure><img src="trend.png" alt="Measured / predicted mode frequency per saw">'
        "<figcaption>Measured / predicted mode frequency at the reference speed, bag by bag"
        "</figcaption></figure>"
        if drawn
        else f"<p>Trend figure left out ({e(INSTALL_HINT)} draws it).</p>"
    )
    trend_rows = []
    for saw, t in saws.items():
        change = t["frequency_change"]
        trend_rows.append(
            "<tr>"
            + "".join(
                f"<td>{e(str(x))}</td>"
                for x in (
                    saw,
                    "" if t["reference_rpm"] is None else f"{t['reference_rpm']:.0f}",
                    ", ".join(t["lines"]),
                    " → ".join(f"{p['frequency_ratio']:.4f}" for p in t["points"]),
                    "" if change is None else f"{100 * change:+.2f} %",
                    ""
                    if t["stiffness_change"] is None
                    else f"{100 * t['stiffness_change']:+.2f} %",
                    "DRIFTING: send to the saw filer"
                    if t["drifting"]
                    else ("no trend" if change is None else "steady"),
                )
            )
            + "</tr>"
        )
    head = "".join(f"<th>{e(c)}</th>" for c in CSV_COLUMNS if c != "path")
    body = []
    for row in rows:
        cells = []
        for c in CSV_COLUMNS:
            if c == "path":
                continue
            v = row[c]
            text = f"{v:.3g}" if isinstance(v, float) else ("" if v is None else str(v))
            cells.append(f"<td>{e(text)}</td>")
        body.append(f'<tr title="{e(row["path"])}">{"".join(cells)}</tr>')
    calibration = _calibration_section(saws, names, out, matplotlib_available()) if names else ""
    damaged = [r for r in results if r.get("errors")]
    errors = "".join(f"<li>{e(x)}</li>" for r in damaged for x in r["errors"]) or "<li>none</li>"
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>Fleet flutter report</title>
<style>
body {{ font-family: sans-serif; margin: 2em; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.8em; }}
td, th {{ border: 1px solid #ccc; padding: 2px 6px; text-align: left; }}
img {{ max-width: 100%; }}
</style></head><body>
<h1>Fleet flutter report</h1>
<p>{len(results)} bags, {len(saws)} saws, {len(damaged)} with errors; scheduler
{e(scheduler)}, {workers} workers. Machine-readable: fleet.json, fleet.csv.</p>
<h2>Stiffness trend per saw</h2>{figure}
<table><tr><th>saw</th><th>reference rpm</th><th>lines</th><th>measured/predicted by bag</th>
<th>frequency change</th><th>stiffness change</th><th>verdict</th></tr>{"".join(trend_rows)}
</table>{calibration}
<h2>Per saw and shift</h2><table><tr>{head}</tr>{"".join(body)}</table>
<h2>Damaged files and errors</h2><ul>{errors}</ul>
</body></html>
"""
    path = out / "index.html"
    path.write_text(page)
    return path


def _shown(name: str, v: float | None, digits: int = 4) -> str:
    """A calibrated value in the report's unit."""
    if v is None:
        return ""
    from ..plots.fleet import CALIBRATION_AXES

    factor = CALIBRATION_AXES.get(name, (name, 1.0))[1]
    return f"{v * factor:.{digits}g}"


def _calibration_section(saws: dict[str, Any], names: Sequence[str], out: Path, draw: bool) -> str:
    """The HTML of the calibrated parameters' trends (figures ``calibration_<NAME>.png``)."""
    from ..plots.fleet import CALIBRATION_AXES, plot_calibration_trend

    e = html.escape
    parts = [
        "<h2>Calibrated parameters per saw</h2><p>Each bag's parameters fitted to its own "
        "steady peaks (as <code>disk-flutter calibrate</code>); a saw is DRIFTING when an "
        "estimate moved from its first calibrated bag to its last by more than 3 combined "
        "std and by more than the physical threshold.</p>"
    ]
    for name in names:
        label = CALIBRATION_AXES.get(name, (name, 1.0))[0]
        have = any(
            p["value"] is not None
            for t in saws.values()
            for p in t.get("calibration", {}).get("parameters", {}).get(name, {}).get("points", [])
        )
        if draw and have:
            plot_calibration_trend(saws, name, out / f"calibration_{name}.png")
            parts.append(
                f'<figure><img src="calibration_{e(name)}.png" alt="{e(name)} per saw">'
                f"<figcaption>{e(label)}: estimate ± 2 std per bag, per saw</figcaption>"
                "</figure>"
            )
        rows = []
        for saw, t in saws.items():
            trend = t.get("calibration", {}).get("parameters", {}).get(name)
            if trend is None:
                continue
            by_bag = " → ".join(
                f"{_shown(name, p['value'])} ± {_shown(name, p['std'], 2)}"
                if p["value"] is not None
                else "–"
                for p in trend["points"]
            )
            notes = "; ".join(f"{p['shift']}: {p['note']}" for p in trend["points"] if p["note"])
            sig = trend["change_sigmas"]
            cells = (
                saw,
                by_bag,
                ""
                if trend["change"] is None
                else _shown(name, trend["change"], 3)
                + (
                    ""
                    if trend["change_relative"] is None
                    else f" ({100 * trend['change_relative']:+.1f} %)"
                ),
                "" if sig is None else f"{sig:.1f}",
                trend["threshold_rule"],
                trend["verdict"],
                notes,
            )
            rows.append("<tr>" + "".join(f"<td>{e(str(x))}</td>" for x in cells) + "</tr>")
        parts.append(
            f"<h3>{e(name)} ({e(label)})</h3><table><tr><th>saw</th><th>by bag (± std)</th>"
            "<th>change</th><th>change / combined std</th><th>threshold</th><th>verdict</th>"
            f"<th>notes</th></tr>{''.join(rows)}</table>"
        )
    return "".join(parts)
