"""Displacement probes: positions, the default set, and what a probe adds to the disk's
lateral displacement (1x runout, white noise, full-scale clipping, scripted faults).

All probes are space-fixed and read the lateral displacement w(r, theta, t) at their
position (metres). Angles use the solver model's theta convention.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from ..solver.model import DiskModel
from .config import ProbeFault

FloatArray = npt.NDArray[np.float64]

#: Default probe radius as a fraction of the outer radius (near the rim).
DEFAULT_PROBE_RADIUS_FRACTION = 0.95
#: Default probe angles before any shift away from the guides, degrees.
DEFAULT_PROBE_ANGLES_DEG = (45.0, 135.0, 225.0, 315.0)
#: A default probe is kept at least this far (degrees) from every guide pad's angle.
GUIDE_CLEARANCE_DEG = 15.0


@dataclass(frozen=True)
class Probe:
    """A space-fixed non-contact displacement probe.

    Parameters
    ----------
    probe_id : str
        Stable identifier, e.g. ``"p0"``.
    radius_m : float
        Radial position, m from the disk centre.
    angle_rad : float
        Angular position (space-fixed), rad.
    """

    probe_id: str
    radius_m: float
    angle_rad: float

    def __post_init__(self) -> None:
        if not isinstance(self.probe_id, str) or not self.probe_id:
            raise ConfigError("probe.probe_id", self.probe_id, "must be a non-empty string")
        for name in ("radius_m", "angle_rad"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(f"probe {self.probe_id}.{name}", v, "must be a finite number")
        if self.radius_m <= 0:
            raise ConfigError(f"probe {self.probe_id}.radius_m", self.radius_m, "must be > 0")

    def to_dict(self) -> dict[str, float | str]:
        return {"probe_id": self.probe_id, "radius_m": self.radius_m, "angle_rad": self.angle_rad}


def _angle_gap_deg(a: float, b: float) -> float:
    d = (a - b) % 360.0
    return min(d, 360.0 - d)


def default_probes(model: DiskModel | None = None) -> tuple[Probe, ...]:
    """Four probes ``p0``..``p3`` at 0.95 b, 90 degrees apart, clear of the guide pads.

    The set starts at 45, 135, 225, 315 degrees and is turned in 5 degree steps until
    every probe is at least ``GUIDE_CLEARANCE_DEG`` from every guide's angle.

    Parameters
    ----------
    model : DiskModel, optional
        The disk; None: the embedded default disk.
    """
    if model is None:
        from ..solver.diskfile import load_disk

        model = load_disk()
    b = model.geometry.outer_radius_m
    r = max(DEFAULT_PROBE_RADIUS_FRACTION * b, model.geometry.inner_radius_m)
    guide_angles = [g.angle_deg for g in model.guides]
    shift = 0.0
    for step in range(18):
        shift = 5.0 * step
        if all(
            _angle_gap_deg(a + shift, g) >= GUIDE_CLEARANCE_DEG
            for a in DEFAULT_PROBE_ANGLES_DEG
            for g in guide_angles
        ):
            break
    return tuple(
        Probe(f"p{i}", r, math.radians(a + shift)) for i, a in enumerate(DEFAULT_PROBE_ANGLES_DEG)
    )


def check_probes(probes: Sequence[Probe], model: DiskModel) -> tuple[Probe, ...]:
    """Validate a probe set against the disk: non-empty, unique ids, on the plate."""
    out = tuple(probes)
    if not out:
        raise ConfigError("probes", out, "needs at least one probe")
    a, b = model.geometry.inner_radius_m, model.geometry.outer_radius_m
    seen: set[str] = set()
    for i, p in enumerate(out):
        if not isinstance(p, Probe):
            raise ConfigError(f"probes[{i}]", p, "must be a Probe")
        if p.probe_id in seen:
            raise ConfigError(f"probes[{i}].probe_id", p.probe_id, "duplicate probe id")
        seen.add(p.probe_id)
        if not a <= p.radius_m <= b:
            raise ConfigError(f"probes[{i}].radius_m", p.radius_m, f"must be in [{a}, {b}] m")
    return out


class Runout:
    """1x runout seen by space-fixed probes.

    The disk is not flat: a wobble w_d(r, psi) = A (r / b) cos(psi - phase) fixed in the
    disk frame (psi = theta - rotor angle) reads at a probe as
    A (r_p / b) cos(theta_p - rotor_angle - phase), a line at speed / 60 Hz.

    Parameters
    ----------
    probes : sequence of Probe
    amplitude_m : float
        A, the wobble at the rim, m.
    phase_rad : float
    outer_radius_m : float
    """

    def __init__(
        self, probes: Sequence[Probe], amplitude_m: float, phase_rad: float, outer_radius_m: float
    ) -> None:
        scale = amplitude_m * np.array([p.radius_m for p in probes]) / outer_radius_m
        angle = np.array([p.angle_rad for p in probes]) - phase_rad
        # cos(angle - rotor) = cos(angle) cos(rotor) + sin(angle) sin(rotor)
        self._mix = np.stack([scale * np.cos(angle), scale * np.sin(angle)], axis=1)

    def __call__(self, rotor_angle_rad: FloatArray) -> FloatArray:
        """Runout (m), shape (n_probes, n_samples), at rotor angles (rad)."""
        angle = np.asarray(rotor_angle_rad, dtype=np.float64)
        cos_sin = np.empty((2, angle.size))
        np.cos(angle, out=cos_sin[0])
        np.sin(angle, out=cos_sin[1])
        return self._mix @ cos_sin


class FaultInjector:
    """Applies scripted :class:`ProbeFault` s to blocks of probe readings.

    ``flat`` freezes the reading at the last good value the injector has seen for that
    probe before the fault started (0 if none).
    """

    def __init__(
        self, probes: Sequence[Probe], faults: Sequence[ProbeFault], range_m: float
    ) -> None:
        index = {p.probe_id: i for i, p in enumerate(probes)}
        for i, f in enumerate(faults):
            if f.probe_id not in index:
                raise ConfigError(
                    f"sim.probe_faults[{i}].probe_id",
                    f.probe_id,
                    f"no such probe (known: {sorted(index)})",
                )
        self._faults = [(index[f.probe_id], f) for f in faults]
        self._range = range_m
        self._last_good = np.zeros(len(probes))

    def apply(self, y: npt.NDArray[np.floating[Any]], t_s: npt.ArrayLike) -> None:
        """Modify readings ``y`` (n_probes, n) in place at sample times ``t_s`` (s)."""
        t_s = np.asarray(t_s)
        if not self._faults:
            self._last_good = y[:, -1].astype(float)
            return
        bad = np.zeros(y.shape, dtype=bool)
        for row, f in self._faults:
            bad[row] = (t_s >= f.start_s) & (t_s < f.end_s)
        good_last = self._last_good.copy()
        for row in range(y.shape[0]):
            ok = np.flatnonzero(~bad[row])
            if ok.size:
                good_last[row] = y[row, ok[-1]]
        for row, f in self._faults:
            sel = (t_s >= f.start_s) & (t_s < f.end_s)
            if not sel.any():
                continue
            if f.kind == "nan":
                y[row, sel] = np.nan
            elif f.kind == "saturate":
                y[row, sel] = self._range
            else:
                # last good value before the first faulty sample of this block
                first = int(np.argmax(sel))
                prior = np.flatnonzero(~bad[row, :first])
                y[row, sel] = y[row, prior[-1]] if prior.size else self._last_good[row]
        self._last_good = good_last
