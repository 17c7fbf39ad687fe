"""How converged a map is: its critical speeds and zone edges checked on a richer basis.

The richer discretisation has CONVERGENCE_EXTRA_DIAMETERS more nodal diameters (point
guides converge slowly with N: without the guide pads' static correction the default
disk's guided critical speeds move 0.27 % from N = 8 to N = 16; with it, the default, they
move 0.002 %) and, with edge loads or eigenstrain prestress, CONVERGENCE_EXTRA_CIRCLES more
nodal circles (the free-plate basis converges slowest in S under in-plane edge stress; with
rotation stress alone S = 3 -> 5 moves the default disk's critical speeds < 0.01 %); it
keeps the model's choice of static correction.
Critical speeds of the richer model come from its own pencil (exact, cheap); each zone
edge is moved by the change of the growth rate there, one eigenvalue solve of the richer
model per edge: delta = -delta_sigma / slope, with the slope of the map's growth rate from the
edge to the zone's peak (a secant: it over-estimates the shift where the growth rises like
a square root, so the estimate errs on the safe side). An edge that estimate puts beyond
CONVERGENCE_WARN is then located on the richer model itself (:func:`_richer_edge`: its
stability either side of the edge, in windows widened by EDGE_WINDOW_GROWTH, then
bisection): the secant is far off at a divergence edge, where a real pair grows like the
square root of the distance (the default disk under +2 MPa at both edges: 4.8 % estimated,
0.01 % against N = 12, S = 6). One richer basis under-estimates the
error against a converged one (uncorrected default disk: 0.16 % estimated, 0.27 % against
N = 16, S = 7): it says whether the map is converged, not by exactly how much.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..vocabulary import ZoneKind
from .critical import CriticalSpeed, critical_speeds
from .eigen import eigenvalues, rad_s_from_rpm, zero_mode_tolerance
from .model import Discretisation, DiskModel
from .system import DiskSystem, assemble
from .zones import Zone

#: Extra nodal diameters / circles of the richer basis.
CONVERGENCE_EXTRA_DIAMETERS = 2
CONVERGENCE_EXTRA_CIRCLES = 1
#: Relative error above which the map warns.
CONVERGENCE_WARN = 1e-3
#: Windows of :func:`_richer_edge`: the first half-width is CONVERGENCE_WARN of the edge,
#: each next one EDGE_WINDOW_GROWTH times wider, EDGE_WINDOWS in all (up to about 6 %); the
#: bracket found is bisected to EDGE_BISECT_FRACTION of the warning level.
EDGE_WINDOW_GROWTH = 4.0
EDGE_WINDOWS = 4
EDGE_BISECT_FRACTION = 1.0 / 16.0
#: Frequency window (Hz, and fraction) in which a zone's eigenvalue is sought.
WINDOW_HZ = 3.0
WINDOW_FRACTION = 0.25


@dataclass(frozen=True)
class Convergence:
    """Error estimates of a map's discretisation (relative, from one richer basis).

    ``critical_speed_error`` / ``zone_edge_error``: the largest relative change of a
    critical speed / zone edge (NaN when there is none to check); ``unchecked_edges``: zone
    edges whose eigenvalue the richer model did not show near the edge (not estimated).
    """

    nodal_diameters: int
    nodal_circles: int
    critical_speed_error: float
    zone_edge_error: float
    unchecked_edges: int = 0
    details: tuple[dict[str, Any], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        def num(x: float) -> float | None:
            return None if not math.isfinite(x) else float(x)

        return {
            "reference_nodal_diameters": self.nodal_diameters,
            "reference_nodal_circles": self.nodal_circles,
            "critical_speed_rel_error": num(self.critical_speed_error),
            "zone_edge_rel_error": num(self.zone_edge_error),
            "unchecked_zone_edges": self.unchecked_edges,
            "details": list(self.details),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Convergence:
        def num(x: Any) -> float:
            return float("nan") if x is None else float(x)

        return cls(
            nodal_diameters=int(d["reference_nodal_diameters"]),
            nodal_circles=int(d["reference_nodal_circles"]),
            critical_speed_error=num(d["critical_speed_rel_error"]),
            zone_edge_error=num(d["zone_edge_rel_error"]),
            unchecked_edges=int(d.get("unchecked_zone_edges", 0)),
            details=tuple(dict(x) for x in d.get("details", [])),
        )

    def warnings(self) -> list[str]:
        out = []
        for what, err in (
            ("critical speeds", self.critical_speed_error),
            ("zone edges", self.zone_edge_error),
        ):
            if math.isfinite(err) and err > CONVERGENCE_WARN:
                out.append(
                    f"not converged: the {what} move by up to {100 * err:.2g} % on a richer "
                    f"basis (N = {self.nodal_diameters}, S = {self.nodal_circles}); raise "
                    "discretisation.nodal_circles / nodal_diameters"
                )
        if self.unchecked_edges:
            out.append(
                f"{self.unchecked_edges} zone edge(s) could not be checked on the richer basis "
                "(their eigenvalue is not near the edge there): convergence unknown for them"
            )
        return out


def richer_model(model: DiskModel) -> DiskModel:
    d = model.discretisation
    e = model.edge_loads
    loaded = e.inner_traction_pa != 0.0 or e.outer_traction_pa != 0.0
    loaded = loaded or model.thermal is not None or bool(model.tensioning)
    n = min(d.nodal_diameters + CONVERGENCE_EXTRA_DIAMETERS, 40)
    s = min(d.nodal_circles + (CONVERGENCE_EXTRA_CIRCLES if loaded else 0), 20)
    size = max(d.radial_basis_size, s + 4)
    rich = Discretisation(n, s, size, guide_static_correction=d.guide_static_correction)
    return dataclasses.replace(model, discretisation=rich)


def _zone_frequency_hz(zone: Zone, rpm: float) -> float:
    """The zone's frequency (Hz) at ``rpm``, linear between its edges' frequencies."""
    span = zone.end_rpm - zone.start_rpm
    t = 0.0 if span <= 0 else min(max((rpm - zone.start_rpm) / span, 0.0), 1.0)
    return zone.start_frequency_hz + t * (zone.end_frequency_hz - zone.start_frequency_hz)


def _growth(
    system: DiskSystem, rpm: float, zone: Zone, f_hz: float, others: Sequence[Zone] = ()
) -> float:
    """Largest growth rate (1/s) of the richer model near the zone's eigenvalue at ``rpm``
    (a dense solve: every eigenvalue in the window counts, however damped or unstable),
    leaving out, for a flutter zone, the eigenvalues nearer in frequency to another flutter
    zone of ``others`` that spans ``rpm`` than to this one (overlapping zones of nearby
    frequency: the other zone's instability is not this one's edge moving)."""
    lam = eigenvalues(system, rad_s_from_rpm(rpm))
    tol0 = zero_mode_tolerance(system)
    lam = lam[(lam.imag >= -tol0) & (np.abs(lam) > tol0)]
    if zone.kind == ZoneKind.DIVERGENCE:
        sel = np.abs(lam.imag) <= tol0
    else:
        f = lam.imag / (2 * np.pi)
        win = max(WINDOW_HZ, WINDOW_FRACTION * abs(f_hz))
        sel = (lam.imag > tol0) & (np.abs(f - f_hz) <= win)
        for o in others:
            if o is not zone and o.kind == ZoneKind.FLUTTER and o.contains(rpm):
                sel &= np.abs(f - f_hz) <= np.abs(f - _zone_frequency_hz(o, rpm))
    return float(np.max(lam.real[sel], initial=-np.inf))


def _richer_edge(
    system: DiskSystem,
    zone: Zone,
    edge: float,
    inside_rpm: float,
    f_hz: float,
    gtol: float,
    others: Sequence[Zone],
) -> float | None:
    """The richer model's edge (rpm) near the map's ``edge`` of ``zone`` (``inside_rpm`` a
    speed inside the zone): the first window edge -/+ w (w = CONVERGENCE_WARN x edge,
    widened EDGE_WINDOW_GROWTH-fold up to EDGE_WINDOWS times, the inner end never past
    ``inside_rpm``) with the richer model stable outside and unstable inside, bisected to
    EDGE_BISECT_FRACTION of w; None when no window brackets it."""
    inward = 1.0 if inside_rpm > edge else -1.0
    reach = abs(inside_rpm - edge)

    def unstable(x: float) -> bool:
        return _growth(system, x, zone, f_hz, others) > gtol

    w = CONVERGENCE_WARN * edge
    for _ in range(EDGE_WINDOWS):
        out_x = max(edge - inward * w, 0.0)
        in_x = edge + inward * min(w, reach)
        if unstable(in_x) and not unstable(out_x):
            while abs(in_x - out_x) > EDGE_BISECT_FRACTION * CONVERGENCE_WARN * edge:
                mid = 0.5 * (in_x + out_x)
                in_x, out_x = (mid, out_x) if unstable(mid) else (in_x, mid)
            return 0.5 * (in_x + out_x)
        w *= EDGE_WINDOW_GROWTH
    return None


def estimate(
    model: DiskModel,
    base: DiskSystem,
    crit: list[CriticalSpeed],
    zones: list[Zone],
    max_rpm: float,
) -> Convergence:
    """Check ``crit`` and the closed edges of ``zones`` on the richer basis."""
    rich_model = richer_model(model)
    rich = assemble(rich_model)
    d = rich_model.discretisation
    details: list[dict[str, Any]] = []
    crit_err = float("nan")
    if crit:
        rc = critical_speeds(rich, rad_s_from_rpm(1.05 * max_rpm))
        errs = []
        for c in crit:
            same = [r for r in rc if (r.n, r.s) == (c.n, c.s)] or rc
            if not same:
                continue
            r = min(same, key=lambda r: abs(r.rpm - c.rpm))
            errs.append(abs(r.rpm - c.rpm) / c.rpm)
            details.append({"what": f"critical ({c.n},{c.s})", "rpm": c.rpm, "richer_rpm": r.rpm})
        crit_err = max(errs, default=float("nan"))
    edge_errs = []
    unchecked = 0
    gtol = 1e-6
    for z in zones:
        for edge, inside_rpm, f_hz, closed in (
            (z.start_rpm, z.peak_rpm, z.start_frequency_hz, not z.open_start),
            (z.end_rpm, z.peak_rpm, z.end_frequency_hz, not z.open_end),
        ):
            if not closed or edge <= 0:
                continue
            g_rich = _growth(rich, edge, z, f_hz, zones)
            if not math.isfinite(g_rich):
                unchecked += 1
                continue
            # Slope of the map's growth rate into the zone (secant edge -> peak).
            span = inside_rpm - edge
            if abs(span) < 1e-9:
                unchecked += 1
                continue
            slope = (z.max_growth_rate_1_s - gtol) / span
            shift = -(g_rich - gtol) / slope
            method = "secant"
            if abs(shift) / edge > CONVERGENCE_WARN:
                located = _richer_edge(rich, z, edge, inside_rpm, f_hz, gtol, zones)
                if located is not None:
                    shift, method = located - edge, "located"
            edge_errs.append(abs(shift) / edge)
            details.append(
                {
                    "what": f"{z.kind} edge",
                    "rpm": edge,
                    "richer_rpm_estimate": edge + shift,
                    "method": method,
                }
            )
    return Convergence(
        nodal_diameters=d.nodal_diameters,
        nodal_circles=d.nodal_circles,
        critical_speed_error=crit_err,
        zone_edge_error=max(edge_errs, default=float("nan")),
        unchecked_edges=unchecked,
        details=tuple(details),
    )
