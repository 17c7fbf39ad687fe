"""Flutter and divergence zones: speed intervals where an eigenvalue has sigma > 0.

Zones are first seen on the sweep grid, linked from speed to speed by the frequency of
the unstable eigenvalue (so two overlapping zones of different mode pairs stay apart),
then their edges are located by bisection to ``edge_tolerance_rpm``. Between two stable
grid speeds, a crossing of branches of opposite Krein energy sign (where a zone narrower
than the grid step could hide) is scanned on a finer sub-grid.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import brentq

from .eigen import (
    ModeSet,
    eigenvalues,
    mode_shares,
    next_label,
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
    start_frequency_hz: float = float("nan")
    end_frequency_hz: float = float("nan")

    @property
    def width_rpm(self) -> float:
        return self.end_rpm - self.start_rpm

    def frequency_at(self, rpm: float) -> float:
        """The unstable eigenvalue's frequency (Hz) at ``rpm`` inside the zone: piecewise
        linear through the start, peak and end (clamped outside)."""
        xs = [self.start_rpm, self.peak_rpm, self.end_rpm]
        fs = [self.start_frequency_hz, self.frequency_hz, self.end_frequency_hz]
        pts = [(x, f) for x, f in zip(xs, fs, strict=True) if f == f]
        pts.sort()
        return float(np.interp(rpm, [p[0] for p in pts], [p[1] for p in pts]))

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
            "start_frequency_hz": self.start_frequency_hz,
            "end_frequency_hz": self.end_frequency_hz,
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
            start_frequency_hz=float(d.get("start_frequency_hz", d["frequency_hz"])),
            end_frequency_hz=float(d.get("end_frequency_hz", d["frequency_hz"])),
        )


@dataclass(frozen=True)
class ZoneOptions:
    """Tolerances of the zone search.

    growth_tolerance_1_s: sigma above this is unstable (1/s); the undamped model's
        round-off is ~1e-11 1/s.
    edge_tolerance_rpm: zone edges are bracketed to this width.
    subgrid: extra points around each crossing of opposite-energy branches.
    """

    growth_tolerance_1_s: float = 1e-6
    edge_tolerance_rpm: float = 0.1
    subgrid: int = 2


class _Probe:
    """Cached eigenvalue evaluations at speeds in rpm (physical, non-zero eigenvalues)."""

    def __init__(self, system: DiskSystem, opts: ZoneOptions) -> None:
        self.system, self.opts = system, opts
        self.tol0 = zero_mode_tolerance(system)
        self.evaluations = 0
        self._all: dict[float, npt.NDArray[np.complex128]] = {}

    def all(self, rpm: float) -> npt.NDArray[np.complex128]:
        if rpm not in self._all:
            lam = eigenvalues(self.system, rad_s_from_rpm(rpm))
            self.evaluations += 1
            lam = lam[physical_eigenvalues(lam, self.tol0)]
            self._all[rpm] = lam[np.abs(lam) > self.tol0]
        return self._all[rpm]

    def unstable(self, rpm: float) -> npt.NDArray[np.complex128]:
        lam = self.all(rpm)
        return lam[lam.real > self.opts.growth_tolerance_1_s]

    def from_modeset(self, ms: ModeSet) -> None:
        self._all[ms.speed_rpm] = ms.eigenvalues[~ms.zero_mode]

    def continuation(self, rpm: float, f_hz: float) -> complex:
        """The eigenvalue at ``rpm`` nearest in frequency to ``f_hz`` (the branch's
        continuation), stable or not."""
        lam = self.all(rpm)
        return complex(lam[_nearest(lam, f_hz)])

    def growth_along(self, x0: float, f0: float, x1: float, f1: float) -> Callable[[float], float]:
        """Signed growth (minus the tolerance) of the branch running from (x0, f0) to
        (x1, f1), followed by linear interpolation of its frequency."""

        def g(x: float) -> float:
            f = f0 + (f1 - f0) * (x - x0) / (x1 - x0) if x1 != x0 else f0
            return self.continuation(x, f).real - self.opts.growth_tolerance_1_s

        return g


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


def _nearest(lam: npt.NDArray[np.complex128], f_hz: float, exclude: set[int] | None = None) -> int:
    """Index of the eigenvalue continuing a branch at frequency ``f_hz``: among those about
    as near in frequency as the nearest (a flutter pair shares its frequency, +-sigma),
    the least stable. -1 if none."""
    d = np.abs(lam.imag / (2 * np.pi) - f_hz)
    if exclude:
        d[list(exclude)] = np.inf
    if d.size == 0 or not np.isfinite(np.min(d)):
        return -1
    close = d <= 1.5 * np.min(d) + 0.3
    return int(np.argmax(np.where(close, lam.real, -np.inf)))


@dataclass
class _Chain:
    """Unstable eigenvalues of one zone at consecutive speeds, and the stable continuation
    of its branch just after it (``after``: rpm and frequency in Hz)."""

    speeds: list[float]
    lams: list[complex]
    after: tuple[float, float] | None = None

    def freq(self, i: int) -> float:
        return self.lams[i].imag / (2 * np.pi)

    def slope(self, end: int) -> float:
        """d f / d rpm at the start (end = 0) or the end (end = -1) of the chain."""
        if len(self.speeds) < 2:
            return 0.0
        i, k = (0, 1) if end == 0 else (-2, -1)
        return (self.freq(k) - self.freq(i)) / (self.speeds[k] - self.speeds[i])

    def expected(self, rpm: float) -> float:
        """Frequency (Hz) expected at ``rpm`` past the chain's end (linear extrapolation)."""
        return self.freq(-1) + self.slope(-1) * (rpm - self.speeds[-1])


def _chains(grid: Sequence[float], probe: _Probe) -> list[_Chain]:
    """Follow unstable eigenvalues from speed to speed: a chain (zone) continues while the
    eigenvalue nearest the extrapolated frequency (its branch) stays unstable."""
    chains: list[_Chain] = []
    open_chains: list[_Chain] = []
    tol = probe.opts.growth_tolerance_1_s
    for rpm in grid:
        lam = probe.all(rpm)
        f = lam.imag / (2 * np.pi)
        still_open = []
        used: set[int] = set()
        for ch in open_chains:
            j = _nearest(lam, ch.expected(rpm), exclude=used)
            if j >= 0 and lam[j].real > tol:
                used.add(j)
                ch.speeds.append(rpm)
                ch.lams.append(complex(lam[j]))
                still_open.append(ch)
            else:
                ch.after = (rpm, float(f[j]) if j >= 0 else ch.expected(rpm))
        for new in np.flatnonzero(lam.real > tol).tolist():
            if new not in used:
                ch = _Chain([rpm], [complex(lam[new])])
                chains.append(ch)
                still_open.append(ch)
        open_chains = still_open
    return chains


def _opposite_energy_crossings(
    sets: Sequence[ModeSet], branches_idx: list[list[int]]
) -> list[float]:
    """Speeds (rpm) where branches of opposite Krein energy sign cross between two grid
    speeds, by linear interpolation of their frequency difference: where a zone narrower
    than the grid step would sit."""
    paths = np.array(branches_idx, dtype=int)  # [branch, k]
    out: list[float] = []
    for k in range(len(sets) - 1):
        a, b = sets[k], sets[k + 1]
        both = (paths[:, k] >= 0) & (paths[:, k + 1] >= 0)
        i0, i1 = paths[both, k], paths[both, k + 1]
        e0, e1 = a.energy[i0], b.energy[i1]
        keep = (e0 != 0) & (e0 == e1)
        if not np.any(keep):
            continue
        e = e0[keep]
        f0 = a.eigenvalues[i0[keep]].imag
        f1 = b.eigenvalues[i1[keep]].imag
        d0 = f0[:, None] - f0[None, :]
        d1 = f1[:, None] - f1[None, :]
        hit = (e[:, None] > e[None, :]) & (d0 * d1 < 0)
        x0, x1 = a.speed_rpm, b.speed_rpm
        for i, j in zip(*np.nonzero(hit), strict=True):
            t = d0[i, j] / (d0[i, j] - d1[i, j])
            out.append(x0 + t * (x1 - x0))
    return out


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
    # Where a zone narrower than the grid step could hide between stable grid points: at
    # each crossing of opposite-energy branches, and a few points around it.
    extra: list[float] = []
    step = (grid[-1] - grid[0]) / max(len(grid) - 1, 1)
    for x in _opposite_energy_crossings(sets, paths):
        offsets = np.linspace(-0.5, 0.5, opts.subgrid) * step / 4 if opts.subgrid > 1 else [0.0]
        extra.extend(float(np.clip(x + o, grid[0], grid[-1])) for o in (0.0, *offsets))
    extra.extend(_divergence_candidates(system, critical_rpm))
    # Above the first critical speed (below it every stiffness direction is positive and
    # nothing can flutter), also look between every two stable grid speeds: a zone wider
    # than half a grid step cannot be missed even where the crossing went unseen.
    first = min(critical_rpm, default=math.inf)
    for a, b in itertools.pairwise(grid):
        if b > first and probe.unstable(a).size == 0 and probe.unstable(b).size == 0:
            extra.append(0.5 * (a + b))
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
    open_start = i0 == 0
    open_end = i1 == len(speeds) - 1
    start, end = speeds[i0], speeds[i1]
    if not open_start:
        x_before = speeds[i0 - 1]
        guess = ch.freq(0) + ch.slope(0) * (x_before - speeds[i0])
        f_before = probe.continuation(x_before, guess).imag / (2 * np.pi)
        g = probe.growth_along(x_before, f_before, speeds[i0], ch.freq(0))
        start = _edge(g, x_before, speeds[i0], opts.edge_tolerance_rpm)
    if not open_end:
        x_after, f_after = ch.after if ch.after is not None else (speeds[i1 + 1], ch.freq(-1))
        g = probe.growth_along(x_after, f_after, speeds[i1], ch.freq(-1))
        end = _edge(g, x_after, speeds[i1], opts.edge_tolerance_rpm)
    f0 = ch.freq(0)
    # Peak growth: the chain's samples plus a few points inside narrow zones.
    cand = list(zip(ch.speeds, ch.lams, strict=True))
    if len(cand) < 4:
        for x in np.linspace(start, end, 5)[1:-1]:
            f = f0 + ch.slope(0) * (float(x) - ch.speeds[0])
            cand.append((float(x), probe.continuation(float(x), f)))
    peak_rpm, peak = max(cand, key=lambda c: c[1].real)
    modes = _meeting_modes(probe.system, sets, end if open_start else start, f0, open_start)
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
        start_frequency_hz=abs(ch.freq(0)),
        end_frequency_hz=abs(ch.freq(-1)),
    )


def _meeting_modes(
    system: DiskSystem, sets: Sequence[ModeSet], edge_rpm: float, f_hz: float, after: bool
) -> tuple[str, ...]:
    """Labels of the two eigenvalues nearest ``f_hz`` at the labelled grid speed just
    outside the zone edge (before it, or after it when ``after``): there the two modes
    are still apart; at the edge itself their eigenvectors coalesce.

    Two strongly guided mixtures can read as the same mode; then the one carrying less of
    that mode is named by its next strongest one (a zone is where two modes meet).
    """
    grid = np.array([ms.speed_rpm for ms in sets])
    outside = np.flatnonzero(grid > edge_rpm) if after else np.flatnonzero(grid < edge_rpm)
    if outside.size == 0:
        return ()
    ms = sets[int(outside[0] if after else outside[-1])]
    idx = np.flatnonzero(~ms.zero_mode)
    order = [int(j) for j in idx[np.argsort(np.abs(ms.freq_hz[idx] - f_hz))[:2]]]
    labels = {j: ms.labels()[j] for j in order}
    if len(order) == 2 and labels[order[0]] == labels[order[1]]:
        a, b = order
        key = int(ms.n[a]) * (int(system.dofs.s.max()) + 1) + int(ms.s[a])
        share = mode_shares(system, ms.vectors[:, order])[key]
        weaker = b if share[1] < share[0] else a
        labels[weaker] = next_label(ms, system, weaker)
    return tuple(sorted(labels.values()))
