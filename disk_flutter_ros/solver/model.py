"""The disk model: frozen, validated dataclasses (SI units inside).

A :class:`DiskModel` describes one guided splined saw: the annular plate (geometry and
material), the space-fixed guide pads, the conservative in-plane edge loads, the modal
damping, the discretisation and the speed range of interest. Every field is validated on
construction; a bad value raises :class:`~disk_flutter_ros.errors.ConfigError` naming the
dotted field path and the value.

``to_dict`` / ``from_dict`` use the same keys as the disk description file (see
:mod:`disk_flutter_ros.solver.diskfile`), so a model printed as JSON can be read back.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from ..errors import ConfigError
from .checks import number as _number
from .prestress import TensioningBand, Thermal, bands_from_list, thermal_from_dict

# Physical ranges (issue 18): wide enough for any saw blade (steel: E 2e11 Pa, 7850 kg/m^3;
# guide pads 1e4-1e7 N/m; edge tractions of MPa), narrow enough that the numerics mean
# something (E, k or a traction of 1e300 gave "none in range" and a VIOLATED interlacing
# check, a density of 1e-300 an IndexError).
YOUNGS_MODULUS_RANGE_PA = (1e6, 1e13)
DENSITY_RANGE_KG_M3 = (10.0, 1e5)
MAX_STIFFNESS_N_M = 1e10
MAX_DAMPING_N_S_M = 1e7
MAX_TRACTION_PA = 1e10
MAX_RADIUS_M = 10.0


def _check(path: str, value: object, ok: bool, reason: str) -> None:
    if not ok:
        raise ConfigError(path, value, reason)


def _integer(path: str, value: object, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(path, value, "must be an integer")
    _check(path, value, lo <= value <= hi, f"must be in [{lo}, {hi}]")
    return value


def _section(data: Mapping[str, Any], key: str, path: str) -> Mapping[str, Any]:
    if key not in data:
        raise ConfigError(f"{path}{key}", None, "missing section")
    sec = data[key]
    if not isinstance(sec, Mapping):
        raise ConfigError(f"{path}{key}", sec, "must be a table of key = value")
    return sec


def _build(cls: type, data: Mapping[str, Any], path: str, required: tuple[str, ...]) -> Any:
    """Construct a flat dataclass from a mapping, rejecting unknown and missing keys."""
    if not isinstance(data, Mapping):
        raise ConfigError(path.rstrip("."), data, "must be a table of key = value")
    names = {f.name for f in fields(cls)}
    for key in data:
        if key not in names:
            raise ConfigError(f"{path}{key}", data[key], f"unknown key (known: {sorted(names)})")
    for key in required:
        if key not in data:
            raise ConfigError(f"{path}{key}", None, "missing")
    return cls(**{k: data[k] for k in data}, _path=path)


@dataclass(frozen=True)
class Geometry:
    """Annulus geometry. ``inner_radius_m`` is the spline (arbor) radius."""

    inner_radius_m: float
    outer_radius_m: float
    thickness_m: float
    _path: str = field(default="geometry.", repr=False, compare=False)

    def __post_init__(self) -> None:
        p = self._path
        a = _number(p + "inner_radius_m", self.inner_radius_m)
        b = _number(p + "outer_radius_m", self.outer_radius_m)
        h = _number(p + "thickness_m", self.thickness_m)
        _check(p + "inner_radius_m", a, a > 0, "must be > 0 (a splined disk has a hole)")
        _check(p + "outer_radius_m", b, b > a, f"must be > inner_radius_m = {a}")
        _check(p + "outer_radius_m", b, b <= MAX_RADIUS_M, f"must be <= {MAX_RADIUS_M:g} m")
        _check(p + "thickness_m", h, 0 < h <= 0.1 * (b - a), "must be > 0 and thin: <= (b-a)/10")


@dataclass(frozen=True)
class Material:
    """Isotropic linear-elastic material."""

    youngs_modulus_pa: float
    poisson_ratio: float
    density_kg_m3: float
    _path: str = field(default="material.", repr=False, compare=False)

    def __post_init__(self) -> None:
        p = self._path
        e = _number(p + "youngs_modulus_pa", self.youngs_modulus_pa)
        nu = _number(p + "poisson_ratio", self.poisson_ratio)
        rho = _number(p + "density_kg_m3", self.density_kg_m3)
        lo, hi = YOUNGS_MODULUS_RANGE_PA
        _check(p + "youngs_modulus_pa", e, lo <= e <= hi, f"must be in [{lo:g}, {hi:g}] Pa")
        _check(p + "poisson_ratio", nu, -1.0 < nu < 0.5, "must be in (-1, 0.5)")
        lo, hi = DENSITY_RANGE_KG_M3
        _check(p + "density_kg_m3", rho, lo <= rho <= hi, f"must be in [{lo:g}, {hi:g}] kg/m^3")


@dataclass(frozen=True)
class Guide:
    """A space-fixed guide pad: a linear spring (and optional dashpot) against the plate.

    A point pad has zero spans. An area pad covers ``radius_m +- radial_span_m/2`` and
    ``angle_deg +- angular_span_deg/2``; its stiffness and damping are the totals, spread
    uniformly over the area.
    """

    radius_m: float
    angle_deg: float
    stiffness_n_m: float
    damping_n_s_m: float = 0.0
    radial_span_m: float = 0.0
    angular_span_deg: float = 0.0
    _path: str = field(default="guides[0].", repr=False, compare=False)

    def __post_init__(self) -> None:
        p = self._path
        for name in ("radius_m", "angle_deg", "stiffness_n_m", "damping_n_s_m"):
            _number(p + name, getattr(self, name))
        _number(p + "radial_span_m", self.radial_span_m)
        _number(p + "angular_span_deg", self.angular_span_deg)
        k, c = self.stiffness_n_m, self.damping_n_s_m
        _check(
            p + "stiffness_n_m",
            k,
            0 <= k <= MAX_STIFFNESS_N_M,
            f"must be in [0, {MAX_STIFFNESS_N_M:g}]",
        )
        _check(
            p + "damping_n_s_m",
            c,
            0 <= c <= MAX_DAMPING_N_S_M,
            f"must be in [0, {MAX_DAMPING_N_S_M:g}]",
        )
        _check(p + "radial_span_m", self.radial_span_m, self.radial_span_m >= 0, "must be >= 0")
        _check(
            p + "angular_span_deg",
            self.angular_span_deg,
            0 <= self.angular_span_deg < 360,
            "must be in [0, 360)",
        )

    @property
    def angle_rad(self) -> float:
        return math.radians(self.angle_deg)

    @property
    def is_point(self) -> bool:
        return self.radial_span_m == 0.0 and self.angular_span_deg == 0.0


@dataclass(frozen=True)
class EdgeLoads:
    """Conservative uniform radial in-plane tractions at the edges (Pa, tension > 0)."""

    inner_traction_pa: float = 0.0
    outer_traction_pa: float = 0.0
    _path: str = field(default="edge_loads.", repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("inner_traction_pa", "outer_traction_pa"):
            x = _number(self._path + name, getattr(self, name))
            _check(
                self._path + name,
                x,
                abs(x) <= MAX_TRACTION_PA,
                f"must be in [-{MAX_TRACTION_PA:g}, {MAX_TRACTION_PA:g}] Pa",
            )


@dataclass(frozen=True)
class Damping:
    """Modal (structural, rotating-frame) damping ratio of every flexible mode."""

    modal_damping_ratio: float = 0.0
    _path: str = field(default="damping.", repr=False, compare=False)

    def __post_init__(self) -> None:
        z = _number(self._path + "modal_damping_ratio", self.modal_damping_ratio)
        _check(self._path + "modal_damping_ratio", z, 0 <= z < 1, "must be in [0, 1)")


@dataclass(frozen=True)
class Discretisation:
    """Galerkin basis: free-free plate modes with n = 0..N nodal diameters, s = 0..S circles.

    ``radial_basis_size`` is the number of Legendre polynomials used to compute the
    free-free radial mode shapes themselves (Ritz); it must exceed ``nodal_circles``.

    ``guide_static_correction`` (default on) adds one vector per guide pad to the basis:
    the static deflection of the plate modes left out (all nodal diameters up to
    :data:`~disk_flutter_ros.solver.correction.STATIC_CORRECTION_DIAMETERS`, all radial
    Ritz modes) under the pad's load. A point guide's local compliance is a slowly
    converging modal series (the default disk's guided critical speeds move 0.27 % from
    N = 8 to N = 16, zone edges more); with these vectors N = 8, S = 3 is converged. Off,
    the basis is the plate modes alone.
    """

    nodal_diameters: int = 8
    nodal_circles: int = 3
    radial_basis_size: int = 18
    guide_static_correction: bool = True
    _path: str = field(default="discretisation.", repr=False, compare=False)

    def __post_init__(self) -> None:
        p = self._path
        _integer(p + "nodal_diameters", self.nodal_diameters, 1, 40)
        _integer(p + "nodal_circles", self.nodal_circles, 0, 20)
        _integer(p + "radial_basis_size", self.radial_basis_size, self.nodal_circles + 4, 60)
        if not isinstance(self.guide_static_correction, bool):
            raise ConfigError(
                p + "guide_static_correction", self.guide_static_correction, "must be true or false"
            )

    def to_dict(self) -> dict[str, Any]:
        """The disk file's keys; ``guide_static_correction`` only when off (so a disk
        file without it, and its map hash, read as before the option existed)."""
        out: dict[str, Any] = {
            "nodal_diameters": self.nodal_diameters,
            "nodal_circles": self.nodal_circles,
            "radial_basis_size": self.radial_basis_size,
        }
        if not self.guide_static_correction:
            out["guide_static_correction"] = False
        return out


@dataclass(frozen=True)
class SpeedRange:
    """Speed range of the map (rpm at the edge; 0 to ``max_speed_rpm``)."""

    max_speed_rpm: float
    _path: str = field(default="speed.", repr=False, compare=False)

    def __post_init__(self) -> None:
        v = _number(self._path + "max_speed_rpm", self.max_speed_rpm)
        _check(self._path + "max_speed_rpm", v, 0 < v <= 1e5, "must be in (0, 1e5]")

    @property
    def max_speed_rad_s(self) -> float:
        return self.max_speed_rpm * math.pi / 30.0


@dataclass(frozen=True)
class DiskModel:
    """A guided splined disk: everything the solver needs, validated."""

    geometry: Geometry
    material: Material
    speed: SpeedRange
    guides: tuple[Guide, ...] = ()
    edge_loads: EdgeLoads = field(default_factory=EdgeLoads)
    damping: Damping = field(default_factory=Damping)
    discretisation: Discretisation = field(default_factory=Discretisation)
    name: str = "disk"
    #: Residual and thermal in-plane eigenstrains (see :mod:`.prestress`); none by default.
    thermal: Thermal | None = None
    tensioning: tuple[TensioningBand, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.guides, tuple):
            raise ConfigError("guides", self.guides, "must be a tuple of Guide")
        b = self.geometry.outer_radius_m
        a = self.geometry.inner_radius_m
        for i, g in enumerate(self.guides):
            lo = g.radius_m - g.radial_span_m / 2
            hi = g.radius_m + g.radial_span_m / 2
            _check(
                f"guides[{i}].radius_m",
                g.radius_m,
                a <= lo and hi <= b,
                f"the pad must lie on the plate, between {a} and {b} m",
            )
        if not isinstance(self.name, str):
            raise ConfigError("name", self.name, "must be a string")
        if self.thermal is not None:
            if not isinstance(self.thermal, Thermal):
                raise ConfigError("thermal", self.thermal, "must be a Thermal")
            r = self.thermal.radii_m
            _check(
                "thermal.radii_m",
                list(r),
                a <= r[0] and r[-1] <= b,
                f"must lie on the plate, between {a} and {b} m",
            )
        if not isinstance(self.tensioning, tuple):
            raise ConfigError("tensioning", self.tensioning, "must be a tuple of TensioningBand")
        for i, band in enumerate(self.tensioning):
            _check(
                f"tensioning[{i}].radius_m",
                band.radius_m,
                a <= band.radius_m - band.width_m / 2 and band.radius_m + band.width_m / 2 <= b,
                f"the band must lie on the plate, between {a} and {b} m",
            )

    # -- derived quantities -------------------------------------------------------------
    @property
    def flexural_rigidity(self) -> float:
        """D = E h^3 / (12 (1 - nu^2)), N m."""
        m, h = self.material, self.geometry.thickness_m
        return m.youngs_modulus_pa * h**3 / (12.0 * (1.0 - m.poisson_ratio**2))

    @property
    def mass_per_area(self) -> float:
        """rho h, kg/m^2."""
        return self.material.density_kg_m3 * self.geometry.thickness_m

    # -- (de)serialisation -----------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain data with the disk file's keys (SI, unit in every key)."""

        def flat(obj: Any) -> dict[str, Any]:
            return {k: v for k, v in asdict(obj).items() if not k.startswith("_")}

        return {
            "name": self.name,
            "geometry": flat(self.geometry),
            "material": flat(self.material),
            "guides": [flat(g) for g in self.guides],
            "edge_loads": flat(self.edge_loads),
            "damping": flat(self.damping),
            "discretisation": self.discretisation.to_dict(),
            "speed": flat(self.speed),
        } | self._prestress_dict()

    def _prestress_dict(self) -> dict[str, Any]:
        """The eigenstrain sections, only when present (a nominal disk's dict, and so its
        map hash, is what it was before they existed)."""
        out: dict[str, Any] = {}
        if self.thermal is not None:
            out["thermal"] = self.thermal.to_dict()
        if self.tensioning:
            out["tensioning"] = [band.to_dict() for band in self.tensioning]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DiskModel:
        """Validate and build a model from plain data (as read from a disk file)."""
        if not isinstance(data, Mapping):
            raise ConfigError("disk", data, "must be a table")
        known = {"name", "geometry", "material", "guides", "edge_loads", "damping"}
        known |= {"discretisation", "speed", "thermal", "tensioning"}
        for key in data:
            if key not in known:
                raise ConfigError(key, data[key], f"unknown section (known: {sorted(known)})")
        guides_raw = data.get("guides", [])
        if not isinstance(guides_raw, list | tuple):
            raise ConfigError("guides", guides_raw, "must be a list of guide tables")
        guides = tuple(
            _build(Guide, g, f"guides[{i}].", ("radius_m", "angle_deg", "stiffness_n_m"))
            for i, g in enumerate(guides_raw)
        )
        geometry = _build(
            Geometry,
            _section(data, "geometry", ""),
            "geometry.",
            ("inner_radius_m", "outer_radius_m", "thickness_m"),
        )
        material = _build(
            Material,
            _section(data, "material", ""),
            "material.",
            ("youngs_modulus_pa", "poisson_ratio", "density_kg_m3"),
        )
        speed = _build(SpeedRange, _section(data, "speed", ""), "speed.", ("max_speed_rpm",))
        optional = {
            "edge_loads": EdgeLoads,
            "damping": Damping,
            "discretisation": Discretisation,
        }
        extra = {
            key: _build(kind, data[key], f"{key}.", ())
            for key, kind in optional.items()
            if key in data
        }
        return cls(
            geometry=geometry,
            material=material,
            speed=speed,
            guides=guides,
            name=data.get("name", "disk"),
            thermal=thermal_from_dict(data["thermal"]) if "thermal" in data else None,
            tensioning=bands_from_list(data.get("tensioning", [])),
            **extra,
        )
