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
    ax.set_xlabel("bag of the saw, in time order")
    ax.set_ylabel("measured / predicted frequency")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
