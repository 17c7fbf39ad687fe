"""Flutter and divergence zones: speed intervals where an eigenvalue has sigma > 0.

Zones are first seen on the sweep grid, linked from speed to speed by the frequency of
the unstable eigenvalue (so two overlapping zones of different mode pairs stay apart),
then their edges are located by bisection to ``edge_tolerance_rpm``. Between two stable
grid speeds, a crossing of branches of opposite Krein energy sign (where a zone narrower
than the grid step could hide) is scanned on a finer sub-grid.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import brentq

from .eigen import (
    ModeSet,
    eigenvalues,
    physical_eigenvalues,
    rad_s_from_rpm,
    zero_mode_tolerance,
)
from .system import DiskSystem

FloatArray = npt.NDArray[np.float64]

FLUTTER = "flutter"
DIVERGENCE = "divergence"


@dataclass(frozen=True)
class Zone:
    """An instability zone.

    ``modes`` are the labels of the two branches that meet (seen just outside the start
    edge); ``frequency_hz`` and ``max_growth_rate_1_s`` are taken at ``peak_rpm``.
    ``open_start`` / ``open_end`` mark edges that are the ends of the searched range.
    """

    kind: str
    start_rpm: float
    end_rpm: float
    modes: tuple[str, ...]
    frequency_hz: float
    max_growth_rate_1_s: float
    peak_rpm: float
    open_start: bool = False
    open_end: bool = False

    @property
    def width_rpm(self) -> float:
        return self.end_rpm - self.start_rpm

    def contains(self, rpm: float) -> bool:
        return self.start_rpm <= rpm <= self.end_rpm

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "start_rpm": self.start_rpm,
            "end_rpm": self.end_rpm,
            "modes": list(self.modes),
            "frequency_hz": self.frequency_hz,
            "max_growth_rate_1_s": self.max_growth_rate_1_s,
            "peak_rpm": self.peak_rpm,
            "open_start": self.open_start,
            "open_end": self.open_end,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Zone:
        return cls(
            kind=str(d["kind"]),
            start_rpm=float(d["start_rpm"]),
            end_rpm=float(d["end_rpm"]),
            modes=tuple(str(m) for m in d["modes"]),
            frequency_hz=float(d["frequency_hz"]),
            max_growth_rate_1_s=float(d["max_growth_rate_1_s"]),
            peak_rpm=float(d["peak_rpm"]),
            open_start=bool(d.get("open_start", False)),
            open_end=bool(d.get("open_end", False)),
        )


@dataclass(frozen=True)
class ZoneOptions:
    """Tolerances of the zone search.

    growth_tolerance_1_s: sigma above this is unstable (1/s); the undamped model's
        round-off is ~1e-11 1/s.
    edge_tolerance_rpm: zone edges are bracketed to this width.
    frequency_link_hz: unstable eigenvalues on neighbouring speeds closer than
        max(this, 25 %) in frequency belong to the same zone.
    subgrid: points of the finer scan where opposite-energy branches cross.
    """

    growth_tolerance_1_s: float = 1e-6
    edge_tolerance_rpm: float = 0.05
    frequency_link_hz: float = 3.0
    subgrid: int = 6


class _Probe:
    """Cached eigenvalue evaluations: unstable (sigma, freq) pairs at a speed in rpm."""

    def __init__(self, system: DiskSystem, opts: ZoneOptions) -> None:
        self.system, self.opts = system, opts
        self.tol0 = zero_mode_tolerance(system)
        self.evaluations = 0
        self._cache: dict[float, npt.NDArray[np.complex128]] = {}
        self._all: dict[float, npt.NDArray[np.complex128]] = {}

    def unstable(self, rpm: float) -> npt.NDArray[np.complex128]:
        if rpm not in self._cache:
            lam = eigenvalues(self.system, rad_s_from_rpm(rpm))
            self.evaluations += 1
            lam = lam[physical_eigenvalues(lam, self.tol0)]
            self._all[rpm] = lam[np.abs(lam) > self.tol0]
            lam = lam[(lam.real > self.opts.growth_tolerance_1_s) & (np.abs(lam) > self.tol0)]
            self._cache[rpm] = lam
        return self._cache[rpm]

    def from_modeset(self, ms: ModeSet) -> None:
        lam = ms.eigenvalues[~ms.zero_mode]
        self._all[ms.speed_rpm] = lam
        self._cache[ms.speed_rpm] = lam[lam.real > self.opts.growth_tolerance_1_s]

    def growth_near(self, rpm: float, f_hz: float) -> float:
        """Signed growth rate above the tolerance of the eigenvalue linked to ``f_hz``.

        Positive when the zone is present at ``rpm``; otherwise the (negative) margin of
        the nearest-in-frequency eigenvalue, or -tolerance.
        """
        lam = self.near(rpm, f_hz)
        if lam is not None:
            return lam.real - self.opts.growth_tolerance_1_s
        allv = self._all.get(rpm)
        if allv is None or allv.size == 0:
            return -self.opts.growth_tolerance_1_s
        j = int(np.argmin(np.abs(allv.imag / (2 * np.pi) - f_hz)))
        return min(float(allv[j].real), 0.0) - self.opts.growth_tolerance_1_s

    def near(self, rpm: float, f_hz: float) -> complex | None:
        """The unstable eigenvalue at ``rpm`` linked to frequency ``f_hz``, if any."""
        lam = self.unstable(rpm)
        if lam.size == 0:
            return None
        f = lam.imag / (2 * np.pi)
        d = np.abs(f - f_hz)
        j = int(np.argmin(d))
        link = max(self.opts.frequency_link_hz, 0.25 * abs(f_hz))
        return complex(lam[j]) if d[j] <= link else None


def _edge(growth: Callable[[float], float], lo: float, hi: float, tol: float) -> float:
    """Zone edge between ``lo`` (stable, growth < 0) and ``hi`` (unstable, growth > 0).

    Brent's method on the signed growth rate: it stays bracketed (so it is never worse
    than bisection) and converges superlinearly where the growth rate crosses zero
    smoothly (damped models). If ``lo`` is not clearly stable for this zone (another
    zone's eigenvalue at a nearby frequency), the grid point ``hi`` is returned.
    """
    g_lo, g_hi = growth(lo), growth(hi)
    if not (g_lo < 0 < g_hi):
        return hi
    return float(brentq(growth, lo, hi, xtol=tol, rtol=1e-12))


@dataclass
class _Chain:
    speeds: list[float]
    lams: list[complex]


def _chains(grid: Sequence[float], probe: _Probe) -> list[_Chain]:
    chains: list[_Chain] = []
    open_chains: list[_Chain] = []
    for rpm in grid:
        lam = probe.unstable(rpm)
        still_open = []
        used = set()
        for ch in open_chains:
            f_prev = ch.lams[-1].imag / (2 * np.pi)
            best = None
            for j, lv in enumerate(lam):
                if j in used:
                    continue
                df = abs(lv.imag / (2 * np.pi) - f_prev)
                if df <= max(probe.opts.frequency_link_hz, 0.25 * abs(f_prev)) and (
                    best is None or df < best[0]
                ):
                    best = (df, j)
            if best is not None:
                used.add(best[1])
                ch.speeds.append(rpm)
                ch.lams.append(complex(lam[best[1]]))
                still_open.append(ch)
        for j, lv in enumerate(lam):
            if j not in used:
                ch = _Chain([rpm], [complex(lv)])
                chains.append(ch)
                still_open.append(ch)
        open_chains = still_open
    return chains


def _opposite_energy_crossings(sets: Sequence[ModeSet], branches_idx: list[list[int]]) -> list[int]:
    """Grid intervals k (between k and k+1) where opposite-energy branches swap order."""
    out = set()
    for k in range(len(sets) - 1):
        a, b = sets[k], sets[k + 1]
        pairs = [(p[k], p[k + 1]) for p in branches_idx if p[k] >= 0 and p[k + 1] >= 0]
        for i, (i0, i1) in enumerate(pairs):
            if a.energy[i0] == 0 or a.energy[i0] != b.energy[i1]:
                continue
            for j0, j1 in pairs[i + 1 :]:
                if a.energy[j0] == 0 or a.energy[j0] != b.energy[j1]:
                    continue
                if a.energy[i0] == a.energy[j0]:
                    continue
                d0 = a.eigenvalues[i0].imag - a.eigenvalues[j0].imag
                d1 = b.eigenvalues[i1].imag - b.eigenvalues[j1].imag
                if d0 * d1 < 0:
                    out.add(k)
    return sorted(out)


def _divergence_candidates(system: DiskSystem, critical_rpm: Sequence[float]) -> list[float]:
    """Speeds inside intervals between consecutive critical speeds where det K(Omega) < 0.

    A negative stiffness determinant means an odd number of negative stiffness directions,
    which gyroscopic coupling cannot stabilise (Kelvin-Tait-Chetaev): the characteristic
    polynomial det(lambda^2 I + lambda C + K) is negative at 0 and positive at infinity,
    so a real positive eigenvalue (divergence) exists there, damped or not.
    """
    out = []
    crit = sorted(set(round(c, 6) for c in critical_rpm))
    for lo, hi in itertools.pairwise(crit):
        mid = 0.5 * (lo + hi)
        sign, _ = np.linalg.slogdet(system.stiffness(rad_s_from_rpm(mid)))
        if sign < 0:
            out.extend([lo + 0.25 * (hi - lo), mid, lo + 0.75 * (hi - lo)])
    return out


def find_zones(
    system: DiskSystem,
    sets: Sequence[ModeSet],
    paths: list[list[int]],
    critical_rpm: Sequence[float] = (),
    opts: ZoneOptions | None = None,
) -> tuple[list[Zone], int]:
    """Instability zones over the speed range of ``sets`` (a sweep grid in rpm).

    ``critical_rpm``: the guided critical speeds, where divergence zones may open.

    Returns the zones sorted by start speed and the number of extra eigenvalue solves.
    """
    opts = opts or ZoneOptions()
    probe = _Probe(system, opts)
    for ms in sets:
        probe.from_modeset(ms)
    grid = [ms.speed_rpm for ms in sets]
    # Sub-grid scans where a narrow zone could hide between stable grid points.
    extra: list[float] = []
    for k in _opposite_energy_crossings(sets, paths):
        if probe.unstable(grid[k]).size == 0 and probe.unstable(grid[k + 1]).size == 0:
            extra.extend(np.linspace(grid[k], grid[k + 1], opts.subgrid + 2)[1:-1].tolist())
    extra.extend(_divergence_candidates(system, critical_rpm))
    speeds = sorted(set(grid) | set(extra))
    zones = []
    for ch in _chains(speeds, probe):
        zones.append(_refine(ch, speeds, sets, probe, opts))
    zones.sort(key=lambda z: z.start_rpm)
    return zones, probe.evaluations


def _refine(
    ch: _Chain, speeds: list[float], sets: Sequence[ModeSet], probe: _Probe, opts: ZoneOptions
) -> Zone:
    i0 = speeds.index(ch.speeds[0])
    i1 = speeds.index(ch.speeds[-1])
    f0 = ch.lams[0].imag / (2 * np.pi)
    f1 = ch.lams[-1].imag / (2 * np.pi)
    open_start = i0 == 0
    open_end = i1 == len(speeds) - 1
    start = (
        speeds[0]
        if open_start
        else _edge(
            lambda x: probe.growth_near(x, f0), speeds[i0 - 1], speeds[i0], opts.edge_tolerance_rpm
        )
    )
    end = (
        speeds[-1]
        if open_end
        else _edge(
            lambda x: probe.growth_near(x, f1), speeds[i1 + 1], speeds[i1], opts.edge_tolerance_rpm
        )
    )
    # Peak growth: the chain's samples plus a few points inside narrow zones.
    cand = list(zip(ch.speeds, ch.lams, strict=True))
    if len(cand) < 4:
        for x in np.linspace(start, end, 5)[1:-1]:
            lam = probe.near(float(x), f0)
            if lam is not None:
                cand.append((float(x), lam))
    peak_rpm, peak = max(cand, key=lambda c: c[1].real)
    modes = _meeting_modes(sets, end if open_start else start, f0, open_start)
    kind = DIVERGENCE if abs(peak.imag) <= probe.tol0 else FLUTTER
    return Zone(
        kind=kind,
        start_rpm=float(start),
        end_rpm=float(end),
        modes=modes,
        frequency_hz=float(abs(peak.imag) / (2 * np.pi)),
        max_growth_rate_1_s=float(peak.real),
        peak_rpm=float(peak_rpm),
        open_start=open_start,
        open_end=open_end,
    )


def _meeting_modes(
    sets: Sequence[ModeSet], edge_rpm: float, f_hz: float, after: bool
) -> tuple[str, ...]:
    """Labels of the two eigenvalues nearest ``f_hz`` at the labelled grid speed just
    outside the zone edge (before it, or after it when ``after``): there the two modes
    are still apart; at the edge itself their eigenvectors coalesce."""
    grid = np.array([ms.speed_rpm for ms in sets])
    outside = np.flatnonzero(grid > edge_rpm) if after else np.flatnonzero(grid < edge_rpm)
    if outside.size == 0:
        return ()
    ms = sets[int(outside[0] if after else outside[-1])]
    idx = np.flatnonzero(~ms.zero_mode)
    order = idx[np.argsort(np.abs(ms.freq_hz[idx] - f_hz))[:2]]
    labels = ms.labels()
    return tuple(sorted(labels[j] for j in order))
