"""The whole analysis of one disk: sweep, tracking, critical speeds, zones -> FlutterMap."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..threads import blas_limited
from ..vocabulary import mode_key
from .convergence import estimate
from .critical import (
    critical_speeds,
    describe_rigid_motion,
    free_rigid_motions,
    interlacing_check,
    loaded_rigid_motions,
    static_instability,
)
from .eigen import ModeSet, mode_set, rad_s_from_rpm
from .flutter_map import FlutterMap
from .model import DiskModel
from .system import DiskSystem, assemble
from .tracking import track, track_paths
from .zones import ZoneOptions, find_zones

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class SweepOptions:
    """How the speed range is swept.

    grid_step_rpm: spacing of the labelled eigen-solutions (Campbell diagram, tracking).
    zones: tolerances of the zone search (edges are bisected, not read off the grid).
    """

    grid_step_rpm: float = 60.0
    zones: ZoneOptions = field(default_factory=ZoneOptions)

    def __post_init__(self) -> None:
        if not (isinstance(self.grid_step_rpm, int | float) and 0 < self.grid_step_rpm <= 1000):
            raise ConfigError("grid_step_rpm", self.grid_step_rpm, "must be in (0, 1000]")


def speed_grid(max_rpm: float, step_rpm: float) -> np.ndarray:
    count = max(int(np.ceil(max_rpm / step_rpm)), 2) + 1
    return np.linspace(0.0, max_rpm, count)


def sweep(
    system: DiskSystem, speeds_rpm: np.ndarray, progress: Progress | None = None
) -> list[ModeSet]:
    """Labelled eigen-solutions at each speed (rpm)."""
    out = []
    for i, rpm in enumerate(speeds_rpm):
        out.append(mode_set(system, rad_s_from_rpm(float(rpm))))
        if progress is not None:
            progress(i + 1, len(speeds_rpm))
    return out


def rigid_body_warnings(system: DiskSystem) -> list[str]:
    """Plain words on the rigid-body motions: those left free (zero stiffness at every
    speed, decided from the stiffness) and those the edge loads stiffen or soften."""
    out = []
    loaded = loaded_rigid_motions(system)
    if loaded:
        parts = ", ".join(
            f"{name} omega^2 = {w2:.6g} rad^2/s^2"
            + (" (statically unstable without guides)" if w2 < 0 else "")
            for name, w2 in loaded
        )
        out.append(
            f"the edge loads (dead tractions) give rigid-body motions a stiffness: {parts}. "
            "They are not free: they are included in the critical speeds, the zones and the "
            "interlacing bound like any mode."
        )
    Z = free_rigid_motions(system)
    if Z.shape[1] == 0:
        return out
    motions = ", ".join(describe_rigid_motion(system, z) for z in Z.T)
    where = "no guides" if not system.model.guides else "the guides"
    out.append(
        f"rigid-body motion left free by {where}: {motions}. It has zero stiffness at every "
        "speed (a zero-frequency eigenvalue, critical at all speeds); it is physics, not a "
        "numerical artefact, and is excluded from the zones."
    )
    return out


@blas_limited
def compute_map(
    model: DiskModel,
    options: SweepOptions | None = None,
    progress: Progress | None = None,
    max_rpm: float | None = None,
) -> FlutterMap:
    """Compute the flutter map of ``model`` from 0 to ``max_rpm`` (default: the model's)."""
    options = options or SweepOptions()
    top = model.speed.max_speed_rpm if max_rpm is None else float(max_rpm)
    if not (0 < top <= 1e5):
        raise ConfigError("max_rpm", max_rpm, "must be in (0, 1e5]")
    system = assemble(model)
    grid = speed_grid(top, options.grid_step_rpm)
    sets = sweep(system, grid, progress)
    paths = track_paths(sets)
    branches = track(sets, paths)
    max_rad_s = rad_s_from_rpm(top)
    crit = critical_speeds(system, max_rad_s)
    search = find_zones(
        system,
        sets,
        paths,
        [c.rpm for c in crit],
        options.zones,
        critical_modes=[(c.n, c.s) for c in crit],
    )
    zones, extra = search.zones, search.evaluations
    buckled = static_instability(system)
    warnings = ([buckled] if buckled else []) + rigid_body_warnings(system)
    if search.unresolved_rpm > 0:
        warnings.append(
            f"zone search stopped at its solve budget (zones.solve_budget_per_grid_point = "
            f"{options.zones.solve_budget_per_grid_point}): some zone edges are bracketed only "
            f"to {search.unresolved_rpm:.2f} rpm, not {options.zones.edge_tolerance_rpm:g} rpm"
        )
    if any(z.open_end for z in zones):
        warnings.append(f"an instability zone reaches the end of the range ({top:g} rpm)")
    convergence = estimate(model, system, crit, zones, top)
    warnings.extend(convergence.warnings())
    natural = {
        mode_key(n, s): float(np.sqrt(w2) / (2 * np.pi))
        for n, modes in enumerate(system.basis.modes)
        for s, w2 in enumerate(modes.omega2)
    }
    return FlutterMap(
        model=model,
        max_rpm=top,
        natural_frequencies_hz=natural,
        critical_speeds=tuple(crit),
        unguided_critical_speeds=tuple(critical_speeds(system, max_rad_s, guided=False)),
        zones=tuple(zones),
        branches=tuple(branches),
        interlacing=interlacing_check(system, max_rad_s),
        warnings=tuple(warnings),
        eigen_solves=len(sets) + extra,
        local_eigen_solves=search.local_evaluations,
        convergence=convergence,
    )
