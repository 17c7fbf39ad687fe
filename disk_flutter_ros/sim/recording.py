"""Collect a simulator's event stream into arrays (for analysis, tests and plots)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .events import ProbeFrameData, SimEvent, SpeedSample

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Recording:
    """A run as arrays.

    Attributes
    ----------
    start_ns : int
        Stamp of the first probe sample, ns.
    sample_rate_hz : float
    probe_ids : tuple of str
    samples_m : float array (n_probes, n_samples)
        Every probe's samples, concatenated in stamp order (float32 values widened).
    speed_stamp_ns : int array
    speed_rpm : float array
    """

    start_ns: int
    sample_rate_hz: float
    probe_ids: tuple[str, ...]
    samples_m: FloatArray
    speed_stamp_ns: npt.NDArray[np.int64]
    speed_rpm: FloatArray

    @property
    def t_s(self) -> FloatArray:
        """Sample times, s since the first sample."""
        return np.arange(self.samples_m.shape[1], dtype=float) / self.sample_rate_hz

    @property
    def speed_t_s(self) -> FloatArray:
        """Speed sample times, s since the first probe sample."""
        return np.asarray(self.speed_stamp_ns - self.start_ns, dtype=np.float64) * 1e-9

    def probe(self, probe_id: str) -> FloatArray:
        return self.samples_m[self.probe_ids.index(probe_id)]


def collect(events: Iterable[SimEvent]) -> Recording:
    """Gather events into a :class:`Recording` (frames must be contiguous per probe)."""
    chunks: dict[str, list[npt.NDArray[np.float32]]] = {}
    first: dict[str, int] = {}
    rate = 0.0
    stamps: list[int] = []
    speeds: list[float] = []
    for ev in events:
        if isinstance(ev, SpeedSample):
            stamps.append(ev.stamp_ns)
            speeds.append(ev.speed_rpm)
        elif isinstance(ev, ProbeFrameData):
            chunks.setdefault(ev.probe_id, []).append(ev.samples_m)
            first.setdefault(ev.probe_id, ev.stamp_ns)
            rate = ev.sample_rate_hz
    ids = tuple(chunks)
    data = (
        np.vstack([np.concatenate(chunks[i]).astype(np.float64) for i in ids])
        if ids
        else np.zeros((0, 0))
    )
    return Recording(
        start_ns=min(first.values()) if first else 0,
        sample_rate_hz=rate,
        probe_ids=ids,
        samples_m=data,
        speed_stamp_ns=np.array(stamps, dtype=np.int64),
        speed_rpm=np.array(speeds, dtype=float),
    )
