"""Random excitation: band-limited white-noise point forces (air turbulence, cutting).

Each force is Gaussian white noise of a given RMS (N), held for ``hold`` samples (a
zero-order hold at fs / hold), which makes it white up to about fs / (2 hold) Hz: the
band-limited excitation (its spectrum has the sinc^2 shape of the hold, with nulls at
multiples of fs / hold). The random stream is consumed in time order, so the forces do
not depend on how the run is split into blocks.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from ..solver.model import DiskModel

FloatArray = npt.NDArray[np.float64]

#: Golden angle (rad): successive excitation points turn by it, so no mode's nodal
#: diameters can hide them all.
GOLDEN_ANGLE_RAD = math.pi * (3.0 - math.sqrt(5.0))
#: Excitation points lie between these fractions of the way from the hole to the rim.
EXCITATION_SPAN = (0.45, 0.95)


def excitation_points(model: DiskModel, count: int) -> list[tuple[float, float]]:
    """Fixed turbulence force points (r_m, theta_rad) spread over the outer disk.

    Radii step through ``EXCITATION_SPAN`` of (a, b) by a low-discrepancy sequence,
    angles by the golden angle (offset 0.3 rad). They depend on the model only.
    """
    a, b = model.geometry.inner_radius_m, model.geometry.outer_radius_m
    lo, hi = EXCITATION_SPAN
    out = []
    for i in range(count):
        frac = ((i + 0.5) * 0.6180339887498949) % 1.0
        r = a + (b - a) * (lo + (hi - lo) * frac)
        out.append((r, 0.3 + i * GOLDEN_ANGLE_RAD))
    return out


class HeldNoise:
    """Gaussian white noise on several channels, one value per hold interval.

    Parameters
    ----------
    rng : numpy.random.Generator
        The stream (owned: nothing else should draw from it).
    channels : int

    Values are drawn in time order (all channels of one hold, then the next), so the
    sequence does not depend on how many are taken at a time.
    """

    def __init__(self, rng: np.random.Generator, channels: int) -> None:
        self._rng = rng
        self._channels = channels

    def take(self, count: int, rms: FloatArray) -> FloatArray:
        """The next ``count`` values, shape (count, channels), channel c scaled by rms[c]."""
        out = self._rng.standard_normal((count, self._channels))
        out *= rms
        return out
