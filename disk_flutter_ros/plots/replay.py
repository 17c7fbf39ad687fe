"""Figures of a replay (draw results; compute no physics)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..monitor import MonitorConfig
from ..replay.run import ReplayResult
from ..solver.flutter_map import FlutterMap
from ..vocabulary import State, ZoneKind

#: One colour per state; sensor faults (the data) differ from flutter (the saw).
STATE_COLOURS: dict[str, str] = {
    State.OK: "#2e9d4a",
    State.APPROACHING: "#f0a020",
    State.RESONANCE: "#e07000",
    State.FLUTTER: "#d62828",
    State.LOCKED_IN: "#7a0010",
    State.SENSOR_FAULT: "#6a3fb5",
    State.STALE: "#8a8a8a",
}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _frequency_top(fmap: FlutterMap, lo_rpm: float, hi_rpm: float, f_max: float) -> float:
    """Top of the frequency axis (Hz): what matters near the run's speeds, the zones'
    frequencies and the 1x runout, with room above; never above the data's band."""
    near = [z for z in fmap.zones if z.end_rpm >= lo_rpm - 200 and z.start_rpm <= hi_rpm + 200]
    zone_f = max((z.frequency_hz for z in near if math.isfinite(z.frequency_hz)), default=0.0)
    runout = hi_rpm / 60.0
    top = max(2.5 * zone_f, 1.4 * runout, 20.0)
    return min(top, f_max)


def _label_lines_at_right(
    ax: Any, items: list[tuple[float, str, str]], y_lo: float, y_hi: float, x: float
) -> None:
    """Write labels (y, text, colour) at the right edge, in the given order of priority,
    skipping ones that would overlap a label already written."""
    gap = 0.035 * (y_hi - y_lo)
    placed: list[float] = []
    for y, text, colour in items:
        if not y_lo <= y <= y_hi or any(abs(y - p) < gap for p in placed):
            continue
        placed.append(y)
        ax.annotate(
            text,
            (x, y),
            xytext=(4, 0),
            textcoords="offset points",
            va="center",
            fontsize=7,
            color=colour,
            annotation_clip=False,
        )


def plot_campbell_overlay(result: ReplayResult, fmap: FlutterMap, path: str | Path) -> None:
    """Measured spectra vs speed (colour: amplitude in dB re 1 um) with the map's predicted
    lines (labelled), the 1x runout and the instability zones (outlined) drawn on it."""
    plt = _plt()
    sg = result.spectrogram
    fig, ax = plt.subplots(figsize=(11, 6), dpi=110)
    lo, hi, f_top = 0.0, fmap.max_rpm, 50.0
    if sg.rows and sg.freq_hz is not None:
        amp = np.vstack(sg.rows)
        speeds = np.asarray(sg.speed_rpm, dtype=float)
        ok = np.isfinite(speeds)
        amp, speeds = amp[ok], speeds[ok]
        f = sg.freq_hz
    else:
        amp, speeds, f = np.zeros((0, 0)), np.zeros(0), None
    if f is not None and speeds.size:
        lo, hi = float(np.min(speeds)), float(np.max(speeds))
        pad = max(20.0, 0.03 * (hi - lo))
        # Speed bins no narrower than the speed step between spectra (else a run that
        # passes a speed twice shows stripes of one pass and the other).
        steps = np.abs(np.diff(speeds))
        steps = steps[steps > 1e-6]
        step = float(np.median(steps)) if steps.size else 0.0
        n_bins = int(np.clip((hi - lo + 2 * pad) / max(1.5 * step, 1e-9), 20, 160))
        edges = np.linspace(lo - pad, hi + pad, n_bins + 1)
        # Waterfall on a speed grid: the strongest spectrum seen in each speed bin.
        grid = np.full((edges.size - 1, f.size), np.nan)
        idx = np.clip(np.searchsorted(edges, speeds) - 1, 0, edges.size - 2)
        for i, row in zip(idx, amp, strict=True):
            grid[i] = np.fmax(grid[i], row)
        # Speed bins the run passed between two spectra: show the nearest spectrum.
        filled = np.flatnonzero(np.isfinite(grid[:, 0]))
        span = (edges >= lo)[:-1] & (edges <= hi)[1:]
        for i in np.flatnonzero(span & ~np.isfinite(grid[:, 0])):
            grid[i] = grid[filled[np.argmin(np.abs(filled - i))]]
        db = 20 * np.log10(np.maximum(grid, 1e-9) / 1e-6)
        df = float(f[1] - f[0]) if f.size > 1 else 1.0
        f_edges = np.concatenate([f - df / 2, [f[-1] + df / 2]])
        mesh = ax.pcolormesh(
            edges,
            f_edges,
            np.ma.masked_invalid(db.T),
            cmap="magma",
            vmin=-20,
            vmax=50,
            shading="flat",
        )
        fig.colorbar(mesh, ax=ax, label="measured amplitude (dB re 1 µm)", pad=0.09)
        if hi - lo < 1.0:  # one speed: a little on either side
            lo, hi = lo - pad, hi + pad
        f_top = _frequency_top(fmap, lo, hi, float(f[-1]))
    ax.set_xlim(lo, hi)
    ax.set_ylim(0, f_top)
    labels: list[tuple[float, str, str]] = []
    for b in fmap.branches:
        inside = (b.speed_rpm >= lo) & (b.speed_rpm <= hi)
        if not np.any(inside):
            continue
        ax.plot(b.speed_rpm, b.freq_hz, color="#5fe8ff", lw=0.9, alpha=0.85)
        y_end = float(np.interp(hi, b.speed_rpm, b.freq_hz, left=np.nan, right=np.nan))
        if math.isfinite(y_end):
            labels.append((y_end, b.label, "#0a7d99"))
    # The 1x runout: a line at speed / 60 Hz (a wobble of the disk, not a mode).
    x = np.array([lo, hi])
    ax.plot(x, x / 60.0, color="white", lw=1.2, ls=(0, (4, 3)))
    _label_lines_at_right(ax, [(hi / 60.0, "1× runout", "#444444"), *labels], 0.0, f_top, hi)
    for z in fmap.zones:
        if z.end_rpm < lo or z.start_rpm > hi:
            continue
        colour = "#ff5050" if z.kind == ZoneKind.FLUTTER else "#d0d0d0"
        ax.axvspan(z.start_rpm, z.end_rpm, color=colour, alpha=0.22, lw=0)
        for edge in (z.start_rpm, z.end_rpm):
            ax.axvline(edge, color=colour, lw=1.4, ls="--")
        if math.isfinite(z.frequency_hz):
            ax.plot([z.peak_rpm], [z.frequency_hz], marker="o", mfc="none", mec="white", ms=9)
        ax.text(
            0.5 * (max(z.start_rpm, lo) + min(z.end_rpm, hi)),
            0.97 * f_top,
            f"{z.kind} zone\n{'+'.join(z.modes)}\n{z.start_rpm:.0f}-{z.end_rpm:.0f} rpm",
            ha="center",
            va="top",
            fontsize=7,
            color="white",
            bbox={"facecolor": "#00000080", "edgecolor": colour, "boxstyle": "round,pad=0.2"},
        )
    ax.set_xlabel("speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(
        "Measured spectra vs speed; predicted lines (cyan, labelled at the right), "
        "1× runout (white dashes), zones (red, dashed edges)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _state_spans(t: np.ndarray, states: list[str]) -> list[tuple[float, float, str]]:
    spans: list[tuple[float, float, str]] = []
    if not len(states):
        return spans
    start = 0
    for i in range(1, len(states) + 1):
        if i == len(states) or states[i] != states[start]:
            end = t[i] if i < len(states) else t[-1]
            spans.append((float(t[start]), float(end), states[start]))
            start = i
    return spans


#: With calibration, the timeline shows the zones this close (rpm) to the run's speeds.
ZONE_VIEW_RPM = 250.0


def _span_with_zones(
    result: ReplayResult, fmap: FlutterMap, s_lo: float, s_hi: float, v_lo: float, v_hi: float
) -> tuple[float, float]:
    """The speed axis widened to the nominal and calibrated flutter zones within
    ZONE_VIEW_RPM of the speeds run (s_lo-s_hi rpm)."""
    spans = [(z.start_rpm, z.end_rpm) for z in fmap.flutter_zones]
    for h in (result.calibration or {}).get("history", []):
        spans += [(float(a), float(b)) for a, b in h["zones_rpm"]]
    for a, b in spans:
        if a <= s_hi + ZONE_VIEW_RPM and b >= s_lo - ZONE_VIEW_RPM:
            v_lo, v_hi = (
                min(v_lo, max(a, s_lo - ZONE_VIEW_RPM)),
                max(v_hi, min(b, s_hi + ZONE_VIEW_RPM)),
            )
    return v_lo, v_hi


def _calibrated_zones(ax: Any, result: ReplayResult, t_end: float) -> None:
    """With live calibration: the flutter zones of each calibrated map, from the time it
    was adopted to the next one (violet, hatched), over the nominal ones (red)."""
    cal = result.calibration
    history = cal["history"] if cal else []
    for i, h in enumerate(history):
        t0 = float(h["t_s"])
        t1 = float(history[i + 1]["t_s"]) if i + 1 < len(history) else t_end
        for a, b in h["zones_rpm"]:
            ax.fill_between(
                [t0, t1],
                a,
                b,
                facecolor="#7b3fbf33",
                edgecolor="#7b3fbf",
                hatch="//",
                lw=0.6,
                label="calibrated zones" if i == 0 and (a, b) == tuple(h["zones_rpm"][0]) else None,
            )


def plot_timeline(result: ReplayResult, fmap: FlutterMap | None, path: str | Path) -> None:
    """Speed and recommended speed over time with the zones' speed bands (with live
    calibration: the calibrated zones as they moved, beside the nominal ones), and beneath
    it a strip of the state (one colour per state, named where there is room)."""
    plt = _plt()
    from matplotlib.patches import Patch

    tl = result.timeline
    fig, (ax, strip) = plt.subplots(
        2, 1, figsize=(11, 4.8), dpi=110, sharex=True, gridspec_kw={"height_ratios": [5, 1]}
    )
    t = np.asarray(tl.t_s, dtype=float)
    speed = np.asarray(tl.speed_rpm, dtype=float)
    if t.size:
        ax.plot(t, speed, color="k", lw=1.5, label="speed")
        ax.plot(t, tl.recommended_rpm, color="#1f5fbf", lw=1.1, ls="--", label="recommended speed")
        ok = np.isfinite(speed)
        if np.any(ok) and fmap is not None:
            s_lo, s_hi = float(np.min(speed[ok])), float(np.max(speed[ok]))
            rec = np.asarray(tl.recommended_rpm, dtype=float)
            r_ok = np.isfinite(rec)
            v_lo = min(s_lo, float(np.min(rec[r_ok])) if np.any(r_ok) else s_lo)
            v_hi = max(s_hi, float(np.max(rec[r_ok])) if np.any(r_ok) else s_hi)
            if result.calibration:
                # nominal beside calibrated: the zones near the run's speeds, in view
                v_lo, v_hi = _span_with_zones(result, fmap, s_lo, s_hi, v_lo, v_hi)
            pad = max(30.0, 0.08 * (v_hi - v_lo))
            ax.set_ylim(v_lo - pad, v_hi + pad)
            for z in fmap.zones:
                if z.end_rpm < v_lo - pad or z.start_rpm > v_hi + pad:
                    continue
                ax.axhspan(z.start_rpm, z.end_rpm, color="#ff5050", alpha=0.18, lw=0)
                nominal = "nominal " if result.calibration else ""
                ax.text(
                    t[0],
                    0.5 * (z.start_rpm + z.end_rpm),
                    f" {nominal}{z.kind} zone {z.start_rpm:.0f}-{z.end_rpm:.0f} rpm",
                    va="center",
                    fontsize=7,
                    color="#b00000",
                )
            _calibrated_zones(ax, result, float(t[-1]))
            for c in fmap.critical_speeds:
                if v_lo - pad <= c.rpm <= v_hi + pad:
                    ax.axhline(c.rpm, color="#e07000", lw=0.9, ls=":")
                    ax.text(
                        t[-1],
                        c.rpm,
                        f"critical {c.rpm:.0f} rpm ",
                        ha="right",
                        va="bottom",
                        fontsize=7,
                        color="#b05000",
                    )
        spans = _state_spans(t, list(tl.state))
        total = max(float(t[-1] - t[0]), 1e-9)
        for a, b, st in spans:
            strip.axvspan(a, b, color=STATE_COLOURS.get(st, "#ffffff"), lw=0)
            if (b - a) / total > 0.07:
                strip.text(
                    0.5 * (a + b), 0.5, st, ha="center", va="center", fontsize=7, color="white"
                )
        strip.set_xlim(t[0], t[-1])
        ax.set_xlim(t[0], t[-1])
        shown = [s for s in STATE_COLOURS if any(st == s for _, _, st in spans)]
        strip.legend(
            handles=[Patch(color=STATE_COLOURS[s], label=s) for s in shown],
            loc="upper center",
            bbox_to_anchor=(0.5, -0.9),
            ncol=len(shown),
            fontsize=7,
            frameon=False,
        )
    strip.set_yticks([])
    strip.set_ylabel("state", rotation=0, ha="right", va="center", fontsize=8)
    strip.set_xlabel("time (s)")
    ax.set_ylabel("speed (rpm)")
    ax.set_title("Speed, recommended speed and the monitor's state")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_envelope(
    result: ReplayResult, path: str | Path, config: MonitorConfig | None = None
) -> None:
    """Amplitude of the dominant component over time (log scale) with the alarm
    thresholds (FLUTTER, RESONANCE / lock-in) and the probe range drawn on it."""
    plt = _plt()
    cfg = config if config is not None else MonitorConfig()
    tl = result.timeline
    fig, ax = plt.subplots(figsize=(11, 3.8), dpi=110)
    t = np.asarray(tl.t_s, dtype=float)
    amp = np.asarray(tl.amplitude_m, dtype=float) * 1e6
    ok = np.isfinite(amp) & (amp > 0)
    if t.size:
        for a, b, st in _state_spans(t, list(tl.state)):
            ax.axvspan(a, b, color=STATE_COLOURS.get(st, "#ffffff"), alpha=0.12, lw=0)
    if np.any(ok):
        ax.semilogy(t[ok], amp[ok], color="#6a1b9a", lw=1.3, label="dominant component")
    else:
        ax.set_yscale("log")
    lines = [
        (cfg.saturation_m, "probe range", "#555555", ":"),
        (cfg.flutter_amplitude_m, "FLUTTER alarm", "#d62828", "--"),
        (cfg.resonance_amplitude_m, "RESONANCE / lock-in level", "#e07000", "--"),
    ]
    for value, name, colour, ls in lines:
        um = value * 1e6
        ax.axhline(um, color=colour, ls=ls, lw=1.1)
        ax.annotate(
            f"{name} {um:.0f} µm",
            (1.0, um),
            xycoords=("axes fraction", "data"),
            xytext=(4, 0),
            textcoords="offset points",
            va="center",
            fontsize=7,
            color=colour,
            annotation_clip=False,
        )
    if t.size:
        ax.set_xlim(t[0], t[-1])
    lo = float(np.min(amp[ok])) if np.any(ok) else 0.1
    ax.set_ylim(min(lo, cfg.resonance_amplitude_m * 1e6) / 2, cfg.saturation_m * 1e6 * 2)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("amplitude (µm)")
    ax.set_title("Amplitude of the dominant component, with the alarm levels (background: state)")
    ax.grid(alpha=0.3, which="both")
    if np.any(ok):
        ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
