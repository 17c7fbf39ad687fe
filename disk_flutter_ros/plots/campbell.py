"""Campbell diagram of a FlutterMap (draws results; computes no physics)."""

from __future__ import annotations

from pathlib import Path

from ..solver.flutter_map import FlutterMap

_STYLE = {"FW": "-", "BW": "--", "RW": ":", "ST": "-."}


def plot_campbell(fmap: FlutterMap, path: str | Path, max_freq_hz: float | None = None) -> None:
    """Write the Campbell diagram (frequency vs speed) of ``fmap`` to ``path`` (PNG/SVG/PDF).

    Branches are coloured by nodal diameters n, styled by wave type (FW solid, BW dashed,
    RW dotted, ST dash-dot); critical speeds are marked on the axis; flutter zones are
    shaded red, divergence zones grey.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(10, 6.5), dpi=120)
    cmap = plt.get_cmap("tab10")
    if max_freq_hz is None:
        crit_n = max((c.n for c in fmap.critical_speeds), default=2)
        top = fmap.max_rpm / 60.0 * (crit_n + 2)
        max_freq_hz = max(50.0, top)
    for b in fmap.branches:
        if b.speed_rpm.size < 2:
            continue
        wave = b.label.split("(")[0]
        ax.plot(
            b.speed_rpm, b.freq_hz, _STYLE.get(wave, "-"), color=cmap(b.n % 10), lw=1.2, alpha=0.9
        )
    for z in fmap.zones:
        ax.axvspan(
            z.start_rpm, z.end_rpm, color="red" if z.kind == "flutter" else "grey", alpha=0.18, lw=0
        )
        ax.plot([z.peak_rpm], [z.frequency_hz], "rx", ms=6)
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
    handles += [Line2D([], [], color="k", ls=_STYLE[w], label=w) for w in ("FW", "BW", "RW")]
    handles += [
        Line2D([], [], color="red", alpha=0.3, lw=8, label="flutter zone"),
        Line2D([], [], color="k", marker="^", ls="", label="critical speed"),
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=8, ncol=2, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
