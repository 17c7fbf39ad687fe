"""Measured peaks of bags, for calibration: the same replay (the same Monitor) as
everything else, with an observer that keeps the peaks of stable running."""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from pathlib import Path

from ..monitor import Assessment, MonitorConfig
from ..solver.calibration import Observation
from ..solver.flutter_map import FlutterMap
from ..vocabulary import PeakKind, State
from .run import ReplayResult, replay

#: Peaks are taken only while the speed stayed within this band (rpm) over the spectrum's
#: window: steady running (idle, holds, steady cutting), not the middle of a ramp.
STEADY_RPM = 2.0
#: States whose spectra describe the saw's own modes (not a sensor fault, not stale data).
USABLE = frozenset({State.OK, State.APPROACHING, State.FLUTTER, State.LOCKED_IN, State.RESONANCE})


def bag_peaks(
    bags: Sequence[str | Path], fmap: FlutterMap, config: MonitorConfig | None = None
) -> tuple[list[Observation], ReplayResult]:
    """Every distinct non-runout peak (speed rpm, frequency Hz) the Monitor found in the
    bags while the data were usable and the speed steady, and the replay itself."""
    seen: set[tuple[float, float]] = set()
    out: list[Observation] = []
    window_ns = round((config or MonitorConfig()).window_s * 1e9)
    recent: deque[tuple[int, float]] = deque()

    def observe(a: Assessment) -> None:
        recent.append((a.stamp_ns, a.speed_rpm))
        while recent and recent[0][0] < a.stamp_ns - window_ns:
            recent.popleft()
        if a.state not in USABLE or not math.isfinite(a.speed_rpm):
            return
        speeds = [s for _, s in recent]
        if not all(math.isfinite(s) for s in speeds) or max(speeds) - min(speeds) > STEADY_RPM:
            return  # the spectrum's window spans a speed change: its lines are smeared
        for p in a.peaks:
            if p.kind == PeakKind.RUNOUT or not math.isfinite(p.freq_hz):
                continue
            key = (round(a.speed_rpm, 1), round(p.freq_hz, 3))
            if key not in seen:
                seen.add(key)
                out.append(Observation(a.speed_rpm, p.freq_hz))

    result = replay(bags, fmap, config, observer=observe, map_source="calibration")
    return out, result
