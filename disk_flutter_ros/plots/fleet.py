"""The fleet report's figure (drawn from the fleet's trend records, no physics)."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def plot_trend(saws: dict[str, Any], path: Path) -> None:
    """The fleet trend: measured / predicted mode frequency at each saw's reference speed,
    bag by bag (``saws``: the fleet report's per-saw trends), drawn into ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    for saw, t in saws.items():
        if not t["points"]:
            continue
        y = [p["frequency_ratio"] for p in t["points"]]
        label = f"{saw} ({t['reference_rpm']:.0f} rpm)" + (" DRIFTING" if t["drifting"] else "")
        ax.plot(range(1, len(y) + 1), y, marker="o", label=label)
    ax.xaxis.get_major_locator().set_params(integer=True)  # type: ignore[call-arg]
    ax.set_xlabel("bag of the saw, in time order")
    ax.set_ylabel("measured / predicted frequency")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


#: How each calibrated parameter is drawn: (axis label, factor from its SI value).
CALIBRATION_AXES = {
    "rim_temperature_rise_k": ("rim temperature rise over the eye (K)", 1.0),
    "youngs_modulus_pa": ("Young's modulus (GPa)", 1e-9),
    "thickness_m": ("thickness (mm)", 1e3),
    "tensioning_eigenstrain": ("tensioning eigenstrain (1e-4)", 1e4),
}


def plot_calibration_trend(saws: dict[str, Any], name: str, path: Path) -> None:
    """One calibrated parameter per saw: each bag's estimate +- 2 std in time order (the
    saws side by side, slightly offset), the model's value dashed; ``saws``: the fleet
    report's per-saw trends with their ``calibration``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    label, factor = CALIBRATION_AXES.get(name, (name, 1.0))
    fig, ax = plt.subplots(figsize=(8, 4))
    drawn = [s for s, t in saws.items() if name in t.get("calibration", {}).get("parameters", {})]
    # the x axis: the fleet's shifts in time order (bags of unknown time are not drawn)
    first_ns: dict[str, int] = {}
    for saw in drawn:
        for p in saws[saw]["calibration"]["parameters"][name]["points"]:
            if p["start_ns"] >= 0:
                first_ns[p["shift"]] = min(first_ns.get(p["shift"], p["start_ns"]), p["start_ns"])
    shifts = sorted(first_ns, key=lambda k: (first_ns[k], k))
    place = {k: i + 1 for i, k in enumerate(shifts)}
    nominal = None
    for i, saw in enumerate(drawn):
        trend = saws[saw]["calibration"]["parameters"][name]
        nominal = trend["nominal"] if trend["nominal"] is not None else nominal
        offset = 0.08 * (i - (len(drawn) - 1) / 2)
        xs, ys, es = [], [], []
        for p in trend["points"]:
            if p["value"] is not None and p["shift"] in place and p["start_ns"] >= 0:
                xs.append(place[p["shift"]] + offset)
                ys.append(p["value"] * factor)
                es.append(2.0 * p["std"] * factor)
        if not xs:
            continue
        text = f"{saw}" + (" DRIFTING" if trend["drifting"] else "")
        ax.errorbar(xs, ys, yerr=es, marker="o", capsize=3, label=text)
    if nominal is not None:
        ax.axhline(nominal * factor, color="grey", ls="--", lw=1, label="model (map)")
    ax.set_xticks(range(1, len(shifts) + 1), shifts)
    ax.set_xlabel("shift (UTC date / shift of the day)")
    ax.set_ylabel(label)
    ax.set_title(f"Calibrated {name}: estimate \u00b1 2 std per bag")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
