"""Disk description files (TOML, SI units, unit in every key) and quick overrides."""

from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import ConfigError, DiskFileError
from .model import DiskModel

DEFAULT_DISK_RESOURCE = "default_disk.toml"


#: Largest disk file read (bytes): a disk description is about 1 KB.
MAX_DISK_FILE_BYTES = 1 << 20


def _parse(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DiskFileError(f"{source}: not valid TOML ({exc})") from exc
    except RecursionError:
        raise DiskFileError(f"{source}: not a disk file (TOML nested too deeply)") from None


def default_disk_data() -> dict[str, Any]:
    """Raw data of the embedded default disk."""
    text = resources.files("disk_flutter_ros.data").joinpath(DEFAULT_DISK_RESOURCE).read_text()
    return _parse(text, f"<embedded {DEFAULT_DISK_RESOURCE}>")


def read_disk_data(path: str | Path | None) -> dict[str, Any]:
    """Raw data of a disk file, or of the embedded default disk when ``path`` is None."""
    if path is None:
        return default_disk_data()
    p = Path(path)
    text = read_text_file(p, "disk file", MAX_DISK_FILE_BYTES, DiskFileError)
    return _parse(text, str(p))


def read_text_file(p: Path, what: str, max_bytes: int, error: type[Exception]) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``; else ``error`` with one
    line naming the file (a FIFO, a device, a huge or binary file are refused)."""
    if p.exists() and not p.is_file() and not p.is_dir():  # a FIFO would block for ever
        raise error(f"{p}: cannot read {what} (not a regular file)")
    try:
        with open(p, "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{p}: cannot read {what} ({exc.strerror})") from exc
    if len(data) > max_bytes:
        raise error(f"{p}: not a {what}: larger than {max_bytes} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{p}: not a {what}: not UTF-8 text (byte {exc.start})") from None


def load_disk(path: str | Path | None = None) -> DiskModel:
    """Load and validate a disk file (None: the embedded default disk)."""
    data = read_disk_data(path)
    try:
        return DiskModel.from_dict(data)
    except ConfigError as exc:
        where = "embedded default disk" if path is None else str(path)
        raise ConfigError(exc.field, exc.value, f"{exc.reason} (in {where})") from exc


@dataclass(frozen=True)
class Overrides:
    """Command-line overrides of a disk file (None: keep the file's value)."""

    inner_radius_m: float | None = None
    outer_radius_m: float | None = None
    thickness_m: float | None = None
    youngs_modulus_pa: float | None = None
    poisson_ratio: float | None = None
    density_kg_m3: float | None = None
    no_guides: bool = False
    guides: tuple[tuple[float, float, float], ...] = ()
    max_speed_rpm: float | None = None
    #: (radius m, temperature rise K) points of --temperature-rise-k (replace the file's)
    temperature_rise: tuple[tuple[float, float], ...] = ()
    #: (radius m, width m, eigenstrain) of each --tension-band (replace the file's bands)
    tension_bands: tuple[tuple[float, float, float], ...] = ()

    def apply(self, data: dict[str, Any]) -> dict[str, Any]:
        out = copy.deepcopy(data)
        for section, keys in (
            ("geometry", ("inner_radius_m", "outer_radius_m", "thickness_m")),
            ("material", ("youngs_modulus_pa", "poisson_ratio", "density_kg_m3")),
            ("speed", ("max_speed_rpm",)),
        ):
            for key in keys:
                value = getattr(self, key)
                if value is not None:
                    out.setdefault(section, {})[key] = value
        if self.no_guides:
            out["guides"] = []
        if self.guides:  # the guide set given on the command line replaces the file's
            out["guides"] = [
                {"radius_m": r, "angle_deg": a, "stiffness_n_m": k} for r, a, k in self.guides
            ]
        if self.temperature_rise:  # keeps the file's expansion coefficient, if any
            thermal = out.setdefault("thermal", {})
            thermal["radii_m"] = [r for r, _ in self.temperature_rise]
            thermal["temperature_rise_k"] = [t for _, t in self.temperature_rise]
        if self.tension_bands:
            out["tensioning"] = [
                {"radius_m": r, "width_m": w, "eigenstrain": e} for r, w, e in self.tension_bands
            ]
        return out


def parse_guide(text: str) -> tuple[float, float, float]:
    """Parse ``R_M,ANGLE_DEG,STIFFNESS_N_M`` (the ``--guide`` flag)."""
    parts = text.split(",")
    if len(parts) != 3:
        raise ConfigError("--guide", text, "expected R_M,ANGLE_DEG,STIFFNESS_N_M")
    try:
        r, a, k = (float(p) for p in parts)
    except ValueError as exc:
        raise ConfigError("--guide", text, "expected three numbers") from exc
    return r, a, k


def parse_temperature_rise(text: str) -> tuple[tuple[float, float], ...]:
    """Parse ``R:T,R:T,...`` (the ``--temperature-rise-k`` flag: radius m, rise K)."""
    points = []
    for part in text.split(","):
        r, sep, t = part.partition(":")
        try:
            if not sep:
                raise ValueError(part)
            points.append((float(r), float(t)))
        except ValueError as exc:
            raise ConfigError(
                "--temperature-rise-k", text, "expected R_M:RISE_K,R_M:RISE_K,... (numbers)"
            ) from exc
    return tuple(points)


def parse_tension_band(text: str) -> tuple[float, float, float]:
    """Parse ``R_M,WIDTH_M,EIGENSTRAIN`` (the ``--tension-band`` flag)."""
    parts = text.split(",")
    try:
        if len(parts) != 3:
            raise ValueError(text)
        r, w, e = (float(p) for p in parts)
    except ValueError as exc:
        raise ConfigError("--tension-band", text, "expected R_M,WIDTH_M,EIGENSTRAIN") from exc
    return r, w, e
