"""The replay report folder: an HTML page and PNG figures (everything shown is escaped)."""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

from ..solver.flutter_map import FlutterMap
from .run import ReplayResult

FIGURES = {
    "campbell_overlay.png": "Measured spectra vs speed with the predicted lines and zones",
    "timeline.png": "Speed, recommended speed and state over time",
    "envelope.png": "Amplitude envelope of the dominant component",
}


def _table(rows: list[dict[str, Any]], columns: list[str]) -> str:
    if not rows:
        return "<p>none</p>"
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = []
    for r in rows:
        cells = []
        for c in columns:
            v = r.get(c)
            text = f"{v:.2f}" if isinstance(v, float) else ("" if v is None else str(v))
            cells.append(f"<td>{html.escape(text)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def write_report(result: ReplayResult, fmap: FlutterMap, folder: str | Path) -> Path:
    """Write ``index.html``, the PNG figures and ``replay.json``; returns the HTML path."""
    from ..plots import INSTALL_HINT, matplotlib_available

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    drawn = matplotlib_available()
    if drawn:
        from ..plots.replay import plot_campbell_overlay, plot_envelope, plot_timeline

        plot_campbell_overlay(result, fmap, out / "campbell_overlay.png")
        plot_timeline(result, out / "timeline.png")
        plot_envelope(result, out / "envelope.png")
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
    page = f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<title>Flutter replay: {e(", ".join(Path(b).name for b in result.bags))}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; max-width: 1100px; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.9em; }}
td, th {{ border: 1px solid #ccc; padding: 3px 8px; text-align: left; }}
img {{ max-width: 100%; }} figure {{ margin: 1em 0; }}
</style></head><body>
<h1>Flutter replay report</h1>
<p>Bags: {e(", ".join(result.bags))}<br>Map: {e(result.map_source)} ({e(fmap.model.name)})<br>
Duration: {result.duration_s:.1f} s of bag time</p>
<h2>Figures</h2>{figures}
<h2>State timeline</h2>{_table(result.events, ["t_s", "state", "level", "speed_rpm", "message"])}
<h2>Zones entered</h2>{
        _table(result.zones_entered, ["zone", "t_enter_s", "t_leave_s", "max_state"])
    }
<h2>Lock-ins</h2>{_table(result.lockins, ["t_s", "freq_hz", "speed_rpm"])}
<h2>Recommendations</h2>{
        _table(
            result.recommendations,
            ["t_s", "recommended_rpm", "direction", "stop_recommended", "reason"],
        )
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
