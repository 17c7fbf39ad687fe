"""What a flutter map costs to compute, estimated before it is computed, and the bounds a
model must keep to be computed unasked (a disk model read from a bag) or at all (a disk
file, a node's ``disk_file``).

The map's time is dominated by the eigen solves of the first-order system of the Galerkin
basis: ``(2N + 1)(S + 1)`` plate modes for N nodal diameters and S nodal circles, a dense
solve of twice that size per speed, about 140 speeds. Measured on the project's 2-core
machine (one BLAS thread): 68 modes (the default disk, N = 8, S = 3) 1.6 s, 150 modes
10 s, 231 modes 31 s: about ``1.6 s x (modes / 68)^2.5``.
"""

from __future__ import annotations

from ..errors import ConfigError
from .model import DiskModel

#: Modes of the embedded default disk's basis (N = 8, S = 3) and its map's time (s).
REFERENCE_MODES = 68
REFERENCE_TIME_S = 1.6
#: Most modes a disk model read from a bag may ask for (about 15 s of map): a bigger one
#: is computed only when asked, with --map (a map file) or --disk.
MAX_BAG_MODES = 160
#: Most modes any map is computed with (about 2.5 minutes): beyond that the solver would run
#: for hours (N = 40, S = 20: 1701 modes, about 50 minutes to days on this machine).
MAX_MODES = 420


def basis_modes(model: DiskModel) -> int:
    """Plate modes of the model's Galerkin basis: (2N + 1)(S + 1)."""
    d = model.discretisation
    return (2 * d.nodal_diameters + 1) * (d.nodal_circles + 1)


def estimated_map_time_s(model: DiskModel) -> float:
    """Rough time of the model's flutter map on the reference machine (s)."""
    return REFERENCE_TIME_S * (basis_modes(model) / REFERENCE_MODES) ** 2.5


def check_map_cost(model: DiskModel, limit: int = MAX_MODES, what: str = "") -> None:
    """Raise ConfigError (one line: the fields, their values, the estimate) when the
    model's basis has more than ``limit`` modes."""
    modes = basis_modes(model)
    if modes <= limit:
        return
    d = model.discretisation
    minutes = estimated_map_time_s(model) / 60.0
    raise ConfigError(
        "discretisation",
        {"nodal_diameters": d.nodal_diameters, "nodal_circles": d.nodal_circles},
        f"{modes} basis modes, a flutter map of about {minutes:.0f} min; {what}at most "
        f"{limit} modes ((2 nodal_diameters + 1)(nodal_circles + 1)) are computed",
    )
