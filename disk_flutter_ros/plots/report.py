"""The replay report folder: an HTML page and PNG figures (everything shown is escaped)."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from ..monitor import MonitorConfig
from ..replay.run import _SEVERITY, ReplayResult
from ..solver.flutter_map import FlutterMap
from ..vocabulary import State

#: Words for the alarm levels and the advice directions (the report shows no raw codes).
LEVEL_WORDS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}
DIRECTION_WORDS = {-1: "lower", 0: "stay", 1: "raise"}


def summary_line(result: ReplayResult) -> str:
    """One line: zones entered, the worst state, the peak amplitude, lock-ins, faults, and
    how the run ended, e.g. ``1 zone entered, worst FLUTTER, peak 450 µm, no lock-in``."""
    states = [e.state for e in result.events]
    n_zones = len(result.zones_entered)
    parts = [f"{n_zones} zone{'s' if n_zones != 1 else ''} entered"]
    rated = [st for st in states if st in _SEVERITY]
    worst = max(rated, key=lambda st: _SEVERITY[st]) if rated else None
    parts.append(f"worst {worst.value}" if worst is not None else "no assessment")
    peak = result.peak_amplitude_m
    parts.append(f"peak {peak * 1e6:.0f} µm" if peak == peak else "no vibration measured")
    n_lock = len(result.lockins)
    parts.append("no lock-in" if not n_lock else f"{n_lock} lock-in{'s' if n_lock > 1 else ''}")
    n_fault = states.count(State.SENSOR_FAULT)
    if n_fault:
        parts.append(f"{n_fault} sensor-fault period{'s' if n_fault > 1 else ''}")
    if result.events:
        last = result.events[-1]
        rpm = last.speed_rpm
        at = f" at {rpm:.0f} rpm" if isinstance(rpm, float) else ""
        parts.append(f"ends {last.state.value}{at}")
    if result.errors:
        parts.append(f"{len(result.errors)} bag error{'s' if len(result.errors) > 1 else ''}")
    return ", ".join(parts)


def _advice(r: dict[str, Any]) -> str:
    """A recommendation row in words: ``lower to 2339 rpm`` / ``stay (window 2016-2339 rpm)``."""
    if r.get("stop_recommended"):
        return "stop the saw"
    rpm = r.get("recommended_rpm")
    if rpm is None:
        return "none (speed unknown)"
    d = int(r.get("direction", 0))
    if d == 0:
        lo, hi = r.get("window_start_rpm"), r.get("window_end_rpm")
        window = f" (window {lo:.0f}-{hi:.0f} rpm)" if lo is not None and hi is not None else ""
        return f"stay{window}"
    return f"{DIRECTION_WORDS.get(d, '?')} to {rpm:.0f} rpm"


FIGURES = {
    "campbell_overlay.png": "Measured spectra vs speed with the predicted lines and zones",
    "timeline.png": "Speed, recommended speed and state over time",
    "envelope.png": "Amplitude envelope of the dominant component",
}


#: Column headings in words (units in brackets).
_HEADINGS = {
    "t_s": "time (s)",
    "speed_rpm": "speed (rpm)",
    "state": "state",
    "level_words": "level",
    "message": "message",
    "zone": "zone",
    "t_enter_s": "entered (s)",
    "t_leave_s": "left (s)",
    "max_state": "worst state",
    "freq_hz": "frequency (Hz)",
    "advice": "advice",
    "crossing": "on the way",
    "reason": "why",
    "line": "predicted line",
    "matches": "matches",
    "mean_error_hz": "mean error (Hz)",
    "rms_error_hz": "rms error (Hz)",
    "topic": "topic",
    "present": "present",
    "analysed": "analysed",
}


def _table(rows: list[dict[str, Any]], columns: list[str]) -> str:
    if not rows:
        return "<p>none</p>"
    head = "".join(f"<th>{html.escape(_HEADINGS.get(c, c))}</th>" for c in columns)
    body = []
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c)
            if isinstance(v, bool):
                text = "yes" if v else ""
            elif isinstance(v, float):
                text = f"{v:.1f}" if c.endswith("_rpm") else f"{v:.2f}"
            else:
                text = "" if v is None else str(v)
            cells.append(f"<td>{html.escape(text)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def _num_or_nan(x: Any) -> float:
    return float("nan") if x is None else float(x)


def _zones_text(zones: list[list[float]]) -> str:
    return ", ".join(f"{a:.0f}-{b:.0f}" for a, b in zones) or "none"


def _calibration_section(result: ReplayResult) -> str:
    """With live calibration: the nominal and the calibrated flutter zones, the estimates
    at each change of map and at the end (escaped HTML; '' without calibration)."""
    cal = result.calibration
    if cal is None:
        return ""
    e = html.escape
    final = cal["final"]

    def estimates(d: dict[str, Any]) -> str:
        parts = []
        for name, v in d["estimates"].items():
            if v.get("value") is None:
                parts.append(f"{name}: not fitted")
            else:
                parts.append(f"{name} {v['value']:.4g} ± {v['std']:.2g} (nominal {v['nominal']:g})")
        return "; ".join(parts)

    rows = [
        {
            "t_s": h["t_s"],
            "map": "first order" if h.get("first_order") else "exact",
            "estimates": estimates(h),
            "zones": _zones_text(h["zones_rpm"]),
        }
        for h in cal["history"]
    ]
    body = "".join(
        f"<tr><td>{r['t_s']:.1f}</td><td>{e(r['map'])}</td><td>{e(r['estimates'])}</td>"
        f"<td>{e(r['zones'])}</td></tr>"
        for r in rows
    )
    table = (
        "<table><tr><th>adopted (s)</th><th>map</th><th>estimates</th>"
        "<th>flutter zones (rpm)</th></tr>"
        f"{body}</table>"
        if rows
        else "<p>No calibrated map was adopted.</p>"
    )
    return (
        "<h2>Live calibration: nominal and calibrated zones</h2>"
        f"<p>Flutter zones of the nominal map: {e(_zones_text(cal['nominal_zones_rpm']))} rpm; "
        f"of the map in use at the end: {e(_zones_text(cal['zones_rpm']))} rpm.<br>"
        f"Calibration at the end: {e(final['state'])} ({e(final['message'])}), "
        f"{final['fits']} fits, {e(estimates(final))}; residual "
        f"{_num_or_nan(final['residual_hz_rms']):.2f} Hz rms from {final['peaks_used']} "
        "lines.</p>"
        f"{table}"
        "<p>The timeline figure shows the calibrated zones (violet, hatched) from the time "
        "each map was adopted, beside the nominal ones (red).</p>"
    )


def write_report(
    result: ReplayResult,
    fmap: FlutterMap,
    folder: str | Path,
    config: MonitorConfig | None = None,
) -> Path:
    """Write ``index.html``, the PNG figures and ``replay.json``; returns the HTML path.

    ``config``: the monitor settings of the replay (its alarm thresholds are drawn on the
    envelope); the defaults if omitted.
    """
    from . import INSTALL_HINT, matplotlib_available

    cfg = config if config is not None else MonitorConfig()
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    drawn = matplotlib_available()
    if drawn:
        from .replay import plot_campbell_overlay, plot_envelope, plot_timeline

        plot_campbell_overlay(result, fmap, out / "campbell_overlay.png")
        plot_timeline(result, fmap, out / "timeline.png")
        plot_envelope(result, out / "envelope.png", cfg)
    events = [
        {**ev.to_dict(), "level_words": LEVEL_WORDS.get(ev.level, str(ev.level))}
        for ev in result.events
    ]
    recs = [{**r, "advice": _advice(r)} for r in result.recommendations]
    (out / "replay.json").write_text(json.dumps(result.to_dict(), indent=1) + "\n")
    counts = [
        {"topic": t, "present": c["present"], "analysed": c["analysed"]}
        for t, c in sorted(result.message_counts.items())
    ]
    e = html.escape
    figures = "".join(
        f'<figure><img src="{name}" alt="{e(caption)}"><figcaption>{e(caption)}</figcaption>'
        "</figure>"
        for name, caption in FIGURES.items()
    )
    if not drawn:
        figures = f"<p>Figures left out: they need matplotlib ({e(INSTALL_HINT)}).</p>"
    errors = "".join(f"<li>{e(x)}</li>" for x in result.errors) or "<li>none</li>"
    calibration = _calibration_section(result)
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>Flutter replay: {e(", ".join(Path(b).name for b in result.bags))}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; max-width: 1100px; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }}
td, th {{ border: 1px solid #ccc; padding: 3px 8px; text-align: left; }}
img {{ max-width: 100%; }} figure {{ margin: 1em 0; }}
.summary {{ font-size: 1.15em; padding: 0.4em 0.6em; background: #f3f3f3; }}
</style></head><body>
<h1>Flutter replay report</h1>
<p class="summary"><b>{e(summary_line(result))}</b></p>
<p>Bags: {e(", ".join(result.bags))}<br>Map: {e(result.map_source)} ({e(fmap.model.name)})<br>
Duration: {result.duration_s:.1f} s of bag time</p>
<h2>Figures</h2>{figures}{calibration}
<h2>State timeline</h2>{_table(events, ["t_s", "state", "level_words", "speed_rpm", "message"])}
<h2>Zones entered</h2>{
        _table(
            [z.to_dict() for z in result.zones_entered],
            ["zone", "t_enter_s", "t_leave_s", "max_state"],
        )
    }
<h2>Lock-ins</h2>{_table(result.lockins, ["t_s", "zone", "freq_hz", "speed_rpm"])}
<h2>Recommendations (each change of advice)</h2>{
        _table(recs, ["t_s", "advice", "crossing", "reason"])
    }
<h2>Measured vs predicted frequencies</h2>{
        _table(result.frequencies, ["line", "matches", "mean_error_hz", "rms_error_hz"])
    }
<h2>Messages analysed vs present</h2>{_table(counts, ["topic", "present", "analysed"])}
<h2>Errors</h2><ul>{errors}</ul>
</body></html>
"""
    path = out / "index.html"
    path.write_text(page)
    return path
