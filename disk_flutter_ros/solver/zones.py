"""Flutter and divergence zones: speed intervals where an eigenvalue has sigma > 0.

The search is exhaustive on the samples it takes, by construction:

1. Samples: the labelled sweep grid, both sides (+-``edge_tolerance_rpm``/2 or less) of
   every sign change of det K(Omega) (a real eigenvalue passes through zero there, so
   divergence zones open and close only there), and every near-collision of two tracked
   branches of opposite Krein energy sign (flutter of a gyroscopic system can only start
   where such branches meet; a zone narrower than the grid step sits there).
2. Consistency: between two neighbouring samples the unstable eigenvalues must match
   (divergence: any real sigma > tol at both or at neither; flutter: each unstable
   complex eigenvalue continues, in frequency, to one at the other sample). Wherever they
   do not, the change is bracketed on the model's own eigenvalues (safeguarded secant on
   the growth rate, never worse than bisection) to ``edge_tolerance_rpm``, and the two
   sides are checked again. So every change of the unstable set seen by the samples,
   including a change of kind (a real pair turning complex) and a stable gap between two
   zones, ends as a bracket of width <= the tolerance.
3. Zones are the runs of samples with a divergence eigenvalue (``divergence``) or with
   one continued unstable complex eigenvalue (``flutter``); edges are the mid-points of
   the final brackets. The two modes that meet are named by the two branches of opposite
   Krein sign nearest the zone frequency just outside the start edge.
"""

from __future__ import annotations

import bisect
import heapq
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..vocabulary import Wave, ZoneKind, mode_label
from .eigen import (
    ModeSet,
    eigenvalues,
    mode_shares,
    nearby_eigenvalues,
    next_label,
    physical_eigenvalues,
    rad_s_from_rpm,
    zero_mode_tolerance,
)
from .system import DiskSystem

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]


#: Frequency window (Hz) in which an unstable eigenvalue's continuation is sought: this
#: floor plus LINK_DRIFT times the fastest drift of a wave, n_max / 60 Hz per rpm. A
#: continuation that jumps more is a different zone (the link fails and is bisected).
LINK_HZ = 0.15
LINK_DRIFT = 1.0
#: With the branch's own slope known, the extra allowance (share of the fastest drift).
LINK_CURVATURE = 0.05
#: Without a known slope, a continuation within the fastest drift is accepted only over
#: steps up to this (rpm).
LINK_UNKNOWN_RPM = 5.0
#: Two samples with the same unstable eigenvalue are trusted to bound one zone only when
#: at most this far apart (rpm); wider, the middle is sampled (zones of two mode pairs at
#: nearby frequencies, or a stable gap, hide otherwise).
LINK_MAX_RPM = 30.0
#: Opposite-sign branches closer than this fraction of their frequency at a grid speed
#: count as a near-collision (extra samples are placed around it).
NEAR_COLLISION_FRACTION = 0.02
#: Regula-falsi steps (eigenvalue solves) spent following each predicted meeting of
#: opposite-sign branches, and the bracket width (rpm) at which it stops.
CHASE_STEPS = 5
CHASE_WIDTH_RPM = 2.0
#: Predicted meetings closer than this (rpm) are followed once; so are meetings of about
#: the same frequency (within LINK_HZ + SAME_MEETING_HZ) closer than SAME_MEETING_RPM (one
#: meeting seen from the two grid intervals either side of a grid speed).
SEED_MERGE_RPM = 1.0
SAME_MEETING_RPM = 5.0
SAME_MEETING_HZ = 0.5
#: Half-width (rpm) of the extra samples around a near-collision (ZoneOptions.subgrid).
SEED_OFFSET_RPM = 1.0
#: Extra eigenvalue solves the refinement may always spend (see ZoneOptions).
SOLVE_BUDGET_FLOOR = 200
#: A valley of an unstable branch's growth rate is sampled down to this width (rpm).
DIP_WIDTH_RPM = 2.0
#: Golden-section steps (eigenvalue solves) spent looking for the top of the real
#: eigenvalue between two critical speeds (:func:`_hump`), and the width (rpm) at which
#: the look stops.
HUMP_STEPS = 12
HUMP_WIDTH_RPM = 0.5
#: The search looks at the real eigenvalues within this distance (1/s) of zero with a
#: partial solve (a dense one when that shows a divergence or cannot vouch for its disc).
HUMP_RADIUS_1_S = 10.0
#: Real eigenvalues smaller than this fraction of the zero-mode tolerance are free rigid
#: motions (exact zeros within round-off), not the real eigenvalue leaving zero at a root.
HUMP_ZERO_FRACTION = 1e-3
#: Between its samples the search looks at a frequency window with a partial solve
#: (:func:`.eigen.nearby_eigenvalues`); its disc reaches this many times the largest
#: |growth rate| seen in that window at the nearest samples, plus RE_MARGIN_1_S.
RE_MARGIN_FACTOR = 1.5
RE_MARGIN_1_S = 2.0
#: Below this many coordinates a dense solve is cheaper than a partial one (about 1 ms of
#: LAPACK against a few tens of Krylov steps in Python): dense solves only.
PARTIAL_MIN_SIZE = 48


@dataclass(frozen=True)
class Zone:
    """An instability zone.

    ``kind``: ``flutter`` (a complex pair, sigma > 0, frequency > 0) or ``divergence``
    (a real eigenvalue > 0). ``modes`` are the labels of the two branches that meet (seen
    just outside the start edge; of opposite Krein sign for flutter, the backward wave and
    its own reflection at zero frequency for divergence); ``frequency_hz`` and
    ``max_growth_rate_1_s`` are taken at ``peak_rpm``. ``open_start`` / ``open_end`` mark
    edges that are the ends of the searched range.
    """

    kind: ZoneKind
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
            kind=_zone_kind(d["kind"]),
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


def _zone_kind(v: Any) -> ZoneKind:
    """A zone kind read from a file (ValueError naming the value if unknown)."""
    if v not in ZONE_KINDS:
        raise ValueError(f"zone kind = {v!r:.40}: kind must be 'flutter' or 'divergence'")
    return ZoneKind(v)


ZONE_KINDS = frozenset(k.value for k in ZoneKind)


@dataclass(frozen=True)
class ZoneOptions:
    """Tolerances of the zone search.

    growth_tolerance_1_s: sigma above this is unstable (1/s); the undamped model's
        round-off is ~1e-11 1/s.
    edge_tolerance_rpm: zone edges are bracketed to this width.
    subgrid: samples (besides the crossing itself) spread over +-SEED_OFFSET_RPM around
        each near-collision of opposite-sign branches (0 or 1: the crossing alone).
    solve_budget_per_grid_point: the refinement stops after this many extra eigenvalue
        solves per grid speed (plus SOLVE_BUDGET_FLOOR; a strongly buckled disk has
        hundreds of kind changes); the map then warns with the widest bracket left.
    """

    growth_tolerance_1_s: float = 1e-6
    edge_tolerance_rpm: float = 0.1
    subgrid: int = 0
    solve_budget_per_grid_point: int = 20


@dataclass(frozen=True)
class ZoneSearch:
    """Result of :func:`find_zones`.

    ``unresolved_rpm``: widest interval whose two samples still disagree when the solve
    budget ran out (0: every edge is bracketed to the tolerance). ``det_roots_rpm``: speeds
    where det K(Omega) changes sign (a real eigenvalue crosses zero). ``evaluations`` are
    dense solves (every eigenvalue: the samples), ``local_evaluations`` partial ones.
    """

    zones: list[Zone]
    evaluations: int
    unresolved_rpm: float = 0.0
    det_roots_rpm: tuple[float, ...] = ()
    #: Partial eigen-solves (a frequency window between samples), besides ``evaluations``.
    local_evaluations: int = 0


class _Probe:
    """Cached eigenvalue evaluations at speeds in rpm (physical, non-zero eigenvalues)."""

    def __init__(self, system: DiskSystem, opts: ZoneOptions) -> None:
        self.system, self.opts = system, opts
        self.tol0 = zero_mode_tolerance(system)
        self.evaluations = 0
        self.local_evaluations = 0
        self._all: dict[float, ComplexArray] = {}
        self._sorted: list[float] = []
        self.n_max = int(system.dofs.n.max())

    def all(self, rpm: float) -> ComplexArray:
        if rpm not in self._all:
            lam = eigenvalues(self.system, rad_s_from_rpm(rpm))
            self.evaluations += 1
            lam = lam[physical_eigenvalues(lam, self.tol0)]
            self._all[rpm] = lam[np.abs(lam) > self.tol0]
            bisect.insort(self._sorted, rpm)
        return self._all[rpm]

    def near(self, rpm: float, f_hz: float, half_hz: float) -> ComplexArray:
        """The oscillating eigenvalues (omega > 0) within ``half_hz`` of ``f_hz`` at ``rpm``:
        from the sample there if there is one, else from a partial solve around the window
        (a dense solve, kept as a sample, if the partial one cannot vouch for the window, or
        for a small system).

        Only the search's own steps between samples use this; the samples, on which the
        zones are built and checked, are always dense solves.
        """
        if rpm in self._all or self.system.size < PARTIAL_MIN_SIZE:
            lam = self.all(rpm)
        else:
            margin = RE_MARGIN_FACTOR * self._growth_scale(rpm, f_hz, half_hz) + RE_MARGIN_1_S
            radius = math.hypot(2 * np.pi * half_hz, margin)
            got = nearby_eigenvalues(self.system, rad_s_from_rpm(rpm), 2j * np.pi * f_hz, radius)
            self.local_evaluations += 1
            lam = got.eigenvalues if got.complete else self.all(rpm)
        f = lam.imag / (2 * np.pi)
        return lam[(lam.imag > self.tol0) & (np.abs(f - f_hz) <= half_hz)]

    def _growth_scale(self, rpm: float, f_hz: float, half_hz: float) -> float:
        """Largest |sigma| of the oscillating eigenvalues in the window at the samples
        next to ``rpm`` (1/s)."""
        i = bisect.bisect_left(self._sorted, rpm)
        out = 0.0
        for k in (i - 1, i):
            if 0 <= k < len(self._sorted):
                lam = self._all[self._sorted[k]]
                f = lam.imag / (2 * np.pi)
                sel = (lam.imag > self.tol0) & (np.abs(f - f_hz) <= 2 * half_hz + LINK_HZ)
                out = max(out, float(np.max(np.abs(lam.real[sel]), initial=0.0)))
        return out

    def flutter_growth_local(self, rpm: float, f_hz: float, window: float) -> float:
        """:meth:`flutter_growth_near` from :meth:`near` (for the steps between samples)."""
        lam = self.near(rpm, f_hz, window)
        return float(np.max(lam.real, initial=-np.inf))

    def from_modeset(self, ms: ModeSet) -> None:
        if ms.speed_rpm not in self._all:
            bisect.insort(self._sorted, ms.speed_rpm)
        self._all[ms.speed_rpm] = ms.eigenvalues[~ms.zero_mode]

    @property
    def speeds(self) -> list[float]:
        return list(self._sorted)

    @property
    def sorted_speeds(self) -> list[float]:
        """The sampled speeds, sorted (the live list: do not modify)."""
        return self._sorted

    def neighbours(self, x0: float, x1: float) -> tuple[float | None, float | None]:
        """The nearest samples at least (x1 - x0) / 2 below ``x0`` and above ``x1``."""
        gap = 0.5 * (x1 - x0)
        i = bisect.bisect_right(self._sorted, x0 - gap)
        j = bisect.bisect_left(self._sorted, x1 + gap)
        return (
            self._sorted[i - 1] if i > 0 else None,
            self._sorted[j] if j < len(self._sorted) else None,
        )

    def real_growth(self, rpm: float) -> float:
        """Largest real eigenvalue (1/s) at ``rpm``, however small (not only those above
        the zero-mode tolerance, as in the samples), rigid motions left out; -inf without
        one. From a partial solve within HUMP_RADIUS_1_S of zero when that finds a real
        eigenvalue and no divergence; otherwise from a dense solve, kept as a sample.
        (A pair of real eigenvalues split from a slow wave lies about symmetric about its
        small decay rate: a divergence beyond the disc has its partner beyond it too, so
        a disc with a real eigenvalue in it and none above the threshold misses none.)"""
        if rpm not in self._all and self.system.size >= PARTIAL_MIN_SIZE:
            got = nearby_eigenvalues(self.system, rad_s_from_rpm(rpm), 0.0, HUMP_RADIUS_1_S)
            self.local_evaluations += 1
            if got.complete:
                f = self._top_real(got.eigenvalues)
                if -np.inf < f <= self.divergence_threshold:
                    return f
        lam = eigenvalues(self.system, rad_s_from_rpm(rpm))
        if rpm not in self._all:
            self.evaluations += 1
            lam = lam[physical_eigenvalues(lam, self.tol0)]
            self._all[rpm] = lam[np.abs(lam) > self.tol0]
            bisect.insort(self._sorted, rpm)
        return self._top_real(lam)

    @property
    def divergence_threshold(self) -> float:
        """A real eigenvalue above this (1/s) makes a sample divergent: above the growth
        tolerance, and not a zero mode."""
        return max(self.opts.growth_tolerance_1_s, self.tol0)

    def _top_real(self, lam: ComplexArray) -> float:
        tiny = HUMP_ZERO_FRACTION * self.tol0
        real = lam[(np.abs(lam.imag) <= self.tol0) & (np.abs(lam) > tiny)]
        return float(np.max(real.real, initial=-np.inf))

    def divergence_growth(self, rpm: float) -> float:
        """Largest real eigenvalue (1/s), or -inf without real eigenvalues."""
        lam = self.all(rpm)
        real = lam[np.abs(lam.imag) <= self.tol0]
        return float(np.max(real.real, initial=-np.inf))

    def flutter(self, rpm: float) -> ComplexArray:
        """Unstable complex eigenvalues (omega > 0)."""
        lam = self.all(rpm)
        tol = self.opts.growth_tolerance_1_s
        return lam[(lam.imag > self.tol0) & (lam.real > tol)]

    def window_hz(self, f_hz: float, drpm: float) -> float:
        """Frequency window (Hz) in which an unstable eigenvalue at ``f_hz`` is continued
        over ``drpm``: a floor plus a share of the fastest drift n_max Omega / (2 pi)."""
        return LINK_HZ + LINK_DRIFT * self.n_max * abs(drpm) / 60.0

    def flutter_growth_near(self, rpm: float, f_hz: float, window: float) -> float:
        """Largest sigma of complex eigenvalues within ``window`` Hz of ``f_hz`` (1/s)."""
        lam = self.all(rpm)
        f = lam.imag / (2 * np.pi)
        sel = (lam.imag > self.tol0) & (np.abs(f - f_hz) <= window)
        return float(np.max(lam.real[sel], initial=-np.inf))


def _slope(probe: _Probe, x: float, f_hz: float, x_other: float) -> float | None:
    """d f / d rpm (Hz/rpm) of the unstable eigenvalue at (x, f_hz), from the sample just
    beyond x on the side away from ``x_other`` (None if the branch is not unstable there)."""
    xs = probe.sorted_speeds
    i = bisect.bisect_left(xs, x)
    k = i - 1 if x_other > x else i + 1
    if not 0 <= k < len(xs):
        return None
    xn = xs[k]
    lam = probe.flutter(xn)
    if lam.size == 0:
        return None
    f = lam.imag / (2 * np.pi)
    j = int(np.argmin(np.abs(f - f_hz)))
    if abs(f[j] - f_hz) > probe.window_hz(f_hz, xn - x):
        return None
    return float((f_hz - f[j]) / (x - xn))


def _link(
    probe: _Probe, x0: float, x1: float
) -> tuple[list[tuple[int, int]], list[int], list[int]]:
    """Match the unstable complex eigenvalues at ``x0`` to those at ``x1`` by frequency.

    Each one at x0 is continued along its own slope (from the sample before x0) when it
    has one there, within LINK_HZ plus a share of the change; else within the fastest
    drift of a wave. Returns the matched index pairs and the unmatched indices at x0 and
    at x1.
    """
    a, b = probe.flutter(x0), probe.flutter(x1)
    fa, fb = a.imag / (2 * np.pi), b.imag / (2 * np.pi)
    pairs: list[tuple[int, int]] = []
    if a.size and b.size:
        w = x1 - x0
        drift = probe.n_max * abs(w) / 60.0
        d = np.zeros((a.size, b.size))
        known = np.zeros((a.size, b.size), dtype=bool)
        ok = np.ones((a.size, b.size), dtype=bool)
        # Continue each end along its own slope (the one at x0 forward, the one at x1
        # backward) where the sample beyond it has the branch.
        for i, f in enumerate(fa):
            slope = _slope(probe, x0, float(f), x1)
            if slope is not None:
                dev = np.abs(fb - (f + slope * w))
                ok[i] &= dev <= LINK_HZ + 0.25 * abs(slope * w) + LINK_CURVATURE * drift
                d[i] = np.maximum(d[i], dev)
                known[i] = True
        for j, f in enumerate(fb):
            slope = _slope(probe, x1, float(f), x0)
            if slope is not None:
                dev = np.abs(fa - (f - slope * w))
                ok[:, j] &= dev <= LINK_HZ + 0.25 * abs(slope * w) + LINK_CURVATURE * drift
                d[:, j] = np.maximum(d[:, j], dev)
                known[:, j] = True
        # Neither slope known: within the fastest drift over a short step, else tightly
        # (the step is then bisected until a slope is known or the step is short).
        plain = np.abs(fa[:, None] - fb[None, :])
        free = LINK_HZ + (drift if abs(w) <= LINK_UNKNOWN_RPM else LINK_CURVATURE * drift)
        ok &= known | (plain <= free)
        d = np.where(known, d, plain)
        d = np.where(ok, d, np.inf)
        while np.isfinite(d).any():
            ii, jj = np.unravel_index(int(np.argmin(d)), d.shape)
            i, j = int(ii), int(jj)
            pairs.append((i, j))
            d[i, :] = np.inf
            d[:, j] = np.inf
    used_a = {i for i, _ in pairs}
    used_b = {j for _, j in pairs}
    return (
        pairs,
        [i for i in range(a.size) if i not in used_a],
        [j for j in range(b.size) if j not in used_b],
    )


def _bracket(
    f: Callable[[float], float], lo: float, hi: float, f_lo: float, f_hi: float, tol: float
) -> tuple[float, float]:
    """Shrink [lo, hi] (either order) with f(lo) < 0 <= f(hi) to width <= tol.

    Safeguarded secant (Illinois) steps on f, kept at least 0.45 tol inside the bracket,
    with a bisection whenever two steps did not halve it or a value is NaN (the branch is
    absent there: a sign, not a number): never slower than bisection, superlinear where
    f is smooth.
    """
    steps = 0
    last_width = abs(hi - lo)
    side = 0
    while abs(hi - lo) > tol and steps < 200:
        steps += 1
        w = hi - lo
        secant = math.isfinite(f_lo) and math.isfinite(f_hi) and f_hi != f_lo
        if not secant or (steps % 3 == 0 and abs(w) > 0.5 * last_width):
            x = 0.5 * (lo + hi)
        else:
            t = -f_lo / (f_hi - f_lo)
            margin = min(0.45 * tol / abs(w), 0.5)
            x = lo + float(np.clip(t, margin, 1.0 - margin)) * w
        if steps % 3 == 0:
            last_width = abs(w)
        fx = f(x)
        if fx >= 0:
            hi, f_hi = x, fx
            if side == 1 and math.isfinite(f_lo):
                f_lo *= 0.5
            side = 1
        else:
            lo, f_lo = x, fx
            if side == -1 and math.isfinite(f_hi):
                f_hi *= 0.5
            side = -1
    return lo, hi


def _critical_roots(
    system: DiskSystem, lo_rpm: float, hi_rpm: float, guesses: Sequence[float], step_rpm: float
) -> list[float]:
    """Speeds (rpm) where det K(Omega) changes sign: the full stiffness (with the
    circulatory part of rotating damping) is singular and a real eigenvalue is zero.
    Scanned with log-determinants (cheap) on the grid plus +-0.01 and +-0.5 rpm around
    each conservative critical speed (the circulatory part of rotating damping only
    shifts the roots slightly, or removes pairs of them), then bisected to 1e-4 rpm."""

    def sign(x: float) -> float:
        s, _ = np.linalg.slogdet(system.stiffness(rad_s_from_rpm(x)))
        return float(s)

    pts = set(np.linspace(lo_rpm, hi_rpm, max(int((hi_rpm - lo_rpm) / step_rpm), 2) + 1).tolist())
    for c in guesses:
        for d in (-0.5, -0.01, 0.01, 0.5):
            if lo_rpm <= c + d <= hi_rpm:
                pts.add(c + d)
    xs = sorted(pts)
    sg = [sign(x) for x in xs]
    roots = []
    for (x0, s0), (x1, s1) in itertools.pairwise(zip(xs, sg, strict=True)):
        if s0 == s1 or s0 == 0 or s1 == 0:
            continue
        a, b = x0, x1
        while b - a > 1e-4:
            m = 0.5 * (a + b)
            if sign(m) == s0:
                a = m
            else:
                b = m
        roots.append(0.5 * (a + b))
    return roots


def _negative_stiffness(system: DiskSystem, rpm: float) -> int:
    """Number of negative eigenvalues of the conservative stiffness at ``rpm``. One more
    (or any odd number more) than at rest: the undamped disk diverges there, and
    gyroscopic coupling cannot make it stable (Kelvin-Tait-Chetaev); damping and the
    circulatory part of rotating damping can, all but a residue."""
    k = np.linalg.eigvalsh(system.conservative_stiffness(rad_s_from_rpm(rpm)))
    return int(np.sum(k < -1e-9 * np.max(np.abs(k))))


def _hump(probe: _Probe, a: float, b: float) -> None:
    """Sample the top of the real eigenvalue between two conservative critical speeds
    (rpm) where the undamped disk diverges (:func:`_negative_stiffness`).

    Damping and the circulatory part of rotating damping move the two roots of det K
    there towards each other, or remove them: the real eigenvalue is then positive only
    around its top, or nowhere. On a damped guided disk (zeta = 0.01) the critical speeds
    1410 and 1460 rpm left a divergence of at most 5e-3 1/s, 1433.5-1436.5 rpm, which the
    grid of samples and the root scan (grid plus +-0.5 rpm about the critical speeds)
    stepped over. A golden-section search for the top, stopped at the first unstable
    sample (the search then brackets the zone's edges) or below HUMP_WIDTH_RPM.
    """
    g = 0.5 * (3.0 - math.sqrt(5.0))
    x1, x2 = a + g * (b - a), b - g * (b - a)
    f1, f2 = probe.real_growth(x1), probe.real_growth(x2)
    if f1 == f2 == -np.inf:
        return  # no real eigenvalue (dense solves): nothing near diverging
    for _ in range(HUMP_STEPS):
        if max(f1, f2) > probe.divergence_threshold:
            return  # a divergent sample (a dense one): the search brackets the edges
        if b - a < HUMP_WIDTH_RPM:
            return
        if f1 >= f2:
            b, x2, f2 = x2, x1, f1
            x1 = a + g * (b - a)
            f1 = probe.real_growth(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = b - g * (b - a)
            f2 = probe.real_growth(x2)


def _lagrange(nodes: Sequence[float], t: FloatArray) -> FloatArray:
    """Weights [len(t), len(nodes)] of the Lagrange interpolant through ``nodes`` at t."""
    W = np.ones((t.size, len(nodes)))
    for j, xj in enumerate(nodes):
        for m, xm in enumerate(nodes):
            if m != j:
                W[:, j] *= (t - xm) / (xj - xm)
    return W


#: Points per grid interval at which the interpolated branch frequencies are compared.
SCREEN_POINTS = 24


def _tracked_crossings(
    sets: Sequence[ModeSet], paths: list[list[int]], above_rpm: float
) -> list[float]:
    """Speeds (rpm) where two tracked branches of opposite Krein sign at both grid ends
    swap order in between (linear interpolation of their frequency difference)."""
    idx = np.array(paths, dtype=int)
    out: list[float] = []
    for k in range(len(sets) - 1):
        a, b = sets[k], sets[k + 1]
        if b.speed_rpm <= above_rpm:
            continue
        both = (idx[:, k] >= 0) & (idx[:, k + 1] >= 0)
        i0, i1 = idx[both, k], idx[both, k + 1]
        e0, e1 = a.energy[i0], b.energy[i1]
        keep = (e0 != 0) & (e0 == e1)
        e = e0[keep]
        f0 = a.eigenvalues[i0[keep]].imag
        f1 = b.eigenvalues[i1[keep]].imag
        d0 = f0[:, None] - f0[None, :]
        d1 = f1[:, None] - f1[None, :]
        hit = (e[:, None] > e[None, :]) & (d0 * d1 < 0)
        for i, j in zip(*np.nonzero(hit), strict=True):
            t = d0[i, j] / (d0[i, j] - d1[i, j])
            out.append(a.speed_rpm + t * (b.speed_rpm - a.speed_rpm))
    return out


@dataclass(frozen=True)
class _Meeting:
    """A predicted meeting of a positive- and a negative-energy branch in [x0, x1] (rpm):
    their frequencies (Hz) at both ends (interpolated or extrapolated)."""

    x: float
    x0: float
    x1: float
    pos: tuple[float, float]
    neg: tuple[float, float]


def _near_collisions(
    sets: Sequence[ModeSet], paths: list[list[int]], above_rpm: float = -math.inf
) -> list[_Meeting]:
    """Speeds (rpm) where two tracked branches of opposite Krein energy sign meet between
    two grid speeds: where a zone narrower than the grid step sits.

    Each branch's frequency is interpolated over the interval by a cubic through the four
    nearest grid values of the same Krein sign (or extrapolated by a quadratic from one
    side when the other end is already in a zone and has no sign); a pair whose
    difference changes sign, or dips below NEAR_COLLISION_FRACTION of the frequency, is
    reported at its closest point. Only above ``above_rpm`` (the first critical speed:
    below it the stiffness is positive and nothing can flutter).
    """
    idx = np.array(paths, dtype=int)  # [branch, k]
    K = len(sets)
    grid = np.array([ms.speed_rpm for ms in sets])
    freq = np.full(idx.shape, np.nan)
    energy = np.zeros(idx.shape, dtype=int)
    for k, ms in enumerate(sets):
        ok = idx[:, k] >= 0
        freq[ok, k] = ms.eigenvalues[idx[ok, k]].imag
        energy[ok, k] = ms.energy[idx[ok, k]]
    t = np.linspace(0.0, 1.0, SCREEN_POINTS)
    out: list[_Meeting] = []
    for k in range(K - 1):
        if grid[k + 1] <= above_rpm:
            continue
        x0, x1 = grid[k], grid[k + 1]
        h = x1 - x0
        sub = np.full((idx.shape[0], t.size), np.nan)
        sign = np.zeros(idx.shape[0], dtype=int)
        stencils = (
            (range(k - 1, k + 3), k),
            (range(k, k + 2), k),
            (range(k - 2, k + 1), k),
            (range(k + 1, k + 4), k + 1),
        )
        for span, ref in stencils:
            ks = [j for j in span if 0 <= j < K]
            if len(ks) < 2:
                continue
            e = energy[:, ref]
            valid = (sign == 0) & (e != 0)
            for j in ks:
                valid &= (energy[:, j] == e) & np.isfinite(freq[:, j])
            if not np.any(valid):
                continue
            W = _lagrange([(grid[j] - x0) / h for j in ks], t)
            sub[valid] = freq[np.ix_(valid, ks)] @ W.T
            sign[valid] = e[valid]
        live = np.flatnonzero(sign != 0)
        if live.size < 2:
            continue
        pos, neg = live[sign[live] > 0], live[sign[live] < 0]
        if pos.size == 0 or neg.size == 0:
            continue
        d = sub[pos][:, None, :] - sub[neg][None, :, :]  # [pos, neg, t]
        scale = NEAR_COLLISION_FRACTION * np.maximum(
            np.abs(sub[pos]).min(axis=1)[:, None], np.abs(sub[neg]).min(axis=1)[None, :]
        )
        crosses = np.any(np.diff(np.sign(d), axis=2) != 0, axis=2)
        close = np.min(np.abs(d), axis=2) < scale
        for i, j in zip(*np.nonzero(crosses | close), strict=True):
            dd = d[i, j]
            m = int(np.argmin(np.abs(dd)))
            x = x0 + t[m] * h
            ch = np.flatnonzero(np.diff(np.sign(dd)) != 0)
            if ch.size:
                c = int(ch[np.argmin(np.abs(ch - m))])
                x = x0 + h * (t[c] + (t[c + 1] - t[c]) * dd[c] / (dd[c] - dd[c + 1]))
            sp, sn = sub[pos[i]] / (2 * np.pi), sub[neg[j]] / (2 * np.pi)
            out.append(_Meeting(float(x), x0, x1, (sp[0], sp[-1]), (sn[0], sn[-1])))
    return out


def _energy_signs(system: DiskSystem, omega: float, lam: ComplexArray) -> npt.NDArray[np.int64]:
    """Krein energy signs of eigenvalues ``lam`` (oscillating) at speed ``omega`` (rad/s):
    the eigenvector from one inverse-iteration step on the quadratic pencil, then
    omega^2 |q|^2 + q^H K q (M = I)."""
    K = system.stiffness(omega)
    D = system.gyroscopic(omega) + system.damping()
    Kc = system.conservative_stiffness(omega)
    rhs = np.ones(system.size, dtype=complex)
    out = np.zeros(lam.size, dtype=np.int64)
    for i, mu in enumerate(lam):
        mu = complex(mu) * (1 + 1e-10)
        try:
            v = np.linalg.solve(mu * mu * np.eye(system.size) + mu * D + K, rhs)
        except np.linalg.LinAlgError:
            continue
        v = v / np.linalg.norm(v)
        e = (mu.imag**2) * 1.0 + float(np.real(np.vdot(v, Kc @ v)))
        out[i] = 1 if e > 0 else -1
    return out


def _chase(probe: _Probe, meet: _Meeting, steps: int = CHASE_STEPS) -> None:
    """Follow a predicted meeting of opposite-sign branches by regula falsi on their
    frequency difference, telling the two apart by their Krein sign at each sample, until
    an unstable eigenvalue turns up near them (the search takes it from there) or the
    bracket is under CHASE_WIDTH_RPM. A narrow zone sits where they meet, wherever the
    grid interpolation put it."""
    a, b = meet.x0, meet.x1
    fa, fb = (meet.pos[0], meet.neg[0]), (meet.pos[1], meet.neg[1])
    x = meet.x
    for _ in range(steps):
        if not a < x < b:
            x = 0.5 * (a + b)
        w = (x - a) / (b - a)
        fp = fa[0] + w * (fb[0] - fa[0])
        fn = fa[1] + w * (fb[1] - fa[1])
        half = LINK_HZ + abs(fp - fn) + LINK_CURVATURE * probe.n_max * (b - a) / 60.0
        lam = probe.near(x, 0.5 * (fp + fn), half)
        if np.any(lam.real > probe.opts.growth_tolerance_1_s):
            # An unstable eigenvalue where the branches meet: a sample for the search.
            probe.all(x)
        f = lam.imag / (2 * np.pi)
        idx = np.arange(lam.size)
        sign = np.zeros(0, dtype=np.int64)
        if idx.size >= 2 and not np.any(lam.real[idx] > probe.opts.growth_tolerance_1_s):
            sign = _energy_signs(probe.system, rad_s_from_rpm(x), lam[idx])
        if not (np.any(sign > 0) and np.any(sign < 0)):
            # In a zone here, or the pair is not there as two stable branches of opposite
            # sign (it ran into a zone): their meeting is not later; look before x.
            b, fb = x, (fp, fn)
            x = 0.5 * (a + b)
            if b - a < CHASE_WIDTH_RPM:
                return
            continue
        p_, n_ = idx[sign > 0], idx[sign < 0]
        gp = float(f[p_[np.argmin(np.abs(f[p_] - fp))]])
        gn = float(f[n_[np.argmin(np.abs(f[n_] - fn))]])
        d_a = fa[0] - fa[1]
        if (gp - gn) * d_a > 0:
            a, fa = x, (gp, gn)
        else:
            b, fb = x, (gp, gn)
        if b - a < CHASE_WIDTH_RPM:
            return
        da, db = fa[0] - fa[1], fb[0] - fb[1]
        x = a + (b - a) * da / (da - db) if da != db else 0.5 * (a + b)
        x = float(np.clip(x, a + 0.1 * (b - a), b - 0.1 * (b - a)))


def _pair_track(
    probe: _Probe, x_u: float, f_hz: float, x_s: float, win: float
) -> Callable[[float], tuple[float, float]]:
    """The frequency window (centre, half-width in Hz) followed while an unstable
    eigenvalue at ``x_u`` (``f_hz``) is bracketed towards the stable sample ``x_s``: from
    it, straight to the middle of the two eigenvalues nearest it at ``x_s`` (the pair it
    splits into), wide enough for both and a share of the fastest drift; never wider than
    ``win``. A narrow window keeps the partial solves small; the bracket's ends are dense
    samples, checked again by the search."""
    lam = probe.all(x_s)
    lam = lam[lam.imag > probe.tol0]
    f = lam.imag / (2 * np.pi)
    near = f[np.abs(f - f_hz) <= win]
    near = near[np.argsort(np.abs(near - f_hz))[:2]]
    f_s = float(np.mean(near)) if near.size else f_hz
    gap = float(np.ptp(near)) if near.size == 2 else 0.0
    slack = LINK_HZ + 0.25 * abs(f_s - f_hz) + LINK_CURVATURE * probe.n_max * abs(x_s - x_u) / 60.0

    def window(x: float) -> tuple[float, float]:
        t = min(max((x - x_u) / (x_s - x_u), 0.0), 1.0)
        return f_hz + t * (f_s - f_hz), min(win, slack + 0.5 * gap * t)

    return window


class _Search:
    """Refinement of the samples until every neighbouring pair is consistent."""

    def __init__(self, probe: _Probe, lo: float, hi: float) -> None:
        self.probe, self.lo, self.hi = probe, lo, hi
        self.tol = probe.opts.edge_tolerance_rpm
        self.gtol = probe.opts.growth_tolerance_1_s
        #: Below this width a valley of the growth rate is refined only if a parabola
        #: through it reaches the tolerance.
        self.dip_width = DIP_WIDTH_RPM

    def run(self, budget: int) -> float:
        """Refine (widest inconsistent interval first) until every neighbouring pair of
        samples agrees or is within the tolerance, or ``budget`` more eigenvalue solves
        were spent. Returns the widest interval left unresolved (0 if none)."""
        speeds = [x for x in self.probe.speeds if self.lo <= x <= self.hi]
        todo = [(-(x1 - x0), x0, x1) for x0, x1 in itertools.pairwise(speeds)]
        heapq.heapify(todo)
        stop = self.probe.evaluations + budget
        while todo:
            if self.probe.evaluations >= stop:
                break
            _, x0, x1 = heapq.heappop(todo)
            if x1 - x0 <= self.tol:
                continue
            split = self._split(x0, x1)
            if split is None:
                continue
            a, b = split
            pts = sorted({x0, a, b, x1})
            for u, v in itertools.pairwise(pts):
                heapq.heappush(todo, (-(v - u), u, v))
        left = [-w for w, x0, x1 in todo if -w > self.tol and self._split_free(x0, x1)]
        return max(left, default=0.0)

    def _split_free(self, x0: float, x1: float) -> bool:
        """Whether [x0, x1] is inconsistent, without new solves (for the report)."""
        p = self.probe
        if (p.divergence_growth(x0) > self.gtol) != (p.divergence_growth(x1) > self.gtol):
            return True
        _, gone, new = _link(p, x0, x1)
        return bool(gone or new)

    def _split(self, x0: float, x1: float) -> tuple[float, float] | None:
        """None if the samples x0, x1 agree; else a bracket (a, b) inside [x0, x1] around
        one change (width <= tol), or the mid-point twice when no change brackets."""
        p = self.probe
        g0, g1 = p.divergence_growth(x0), p.divergence_growth(x1)
        if (g0 > self.gtol) != (g1 > self.gtol):

            def fd(x: float) -> float:
                g = p.divergence_growth(x) - self.gtol
                return g if math.isfinite(g) else math.nan

            return self._locate(fd, x0, x1, g0 > self.gtol)
        if g0 > self.gtol:
            dip = self._dip(x0, x1, g0, g1, p.divergence_growth)
            if dip is not None:
                return dip
        pairs, gone, new = _link(p, x0, x1)
        for side, items in ((0, gone), (1, new)):
            for i in items:
                lam = (p.flutter(x0) if side == 0 else p.flutter(x1))[i]
                f_hz = lam.imag / (2 * np.pi)
                win = p.window_hz(f_hz, x1 - x0)
                x_u, x_s = (x0, x1) if side == 0 else (x1, x0)
                track = _pair_track(p, x_u, f_hz, x_s, win)

                def ff(x: float, track: Callable[[float], tuple[float, float]] = track) -> float:
                    centre, half = track(x)
                    g = p.flutter_growth_local(x, centre, half) - self.gtol
                    return g if math.isfinite(g) else math.nan

                return self._locate(ff, x0, x1, side == 0)
        a, b = p.flutter(x0), p.flutter(x1)
        if pairs and x1 - x0 > LINK_MAX_RPM:
            m = 0.5 * (x0 + x1)
            p.all(m)
            return m, m
        for i, j in pairs:
            f_hz = 0.5 * (a[i].imag + b[j].imag) / (2 * np.pi)
            win = p.window_hz(f_hz, x1 - x0)

            def gf(x: float, f_hz: float = f_hz, win: float = win) -> float:
                return p.flutter_growth_near(x, f_hz, win)

            dip = self._dip(x0, x1, float(a[i].real), float(b[j].real), gf)
            if dip is not None:
                return dip
        return None

    def _dip(
        self, x0: float, x1: float, g0: float, g1: float, growth: Callable[[float], float]
    ) -> tuple[float, float] | None:
        """A sample inside [x0, x1] if the growth rate, unstable at both ends, may dip
        below the tolerance in between (a stable gap between two zones of the same
        branch): a parabola through this interval and a neighbouring sample has its
        minimum inside and below a quarter of the end values."""
        left, right = self.probe.neighbours(x0, x1)
        for x2 in (left, right):
            if x2 is None:
                continue
            g2 = growth(x2)
            if not math.isfinite(g2):
                continue
            xs = np.array([x0, x1, x2])
            c2, c1, _ = np.polyfit(xs - x0, np.array([g0, g1, g2]), 2)
            if c2 <= 0:
                continue
            xv = x0 - c1 / (2 * c2)
            if not x0 < xv < x1:
                continue
            gv = g0 - c1 * c1 / (4 * c2)
            w = x1 - x0
            if gv < self.gtol or (gv < min(g0, g1) and w > self.dip_width):
                m = float(np.clip(xv, x0 + 0.2 * w, x1 - 0.2 * w))
                self.probe.all(m)
                return m, m
        return None

    def _locate(
        self, f: Callable[[float], float], x0: float, x1: float, unstable_at_x0: bool
    ) -> tuple[float, float]:
        f0, f1 = f(x0), f(x1)
        if unstable_at_x0 and f0 >= 0 and not f1 >= 0:
            a, b = _bracket(f, x1, x0, f1, f0, self.tol)
        elif not unstable_at_x0 and f1 >= 0 and not f0 >= 0:
            a, b = _bracket(f, x0, x1, f0, f1, self.tol)
        else:
            m = 0.5 * (x0 + x1)
            self.probe.all(m)
            return m, m
        # The bracket's ends become samples (dense solves): the search checks both sides
        # of them again, so a step between samples that misjudged costs solves, not a zone.
        self.probe.all(a)
        self.probe.all(b)
        return (min(a, b), max(a, b))


def _runs(
    probe: _Probe, speeds: list[float]
) -> tuple[list[list[int]], list[list[tuple[int, complex]]]]:
    """Divergence runs (sample indices) and flutter chains ((sample index, eigenvalue))."""
    gtol = probe.opts.growth_tolerance_1_s
    div: list[list[int]] = []
    for k, x in enumerate(speeds):
        if probe.divergence_growth(x) > gtol:
            if div and div[-1][-1] == k - 1:
                div[-1].append(k)
            else:
                div.append([k])
    chains: list[list[tuple[int, complex]]] = []
    open_: dict[int, list[tuple[int, complex]]] = {}
    for k, x in enumerate(speeds):
        lam = probe.flutter(x)
        if k == 0:
            open_ = {}
            for j in range(lam.size):
                ch = [(k, complex(lam[j]))]
                chains.append(ch)
                open_[j] = ch
            continue
        pairs, _, new = _link(probe, speeds[k - 1], x)
        nxt: dict[int, list[tuple[int, complex]]] = {}
        for i, j in pairs:
            found = open_.get(i)
            if found is None:
                found = []
                chains.append(found)
            ch = found
            ch.append((k, complex(lam[j])))
            nxt[j] = ch
        for j in new:
            ch = [(k, complex(lam[j]))]
            chains.append(ch)
            nxt[j] = ch
        open_ = nxt
    return div, _join(probe, speeds, chains)


def _join(
    probe: _Probe, speeds: list[float], chains: list[list[tuple[int, complex]]]
) -> list[list[tuple[int, complex]]]:
    """Join a chain that ends at sample k to one that starts at sample k + 1: no stable
    sample lies between them (two unstable eigenvalues swapped in frequency within the
    edge tolerance, as in a strongly unstable, buckled disk, or the solve budget ran out
    before the interval was resolved: then instability is assumed across it)."""
    by_start: dict[int, list[list[tuple[int, complex]]]] = {}
    for ch in chains:
        by_start.setdefault(ch[0][0], []).append(ch)
    absorbed: set[int] = set()
    for ch in sorted(chains, key=lambda c: c[0][0]):
        if id(ch) in absorbed:
            continue
        while True:
            k = ch[-1][0]
            if k + 1 >= len(speeds):
                break
            cands = [c for c in by_start.get(k + 1, []) if id(c) not in absorbed and c is not ch]
            if not cands:
                break
            f = ch[-1][1].imag
            nxt = min(cands, key=lambda c: abs(c[0][1].imag - f))
            absorbed.add(id(nxt))
            ch.extend(nxt)
    return [ch for ch in chains if id(ch) not in absorbed]


def find_zones(
    system: DiskSystem,
    sets: Sequence[ModeSet],
    paths: list[list[int]],
    critical_rpm: Sequence[float] = (),
    opts: ZoneOptions | None = None,
    critical_modes: Sequence[tuple[int, int]] = (),
) -> ZoneSearch:
    """Instability zones over the speed range of ``sets`` (a sweep grid in rpm).

    ``critical_rpm``: the guided critical speeds (conservative stiffness), used as starting
    guesses for the roots of det K; ``critical_modes``: their (n, s), to name divergence.

    Returns the zones sorted by start speed, the number of extra eigenvalue solves, the
    widest bracket the solve budget left unresolved and the roots of det K (rpm).
    """
    opts = opts or ZoneOptions()
    probe = _Probe(system, opts)
    for ms in sets:
        probe.from_modeset(ms)
    grid = [ms.speed_rpm for ms in sets]
    lo, hi = grid[0], grid[-1]
    step = (hi - lo) / max(len(grid) - 1, 1)
    half = 0.45 * opts.edge_tolerance_rpm
    roots = _critical_roots(system, lo, hi, critical_rpm, step)
    for r in roots:
        for x in (r - half, r + half):
            if lo <= x <= hi:
                probe.all(float(x))
    at_rest = _negative_stiffness(system, 0.0)
    for c0, c1 in itertools.pairwise(sorted(c for c in critical_rpm if lo <= c <= hi)):
        if (_negative_stiffness(system, 0.5 * (c0 + c1)) - at_rest) % 2 == 1:
            _hump(probe, c0, c1)
    first = min(critical_rpm, default=lo)
    seen: list[float] = []
    chased: list[tuple[float, float]] = []
    for meet in sorted(_near_collisions(sets, paths, first), key=lambda m: m.x):
        if any(abs(meet.x - x) < SEED_MERGE_RPM for x in seen):
            continue
        seen.append(meet.x)
        f_meet = 0.25 * (meet.pos[0] + meet.pos[1] + meet.neg[0] + meet.neg[1])
        if any(
            abs(meet.x - x) < SAME_MEETING_RPM and abs(f_meet - f) < LINK_HZ + SAME_MEETING_HZ
            for x, f in chased
        ):
            continue
        chased.append((meet.x, f_meet))
        _chase(probe, meet)
        offs: list[float] = []
        if opts.subgrid > 1:
            offs = (np.linspace(-1.0, 1.0, opts.subgrid) * SEED_OFFSET_RPM).tolist()
        for o in offs:
            probe.all(float(np.clip(meet.x + o, lo, hi)))
    for x in _tracked_crossings(sets, paths, first):
        if not any(abs(x - y) < SEED_MERGE_RPM for y in seen):
            seen.append(x)
            probe.all(float(x))
    budget = SOLVE_BUDGET_FLOOR + opts.solve_budget_per_grid_point * len(grid)
    unresolved = _Search(probe, lo, hi).run(budget)
    speeds = [x for x in probe.speeds if lo <= x <= hi]
    div, chains = _runs(probe, speeds)
    zones = [
        _divergence_zone(probe, speeds, run, roots, critical_rpm, critical_modes) for run in div
    ]
    zones += [_flutter_zone(probe, speeds, ch, sets) for ch in chains]
    zones.sort(key=lambda z: (z.start_rpm, z.end_rpm))
    return ZoneSearch(zones, probe.evaluations, unresolved, tuple(roots), probe.local_evaluations)


def _edges(speeds: list[float], i0: int, i1: int) -> tuple[float, float, bool, bool]:
    open_start, open_end = i0 == 0, i1 == len(speeds) - 1
    start = speeds[0] if open_start else 0.5 * (speeds[i0 - 1] + speeds[i0])
    end = speeds[-1] if open_end else 0.5 * (speeds[i1] + speeds[i1 + 1])
    return start, end, open_start, open_end


def _divergence_zone(
    probe: _Probe,
    speeds: list[float],
    run: list[int],
    roots: Sequence[float],
    critical_rpm: Sequence[float],
    critical_modes: Sequence[tuple[int, int]],
) -> Zone:
    start, end, open_start, open_end = _edges(speeds, run[0], run[-1])
    growth = [probe.divergence_growth(speeds[k]) for k in run]
    k = int(np.argmax(growth))
    modes: tuple[str, ...] = ()
    if critical_modes:
        at = end if open_start else start
        j = int(np.argmin([abs(c - at) for c in critical_rpm]))
        n, s = critical_modes[j]
        modes = (
            (mode_label(Wave.BW, n, s), mode_label(Wave.RW, n, s))
            if n > 0
            else (mode_label(Wave.ST, n, s),) * 2
        )
    return Zone(
        kind=ZoneKind.DIVERGENCE,
        start_rpm=float(start),
        end_rpm=float(end),
        modes=modes,
        frequency_hz=0.0,
        max_growth_rate_1_s=float(growth[k]),
        peak_rpm=float(speeds[run[k]]),
        open_start=open_start,
        open_end=open_end,
        start_frequency_hz=0.0,
        end_frequency_hz=0.0,
    )


def _flutter_zone(
    probe: _Probe, speeds: list[float], ch: list[tuple[int, complex]], sets: Sequence[ModeSet]
) -> Zone:
    i0, i1 = ch[0][0], ch[-1][0]
    start, end, open_start, open_end = _edges(speeds, i0, i1)
    cand = [(speeds[k], lam) for k, lam in ch]
    if len(cand) < 4 and end - start > 0:
        # A narrow zone: a few interior points for its peak growth.
        f_lo, f_hi = ch[0][1].imag / (2 * np.pi), ch[-1][1].imag / (2 * np.pi)
        for x in np.linspace(start, end, 5)[1:-1]:
            f = f_lo + (f_hi - f_lo) * (float(x) - start) / (end - start)
            lam = probe.near(float(x), f, LINK_HZ + abs(f_hi - f_lo))
            if lam.size:
                j = int(np.argmin(np.abs(lam.imag / (2 * np.pi) - f)))
                cand.append((float(x), complex(lam[j])))
    peak_rpm, peak = max(cand, key=lambda c: c[1].real)
    f0 = ch[0][1].imag / (2 * np.pi)
    f1 = ch[-1][1].imag / (2 * np.pi)
    modes = _meeting_modes(
        probe.system, sets, end if open_start else start, f1 if open_start else f0, open_start
    )
    return Zone(
        kind=ZoneKind.FLUTTER,
        start_rpm=float(start),
        end_rpm=float(end),
        modes=modes,
        frequency_hz=float(peak.imag / (2 * np.pi)),
        max_growth_rate_1_s=float(peak.real),
        peak_rpm=float(peak_rpm),
        open_start=open_start,
        open_end=open_end,
        start_frequency_hz=float(f0),
        end_frequency_hz=float(f1),
    )


def _krein_label(ms: ModeSet, j: int) -> str:
    """Label of eigenvector j with its wave type from the Krein sign: negative energy is
    the reflected wave; positive energy is forward above n Omega, else backward."""
    n, s = int(ms.n[j]), int(ms.s[j])
    if n == 0:
        return mode_label(Wave.ST, n, s)
    if ms.energy[j] < 0:
        return mode_label(Wave.RW, n, s)
    if ms.eigenvalues[j].imag > n * ms.speed_rad_s:
        return mode_label(Wave.FW, n, s)
    return mode_label(Wave.BW, n, s)


def _meeting_modes(
    system: DiskSystem, sets: Sequence[ModeSet], edge_rpm: float, f_hz: float, after: bool
) -> tuple[str, ...]:
    """Labels of the two branches of opposite Krein sign nearest ``f_hz`` at the labelled
    grid speed just outside the zone edge (before it, or after it when ``after``): there
    the two modes are still apart; at the edge itself their eigenvectors coalesce.

    Two strongly guided mixtures can read as the same mode; then the one carrying less of
    that mode is named by its next strongest one (a zone is where two modes meet).
    """
    grid = np.array([ms.speed_rpm for ms in sets])
    outside = np.flatnonzero(grid > edge_rpm) if after else np.flatnonzero(grid < edge_rpm)
    if outside.size == 0:
        return ()
    ms = sets[int(outside[0] if after else outside[-1])]
    order: list[int] = []
    for sign in (1, -1):
        idx = np.flatnonzero(~ms.zero_mode & (ms.energy == sign))
        if idx.size:
            order.append(int(idx[np.argmin(np.abs(ms.freq_hz[idx] - f_hz))]))
    if len(order) < 2:
        idx = np.flatnonzero(~ms.zero_mode)
        order = [int(j) for j in idx[np.argsort(np.abs(ms.freq_hz[idx] - f_hz))[:2]]]
    labels = {j: _krein_label(ms, j) for j in order}
    if len(order) == 2 and (ms.n[order[0]], ms.s[order[0]]) == (ms.n[order[1]], ms.s[order[1]]):
        a, b = order
        key = int(ms.n[a]) * (int(system.dofs.s.max()) + 1) + int(ms.s[a])
        share = mode_shares(system, ms.vectors[:, order])[key]
        weaker = b if share[1] < share[0] else a
        labels[weaker] = next_label(ms, system, weaker)
    return tuple(sorted(labels.values()))
