"""Campbell diagram of a FlutterMap (draws results; computes no physics)."""

from __future__ import annotations

import math
from pathlib import Path

from ..solver.flutter_map import FlutterMap
from ..vocabulary import ZoneKind

_STYLE = {"FW": "-", "BW": "--", "RW": ":", "ST": "-."}


def plot_campbell(fmap: FlutterMap, path: str | Path, max_freq_hz: float | None = None) -> None:
    """Write the Campbell diagram (frequency vs speed) of ``fmap`` to ``path`` (PNG/SVG/PDF).

    Branches are coloured by nodal diameters n, styled by wave type (FW solid, BW dashed,
    RW dotted, ST dash-dot); critical speeds are marked on the axis; flutter zones are
    shaded red, divergence zones grey, each labelled with its modes and speeds. The
    frequency axis (``max_freq_hz``, Hz) defaults to what matters: 3.5 times the highest
    zone frequency, at least 40 Hz.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(11, 6.5), dpi=120)
    cmap = plt.get_cmap("tab10")
    if max_freq_hz is None:
        # What matters: the backward waves coming down to 0 Hz (critical speeds) and the
        # zones' frequencies; the forward waves far above them only squeeze those.
        zone_f = max((z.frequency_hz for z in fmap.zones if z.frequency_hz == z.frequency_hz),
                     default=0.0)  # fmt: skip
        max_freq_hz = max(40.0, 3.5 * zone_f)
    for b in fmap.branches:
        if b.speed_rpm.size < 2:
            continue
        wave = b.label.split("(")[0]
        ax.plot(
            b.speed_rpm, b.freq_hz, _STYLE.get(wave, "-"), color=cmap(b.n % 10), lw=1.2, alpha=0.9
        )
    last_x, level = -math.inf, 0
    span = fmap.max_rpm
    for z in sorted(fmap.zones, key=lambda z: z.start_rpm):
        colour = "red" if z.kind == ZoneKind.FLUTTER else "grey"
        x = min(max(0.5 * (z.start_rpm + z.end_rpm), 0.06 * span), 0.94 * span)
        level = level + 1 if x - last_x < 0.12 * span else 0
        last_x = x
        ax.axvspan(z.start_rpm, z.end_rpm, color=colour, alpha=0.18, lw=0)
        ax.plot([z.peak_rpm], [z.frequency_hz], "x", color="darkred", ms=7, mew=1.5)
        # Zone labels at the top, staggered so neighbouring zones do not overlap.
        ax.annotate(
            f"{'+'.join(z.modes)}\n{z.start_rpm:.0f}-{z.end_rpm:.0f}",
            (x, max_freq_hz),
            xytext=(0, -4 - 22 * (level % 5)),
            textcoords="offset points",
            ha="center",
            va="top",
            fontsize=6.5,
            color="darkred" if z.kind == ZoneKind.FLUTTER else "dimgrey",
            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none", "pad": 1},
        )
    seen = set()
    for c in fmap.critical_speeds:
        if round(c.rpm) in seen:
            continue
        seen.add(round(c.rpm))
        ax.plot([c.rpm], [0], marker="^", color=cmap(c.n % 10), ms=8, clip_on=False)
    ax.set_xlim(0, fmap.max_rpm)
    ax.set_ylim(0, max_freq_hz)
    ax.set_xlabel("speed (rpm)")
    ax.set_ylabel("frequency, space-fixed (Hz)")
    ax.set_title(f"Campbell diagram: {fmap.model.name}")
    ax.grid(alpha=0.3)
    ns = sorted({b.n for b in fmap.branches})
    handles = [Line2D([], [], color=cmap(n % 10), label=f"n = {n}") for n in ns]
    words = {"FW": "FW forward", "BW": "BW backward", "RW": "RW reflected", "ST": "ST n = 0"}
    handles += [
        Line2D([], [], color="k", ls=_STYLE[w], label=words[w]) for w in ("FW", "BW", "RW", "ST")
    ]
    handles += [
        Line2D([], [], color="red", alpha=0.3, lw=8, label="flutter zone"),
        Line2D([], [], color="grey", alpha=0.3, lw=8, label="divergence zone"),
        Line2D([], [], color="darkred", marker="x", ls="", label="zone peak growth"),
        Line2D([], [], color="k", marker="^", ls="", label="critical speed"),
    ]
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize=8,
        framealpha=0.9,
    )
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
