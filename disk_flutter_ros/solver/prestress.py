"""Residual and thermal in-plane stresses of a real saw: axisymmetric eigenstrains.

A saw's stiffness is set by its whole in-plane stress state (Szymani & Mote 1974):
rotation and edge loads (:mod:`.stress`), and the stresses that cannot be computed from the
running conditions alone: the rim running hotter than the eye (thermal strain alpha T(r)),
and roll-tensioning (the plastic stretch of rolled bands). Both are in-plane, isotropic,
axisymmetric eigenstrains e*(r). In the free-free annulus (plane stress, sigma_r = 0 at
r = a and r = b) they give (Timoshenko & Goodier, thermal stresses in a thin disk, with
alpha T replaced by the total eigenstrain)

    sigma_r     = E [ (r^2 - a^2) / ((b^2 - a^2) r^2) I(b) - I(r) / r^2 ],
    sigma_theta = E [ (r^2 + a^2) / ((b^2 - a^2) r^2) I(b) + I(r) / r^2 - e*(r) ],
    I(r)        = int_a^r e*(s) s ds.

The field is self-equilibrated (no net edge load), so unlike dead edge tractions it gives
the rigid translation and tilt no stiffness. A uniform eigenstrain gives no stress at all.

Disk-file sections (keys are a contract)::

    [thermal]
    expansion_coefficient_1_k = 1.2e-5
    radii_m = [0.075, 0.2, 0.28]          # increasing, inside the plate
    temperature_rise_k = [0.0, 3.0, 20.0]  # piecewise linear in r, constant beyond the ends
    [[tensioning]]                          # any number of rolled bands
    radius_m = 0.2
    width_m = 0.03
    eigenstrain = 3.0e-4                    # isotropic in-plane, uniform over the band
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError
from .checks import number as _finite

FloatArray = npt.NDArray[np.float64]

#: Steel's linear expansion coefficient (1/K), the default of [thermal].
STEEL_EXPANSION_1_K = 1.2e-5


@dataclass(frozen=True)
class Thermal:
    """A radial temperature rise profile (K above the stress-free state), piecewise linear
    in r through ``(radii_m, temperature_rise_k)`` and constant beyond its ends."""

    radii_m: tuple[float, ...]
    temperature_rise_k: tuple[float, ...]
    expansion_coefficient_1_k: float = STEEL_EXPANSION_1_K
    _path: str = field(default="thermal.", repr=False, compare=False)

    def __post_init__(self) -> None:
        p = self._path
        for name in ("radii_m", "temperature_rise_k"):
            v = getattr(self, name)
            if not isinstance(v, tuple | list) or not v:
                raise ConfigError(p + name, v, "must be a non-empty list of numbers")
            object.__setattr__(
                self, name, tuple(_finite(f"{p}{name}[{i}]", x) for i, x in enumerate(v))
            )
        if len(self.radii_m) != len(self.temperature_rise_k):
            raise ConfigError(
                p + "temperature_rise_k",
                list(self.temperature_rise_k),
                f"must have one value per radius ({len(self.radii_m)} radii)",
            )
        if any(r1 <= r0 for r0, r1 in zip(self.radii_m, self.radii_m[1:], strict=False)):
            raise ConfigError(p + "radii_m", list(self.radii_m), "must be increasing")
        if any(abs(t) > 500.0 for t in self.temperature_rise_k):
            raise ConfigError(
                p + "temperature_rise_k", list(self.temperature_rise_k), "must be within +-500 K"
            )
        alpha = _finite(p + "expansion_coefficient_1_k", self.expansion_coefficient_1_k)
        if not 0 < alpha < 1e-3:
            raise ConfigError(p + "expansion_coefficient_1_k", alpha, "must be in (0, 1e-3) 1/K")

    def temperature_k(self, r: npt.ArrayLike) -> FloatArray:
        """Temperature rise (K) at radii ``r`` (m)."""
        return np.interp(np.asarray(r, dtype=float), self.radii_m, self.temperature_rise_k)

    def scaled(self, factor: float) -> Thermal:
        """The same profile shape with every temperature times ``factor``."""
        return Thermal(
            self.radii_m,
            tuple(factor * t for t in self.temperature_rise_k),
            self.expansion_coefficient_1_k,
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "expansion_coefficient_1_k": self.expansion_coefficient_1_k,
            "radii_m": list(self.radii_m),
            "temperature_rise_k": list(self.temperature_rise_k),
        }


@dataclass(frozen=True)
class TensioningBand:
    """A roll-tensioned band: uniform isotropic in-plane eigenstrain over
    ``radius_m +- width_m / 2`` (the plastic stretch the rolls left)."""

    radius_m: float
    width_m: float
    eigenstrain: float
    _path: str = field(default="tensioning[0].", repr=False, compare=False)

    def __post_init__(self) -> None:
        p = self._path
        r = _finite(p + "radius_m", self.radius_m)
        w = _finite(p + "width_m", self.width_m)
        e = _finite(p + "eigenstrain", self.eigenstrain)
        if not w > 0:
            raise ConfigError(p + "width_m", w, "must be > 0")
        if not r > 0:
            raise ConfigError(p + "radius_m", r, "must be > 0")
        if not abs(e) <= 1e-2:
            raise ConfigError(p + "eigenstrain", e, "must be within +-1e-2 (plastic stretch)")

    def to_dict(self) -> dict[str, Any]:
        return {"radius_m": self.radius_m, "width_m": self.width_m, "eigenstrain": self.eigenstrain}


def thermal_from_dict(data: object, path: str = "thermal.") -> Thermal:
    """Validate a ``[thermal]`` table (unknown and missing keys named)."""
    if not isinstance(data, Mapping):
        raise ConfigError(path.rstrip("."), data, "must be a table of key = value")
    known = ("expansion_coefficient_1_k", "radii_m", "temperature_rise_k")
    for key in data:
        if key not in known:
            raise ConfigError(f"{path}{key}", data[key], f"unknown key (known: {', '.join(known)})")
    for key in ("radii_m", "temperature_rise_k"):
        if key not in data:
            raise ConfigError(f"{path}{key}", None, "missing")
    return Thermal(
        radii_m=data["radii_m"],
        temperature_rise_k=data["temperature_rise_k"],
        expansion_coefficient_1_k=data.get("expansion_coefficient_1_k", STEEL_EXPANSION_1_K),
        _path=path,
    )


def bands_from_list(data: object) -> tuple[TensioningBand, ...]:
    """Validate the ``[[tensioning]]`` tables."""
    if not isinstance(data, list | tuple):
        raise ConfigError("tensioning", data, "must be a list of [[tensioning]] tables")
    out = []
    known = ("radius_m", "width_m", "eigenstrain")
    for i, band in enumerate(data):
        path = f"tensioning[{i}]."
        if not isinstance(band, Mapping):
            raise ConfigError(path.rstrip("."), band, "must be a table of key = value")
        for key in band:
            if key not in known:
                raise ConfigError(
                    f"{path}{key}", band[key], f"unknown key (known: {', '.join(known)})"
                )
        for key in known:
            if key not in band:
                raise ConfigError(f"{path}{key}", None, "missing")
        out.append(TensioningBand(band["radius_m"], band["width_m"], band["eigenstrain"], path))
    return tuple(out)


def _segments(
    a: float, b: float, thermal: Thermal | None, bands: Sequence[TensioningBand]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Knots k_0 = a < ... < k_m = b, and the eigenstrain e(s) = p_i + q_i s on each
    segment (k_i, k_i+1): linear in s, as the temperature is piecewise linear between its
    radii and a band is uniform between its edges."""
    knots = {a, b}
    if thermal is not None:
        knots |= {r for r in thermal.radii_m if a < r < b}
    for band in bands:
        knots |= {e for e in (band.radius_m - band.width_m / 2, band.radius_m + band.width_m / 2)}
    k = np.array(sorted(x for x in knots if a <= x <= b))
    lo, hi = k[:-1], k[1:]
    mid = 0.5 * (lo + hi)
    q = np.zeros(mid.size)
    p = np.zeros(mid.size)
    if thermal is not None:
        alpha = thermal.expansion_coefficient_1_k
        t0, t1 = thermal.temperature_k(lo), thermal.temperature_k(hi)
        q = alpha * (t1 - t0) / (hi - lo)
        p = alpha * t0 - q * lo
    for band in bands:
        inside = np.abs(mid - band.radius_m) < band.width_m / 2
        p = p + np.where(inside, band.eigenstrain, 0.0)
    return k, p, q


def knots(
    a: float, b: float, thermal: Thermal | None, bands: Sequence[TensioningBand]
) -> FloatArray:
    """Radii a = k_0 < ... < k_m = b where the eigenstrain's slope or value jumps: within
    each segment the stresses are smooth (integrate them segment by segment)."""
    return _segments(a, b, thermal, bands)[0]


def eigenstrain(
    r: npt.ArrayLike,
    a: float,
    b: float,
    thermal: Thermal | None,
    bands: Sequence[TensioningBand] = (),
) -> FloatArray:
    """The total in-plane eigenstrain e*(r) (alpha T(r) plus the bands), dimensionless."""
    r = np.asarray(r, dtype=float)
    k, p, q = _segments(a, b, thermal, bands)
    i = _segment_index(k, r)
    return p[i] + q[i] * r


def _segment_index(k: FloatArray, r: FloatArray) -> npt.NDArray[np.intp]:
    """Index of the segment (k_i, k_i+1) holding each r (the ends clipped to the first and
    last segments)."""
    return np.clip(np.searchsorted(k, r, side="right") - 1, 0, k.size - 2)


def _integral(r: FloatArray, k: FloatArray, p: FloatArray, q: FloatArray) -> FloatArray:
    """I(r) = int_a^r e(s) s ds, exactly for the piecewise-linear e."""

    def antiderivative(i: npt.NDArray[np.intp], x: FloatArray) -> FloatArray:
        return p[i] * x**2 / 2 + q[i] * x**3 / 3

    seg = np.arange(p.size)
    cumulative = np.concatenate(
        ([0.0], np.cumsum(antiderivative(seg, k[1:]) - antiderivative(seg, k[:-1])))
    )
    i = _segment_index(k, r)
    return cumulative[i] + antiderivative(i, r) - antiderivative(i, k[i])


def eigenstrain_stress(
    r: npt.ArrayLike,
    a: float,
    b: float,
    youngs_modulus_pa: float,
    thermal: Thermal | None,
    bands: Sequence[TensioningBand] = (),
) -> tuple[FloatArray, FloatArray]:
    """sigma_r, sigma_theta (Pa, tension > 0) of the free-free annulus with the eigenstrain
    of ``thermal`` and ``bands`` (plane stress; independent of Poisson's ratio)."""
    r = np.asarray(r, dtype=float)
    k, p, q = _segments(a, b, thermal, bands)
    Ir = _integral(r, k, p, q)
    Ib = float(_integral(np.array([b]), k, p, q)[0])
    i = _segment_index(k, r)
    e = p[i] + q[i] * r  # e*(r), from the same segments
    E = youngs_modulus_pa
    sr = E * ((r**2 - a**2) / ((b**2 - a**2) * r**2) * Ib - Ir / r**2)
    st = E * ((r**2 + a**2) / ((b**2 - a**2) * r**2) * Ib + Ir / r**2 - e)
    return sr, st


def hot_rim(a: float, b: float, rise_k: float, points: int = 9) -> Thermal:
    """The default hot-rim shape T = dT ((r - a) / (b - a))^2, sampled for the piecewise
    linear profile at ``points`` radii (the quadratic within 0.4 % of dT at 9 points)."""
    r = np.linspace(a, b, points)
    return Thermal(tuple(r.tolist()), tuple((rise_k * ((r - a) / (b - a)) ** 2).tolist()))


def rim_profile(model: Any, rim_rise_k: float, field: str) -> Thermal:
    """``model``'s temperature profile scaled to a rise of ``rim_rise_k`` (K) at the rim; a
    model without one (or with zero everywhere) gets the default hot-rim shape
    (:func:`hot_rim`). ``field`` names the setting in the error (``--fit``,
    ``parameter``) when the profile has a rise elsewhere but none at the rim to scale."""
    g = model.geometry
    th = model.thermal
    rim = 0.0 if th is None else float(th.temperature_k(g.outer_radius_m))
    if th is not None and rim != 0.0:
        return th.scaled(rim_rise_k / rim)
    if th is not None and any(t != 0.0 for t in th.temperature_rise_k):
        raise ConfigError(
            field, "rim_temperature_rise_k", "the [thermal] profile has no rise at the rim to scale"
        )
    return hot_rim(g.inner_radius_m, g.outer_radius_m, rim_rise_k)
