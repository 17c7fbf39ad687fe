"""FlutterMap: the precomputed artefact the monitor queries, as versioned JSON.

It carries the model it was computed for (and a hash of it), the tracked Campbell
branches, critical speeds, instability zones, the interlacing check and warnings.
Queries at a speed (rpm at the edge): predicted lines, zone membership, distance to the
nearest zone or critical speed, and stable windows with a margin.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import MapError
from ..vocabulary import ZoneKind
from .convergence import Convergence
from .critical import CriticalSpeed, InterlacingCheck
from .model import DiskModel
from .tracking import Branch
from .zones import Zone

SCHEMA = "disk_flutter_ros/flutter_map"
#: 2: the zones of the guide pads' static correction (``guide_static_correction``): a map of
#: version 1 has the same keys but was computed without it, 0.05-1 % off in its zone edges.
SCHEMA_VERSION = 2
#: Key of the SHA-256 of the map file's whole content (every other key, canonical JSON):
#: written by save(), checked by load(), so a map whose zones were deleted or edited is
#: refused (model_sha256 covers only the disk).
CONTENT_KEY = "content_sha256"
#: Largest map file read (bytes); the default disk's map is about 1 MB.
MAX_MAP_FILE_BYTES = 256 << 20


def content_hash(d: dict[str, Any]) -> str:
    """SHA-256 of a map dict's canonical JSON without its ``content_sha256`` key."""
    body = {k: v for k, v in d.items() if k != CONTENT_KEY}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def _check_zones(zones: tuple[Zone, ...], max_rpm: float, source: str) -> None:
    """A zone read from a file must be one the solver could have produced: a known kind,
    finite edges 0 <= start < end <= max_rpm, a finite frequency and growth rate."""
    for i, z in enumerate(zones):
        where = f"{source}: zone {i} ({z.kind} {z.start_rpm!r}-{z.end_rpm!r} rpm)"
        values = (z.start_rpm, z.end_rpm, z.frequency_hz, z.max_growth_rate_1_s, z.peak_rpm)
        if not all(math.isfinite(v) for v in values):
            raise MapError(f"{where}: its edges, frequency and growth rate must be finite")
        if not 0.0 <= z.start_rpm < z.end_rpm <= max_rpm * (1 + 1e-9):
            raise MapError(f"{where}: needs 0 <= start_rpm < end_rpm <= max_rpm = {max_rpm:g}")
        if z.frequency_hz < 0 or z.max_growth_rate_1_s < 0:
            raise MapError(f"{where}: frequency and growth rate must be >= 0")


def model_hash(model: DiskModel) -> str:
    """SHA-256 of the model's canonical JSON: identifies the disk a map was made for."""
    text = json.dumps(model.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class PredictedLine:
    """A predicted spectral line at one speed."""

    label: str
    freq_hz: float
    growth_rate_1_s: float
    branch: int = -1


@dataclass(frozen=True)
class SpeedWindow:
    """A stable speed interval [start_rpm, end_rpm]."""

    start_rpm: float
    end_rpm: float

    def contains(self, rpm: float) -> bool:
        return self.start_rpm <= rpm <= self.end_rpm

    def clamp(self, rpm: float) -> float:
        return min(max(rpm, self.start_rpm), self.end_rpm)


@dataclass(frozen=True)
class FlutterMap:
    """Precomputed flutter map of one disk model (see module docstring)."""

    model: DiskModel
    max_rpm: float
    natural_frequencies_hz: dict[str, float]
    critical_speeds: tuple[CriticalSpeed, ...]
    unguided_critical_speeds: tuple[CriticalSpeed, ...]
    zones: tuple[Zone, ...]
    branches: tuple[Branch, ...]
    interlacing: InterlacingCheck
    warnings: tuple[str, ...] = ()
    eigen_solves: int = 0
    #: Partial eigen-solves (a frequency window, between the dense ``eigen_solves``).
    local_eigen_solves: int = 0
    #: Error estimate of the discretisation (a richer basis at the critical speeds and
    #: zone edges); None for maps written before it existed.
    convergence: Convergence | None = None

    # -- queries ------------------------------------------------------------------------
    @property
    def flutter_zones(self) -> tuple[Zone, ...]:
        return tuple(z for z in self.zones if z.kind == ZoneKind.FLUTTER)

    @property
    def divergence_zones(self) -> tuple[Zone, ...]:
        return tuple(z for z in self.zones if z.kind == ZoneKind.DIVERGENCE)

    @property
    def model_sha256(self) -> str:
        return model_hash(self.model)

    @cached_property
    def _line_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[str, ...]]:
        """All branches on one speed grid (NaN where a branch is absent), for fast queries."""
        grid = np.unique(np.concatenate([b.speed_rpm for b in self.branches] or [np.zeros(0)]))
        F = np.full((len(self.branches), grid.size), np.nan)
        G = np.full_like(F, np.nan)
        for i, b in enumerate(self.branches):
            idx = np.searchsorted(grid, b.speed_rpm)
            F[i, idx] = b.freq_hz
            G[i, idx] = b.growth_rate_1_s
        return grid, F, G, tuple(b.label for b in self.branches)

    def predicted_lines(self, speed_rpm: float) -> list[PredictedLine]:
        """Lines (Hz, labelled) at ``speed_rpm``, interpolated along the tracked branches.

        ``PredictedLine.branch`` is the index of the branch in ``branches`` (labels name a
        family, they do not identify a line).
        """
        grid, F, G, labels = self._line_table
        if grid.size == 0 or not grid[0] <= speed_rpm <= grid[-1]:
            return []
        k = int(np.clip(np.searchsorted(grid, speed_rpm) - 1, 0, max(grid.size - 2, 0)))
        if grid.size == 1:
            w, k1 = 0.0, k
        else:
            k1 = k + 1
            w = (speed_rpm - grid[k]) / (grid[k1] - grid[k])
        f = (1 - w) * F[:, k] + w * F[:, k1]
        g = (1 - w) * G[:, k] + w * G[:, k1]
        ok = np.flatnonzero(np.isfinite(f))
        order = ok[np.argsort(f[ok], kind="stable")]
        return [PredictedLine(labels[i], float(f[i]), float(g[i]), int(i)) for i in order]

    def zone_at(self, speed_rpm: float) -> Zone | None:
        """The zone containing ``speed_rpm`` (the fastest-growing one if several), or None."""
        inside = [z for z in self.zones if z.contains(speed_rpm)]
        return max(inside, key=lambda z: z.max_growth_rate_1_s) if inside else None

    def nearest_zone(self, speed_rpm: float) -> tuple[Zone | None, float]:
        """The nearest zone and the distance to it in rpm (0 inside, inf without zones)."""
        best: tuple[Zone | None, float] = (None, math.inf)
        for z in self.zones:
            d = max(z.start_rpm - speed_rpm, speed_rpm - z.end_rpm, 0.0)
            if d < best[1]:
                best = (z, d)
        return best

    def nearest_critical(self, speed_rpm: float) -> tuple[CriticalSpeed | None, float]:
        """The nearest (guided) critical speed and the distance to it in rpm."""
        best: tuple[CriticalSpeed | None, float] = (None, math.inf)
        for c in self.critical_speeds:
            d = abs(c.rpm - speed_rpm)
            if d < best[1]:
                best = (c, d)
        return best

    def safe_windows(
        self,
        margin_rpm: float,
        min_rpm: float = 0.0,
        max_rpm: float | None = None,
        critical_margin_rpm: float | None = None,
    ) -> list[SpeedWindow]:
        """Stable speed windows inside [min_rpm, max_rpm], ``margin_rpm`` clear of every
        zone (and ``critical_margin_rpm`` clear of every critical speed, if given).
        The map's range bounds ``max_rpm``: beyond it nothing is known.
        """
        if margin_rpm < 0 or not math.isfinite(margin_rpm):
            raise MapError(f"margin_rpm = {margin_rpm!r}: must be finite and >= 0")
        hi = self.max_rpm if max_rpm is None else min(max_rpm, self.max_rpm)
        blocked = [(z.start_rpm - margin_rpm, z.end_rpm + margin_rpm) for z in self.zones]
        if critical_margin_rpm is not None:
            blocked += [
                (c.rpm - critical_margin_rpm, c.rpm + critical_margin_rpm)
                for c in self.critical_speeds
            ]
        blocked.sort()
        windows = []
        cursor = min_rpm
        for lo, up in blocked:
            if lo > cursor:
                windows.append(SpeedWindow(cursor, min(lo, hi)))
            cursor = max(cursor, up)
            if cursor >= hi:
                break
        if cursor < hi:
            windows.append(SpeedWindow(cursor, hi))
        return [w for w in windows if w.end_rpm > w.start_rpm]

    # -- (de)serialisation -----------------------------------------------------------------
    def summary(self, compute_time_s: float) -> str:
        """The map in words (disk, critical speeds, zones, interlacing, warnings), as
        ``disk-flutter map`` prints it; ``compute_time_s``: how long the map took, s."""
        from .summary import map_summary

        return map_summary(self, compute_time_s)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "schema_version": SCHEMA_VERSION,
            "model_sha256": self.model_sha256,
            "disk": self.model.to_dict(),
            "max_rpm": self.max_rpm,
            "natural_frequencies_hz": dict(self.natural_frequencies_hz),
            "critical_speeds_rpm": [c.to_dict() for c in self.critical_speeds],
            "unguided_critical_speeds_rpm": [c.to_dict() for c in self.unguided_critical_speeds],
            "flutter_zones": [z.to_dict() for z in self.flutter_zones],
            "divergence_zones": [z.to_dict() for z in self.divergence_zones],
            "interlacing": self.interlacing.to_dict(),
            "warnings": list(self.warnings),
            "eigen_solves": self.eigen_solves,
            "local_eigen_solves": self.local_eigen_solves,
            "convergence": None if self.convergence is None else self.convergence.to_dict(),
            "branches": [b.to_dict() for b in self.branches],
        }

    @classmethod
    def from_dict(cls, d: Any, source: str = "map") -> FlutterMap:
        if not isinstance(d, dict):
            raise MapError(f"{source}: not a JSON object")
        if d.get("schema") != SCHEMA:
            raise MapError(f"{source}: schema = {d.get('schema')!r}, expected {SCHEMA!r}")
        if d.get("schema_version") != SCHEMA_VERSION:
            raise MapError(
                f"{source}: schema_version = {d.get('schema_version')!r}, this program reads "
                f"{SCHEMA_VERSION}; recompute the map with disk-flutter map --out"
            )
        try:
            model = DiskModel.from_dict(d["disk"])
            if d["model_sha256"] != model_hash(model):
                raise MapError(f"{source}: model_sha256 does not match the embedded disk model")

            def crit(items: list[dict[str, Any]]) -> tuple[CriticalSpeed, ...]:
                return tuple(
                    CriticalSpeed(
                        int(c["n"]),
                        int(c["s"]),
                        float(c["speed_rad_s"])
                        if "speed_rad_s" in c
                        else float(c["rpm"]) * math.pi / 30,
                    )
                    for c in items
                )

            inter = d["interlacing"]
            max_rpm = float(d["max_rpm"])
            if not (math.isfinite(max_rpm) and max_rpm > 0):
                raise MapError(f"{source}: max_rpm = {max_rpm!r}: must be finite and > 0")
            zones = tuple(
                sorted(
                    (Zone.from_dict(z) for z in d["flutter_zones"] + d["divergence_zones"]),
                    key=lambda z: z.start_rpm,
                )
            )
            _check_zones(zones, max_rpm, source)
            if CONTENT_KEY in d and d[CONTENT_KEY] != content_hash(d):
                raise MapError(
                    f"{source}: {CONTENT_KEY} does not match the map's content (the file was "
                    "edited or damaged): recompute it with disk-flutter map --out"
                )
            return cls(
                model=model,
                max_rpm=max_rpm,
                natural_frequencies_hz={
                    str(k): float(v) for k, v in d["natural_frequencies_hz"].items()
                },
                critical_speeds=crit(d["critical_speeds_rpm"]),
                unguided_critical_speeds=crit(d["unguided_critical_speeds_rpm"]),
                zones=zones,
                branches=tuple(Branch.from_dict(b) for b in d["branches"]),
                interlacing=InterlacingCheck(
                    first_critical_rpm=inter["first_critical_rpm"],
                    bound_rpm=inter["bound_rpm"],
                    constraints=int(inter["constraints"]),
                    holds=bool(inter["holds"]),
                ),
                warnings=tuple(str(w) for w in d["warnings"]),
                eigen_solves=int(d.get("eigen_solves", 0)),
                local_eigen_solves=int(d.get("local_eigen_solves", 0)),
                convergence=(
                    Convergence.from_dict(d["convergence"])
                    if d.get("convergence") is not None
                    else None
                ),
            )
        except MapError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise MapError(f"{source}: malformed map ({type(exc).__name__}: {exc})") from exc

    def save(self, path: str | Path) -> None:
        """Write the map as JSON with the checksum of its whole content (CONTENT_KEY)."""
        d = self.to_dict()
        d[CONTENT_KEY] = content_hash(d)
        Path(path).write_text(json.dumps(d, indent=1, allow_nan=False) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> FlutterMap:
        """Read a map file written by save(): refused with one line (MapError) if it cannot
        be read, is not UTF-8 JSON (binary, nested too deeply, 100k-digit numbers), lacks
        or fails its content checksum, or holds zones the solver could not have made."""
        from .diskfile import read_text_file

        p = Path(path)
        text = read_text_file(p, "map file", MAX_MAP_FILE_BYTES, MapError)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise MapError(f"{p}: not valid JSON (line {exc.lineno}: {exc.msg})") from exc
        except RecursionError:
            raise MapError(f"{p}: not a map file (JSON nested too deeply)") from None
        except ValueError as exc:  # e.g. an integer of more than 4300 digits
            raise MapError(f"{p}: not a map file ({str(exc)[:120]})") from None
        if isinstance(data, dict) and CONTENT_KEY not in data and data.get("schema") == SCHEMA:
            fmap = cls.from_dict(data, source=str(p))  # the other checks first
            raise MapError(
                f"{p}: no {CONTENT_KEY} (the checksum of the whole map): not written by this "
                f"version, or edited; recompute it with disk-flutter map --out "
                f"({fmap.model.name!r})"
            )
        return cls.from_dict(data, source=str(p))
