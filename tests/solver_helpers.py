"""Small model builders shared by the solver tests."""

from __future__ import annotations

from disk_flutter_ros.solver.model import (
    Damping,
    Discretisation,
    DiskModel,
    EdgeLoads,
    Geometry,
    Guide,
    Material,
    SpeedRange,
)


def plate(
    a: float = 0.075,
    b: float = 0.28,
    h: float = 0.0017,
    nu: float = 0.3,
    guides: tuple[Guide, ...] = (),
    zeta: float = 0.0,
    N: int = 8,
    S: int = 3,
    basis: int = 18,
    max_rpm: float = 3000.0,
    inner_pa: float = 0.0,
    outer_pa: float = 0.0,
) -> DiskModel:
    return DiskModel(
        geometry=Geometry(a, b, h),
        material=Material(2.0e11, nu, 7850.0),
        speed=SpeedRange(max_rpm),
        guides=guides,
        edge_loads=EdgeLoads(inner_pa, outer_pa),
        damping=Damping(zeta),
        discretisation=Discretisation(N, S, basis),
    )


def four_guides(k: float = 5e5, c: float = 0.0) -> tuple[Guide, ...]:
    return tuple(Guide(r, ang, k, c) for ang in (-10.0, 10.0) for r in (0.265, 0.2))
