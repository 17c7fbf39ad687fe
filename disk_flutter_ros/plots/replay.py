"""Figures of a replay (draw results; compute no physics)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..replay.run import ReplayResult
from ..solver.flutter_map import FlutterMap

LEVEL_COLOURS = {0: "#2e9d4a", 1: "#f0a020", 2: "#d62828", 3: "#8a8a8a"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_campbell_overlay(result: ReplayResult, fmap: FlutterMap, path: str | Path) -> None:
    """Measured spectra vs speed (colour: amplitude in dB re 1 um) with the map's predicted
    lines and zones drawn on it."""
    plt = _plt()
    sg = result.spectrogram
    fig, ax = plt.subplots(figsize=(10, 6), dpi=110)
    if sg.rows and sg.freq_hz is not None:
        amp = np.vstack(sg.rows)
        speeds = np.asarray(sg.speed_rpm, dtype=float)
        ok = np.isfinite(speeds)
        amp, speeds = amp[ok], speeds[ok]
        f = sg.freq_hz
        lo, hi = float(np.min(speeds)), float(np.max(speeds))
        pad = max(20.0, 0.03 * (hi - lo))
        edges = np.linspace(lo - pad, hi + pad, 161)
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
        fig.colorbar(mesh, ax=ax, label="amplitude (dB re 1 µm)")
        ax.set_xlim(edges[0], edges[-1])
        ax.set_ylim(0, float(f[-1]))
    for b in fmap.branches:
        ax.plot(b.speed_rpm, b.freq_hz, color="cyan", lw=0.7, alpha=0.7)
    for z in fmap.zones:
        ax.axvspan(z.start_rpm, z.end_rpm, color="red", alpha=0.15, lw=0)
    ax.set_xlabel("speed (rpm)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title("Measured spectra vs speed, predicted lines (cyan) and flutter zones (red)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_timeline(result: ReplayResult, path: str | Path) -> None:
    """Speed and recommended speed over time, the background coloured by alarm level."""
    plt = _plt()
    tl = result.timeline
    fig, ax = plt.subplots(figsize=(10, 4), dpi=110)
    t = np.asarray(tl.t_s)
    if t.size:
        lv = np.asarray(tl.level)
        edges = np.flatnonzero(np.diff(lv)) + 1
        starts = np.concatenate([[0], edges])
        ends = np.concatenate([edges, [t.size - 1]])
        for a, b in zip(starts, ends, strict=True):
            ax.axvspan(t[a], t[b], color=LEVEL_COLOURS.get(int(lv[a]), "#ffffff"), alpha=0.25, lw=0)
        ax.plot(t, tl.speed_rpm, color="k", lw=1.4, label="speed")
        ax.plot(t, tl.recommended_rpm, color="#1f5fbf", lw=1.0, ls="--", label="recommended")
        for e in result.events:
            ax.annotate(
                e["state"],
                (e["t_s"], e["speed_rpm"] or 0),
                fontsize=7,
                rotation=60,
                xytext=(0, 8),
                textcoords="offset points",
            )
    ax.set_xlabel("time (s)")
    ax.set_ylabel("speed (rpm)")
    ax.set_title("Speed and state (green OK, amber WARN, red ERROR, grey STALE)")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_envelope(result: ReplayResult, path: str | Path) -> None:
    """Amplitude of the dominant component over time (log scale)."""
    plt = _plt()
    tl = result.timeline
    fig, ax = plt.subplots(figsize=(10, 3.5), dpi=110)
    amp = np.asarray(tl.amplitude_m, dtype=float) * 1e6
    ok = np.isfinite(amp) & (amp > 0)
    if np.any(ok):
        ax.semilogy(np.asarray(tl.t_s)[ok], amp[ok], color="#6a1b9a", lw=1.2)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("dominant amplitude (µm)")
    ax.set_title("Amplitude envelope of the dominant component")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
