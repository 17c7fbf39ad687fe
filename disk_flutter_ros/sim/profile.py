"""Speed profiles: a small language of hold / ramp / cut segments.

Text form, segments separated by ``;`` (or new lines in a file, ``#`` starts a comment)::

    hold 1500 2s; ramp 1500 2600 10s; hold 2600 5s; cut 3s -2e6; ramp 2600 0 8s

- ``hold RPM DURATION``: constant speed.
- ``ramp FROM TO DURATION`` (or ``ramp TO DURATION``, from the current speed): linear in
  time. ``FROM`` must equal the speed at the end of the previous segment (no jumps).
- ``cut DURATION TRACTION_PA``: hold the current speed while an in-plane uniform radial
  traction acts on the outer edge (Pa, tension > 0, so cutting is negative = compressive).
  It is added to the model's own edge loads: K += traction_pa * k_edge_outer.

Units: a speed may carry ``rpm``; a duration ``s`` (default), ``ms`` or ``min``; a
traction ``pa`` (default), ``kpa`` or ``mpa`` (case-insensitive). Errors are
:class:`~disk_flutter_ros.errors.ConfigError` naming the segment, the token and its value.

A profile file is either plain text in this language, or TOML with a ``profile`` string
or a ``[[segments]]`` array of tables with keys ``kind`` and ``rpm`` / ``from_rpm``,
``to_rpm`` / ``duration_s`` / ``traction_pa``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError

FloatArray = npt.NDArray[np.float64]

#: Largest speed a profile may ask for (rpm).
MAX_PROFILE_RPM = 1e5
#: Largest single-segment duration (s).
MAX_SEGMENT_S = 1e6
#: Largest |traction| of a cut (Pa).
MAX_TRACTION_PA = 1e10

_DURATION_UNITS = {"ms": 1e-3, "s": 1.0, "min": 60.0}
_TRACTION_UNITS = {"mpa": 1e6, "kpa": 1e3, "pa": 1.0}
_KINDS = ("hold", "ramp", "cut")


def _fmt(x: float) -> str:
    """Shortest text that reads back as exactly ``x``."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


@dataclass(frozen=True)
class Segment:
    """One profile segment.

    Parameters
    ----------
    kind : {"hold", "ramp", "cut"}
    duration_s : float
        Length of the segment, s (> 0).
    start_rpm, end_rpm : float
        Commanded speed at the start and the end, rpm (equal for hold and cut).
    traction_pa : float
        Extra outer-edge traction during the segment, Pa (non-zero only for cut).
    """

    kind: str
    duration_s: float
    start_rpm: float
    end_rpm: float
    traction_pa: float = 0.0

    def to_text(self) -> str:
        """The segment in the profile language (exact: floats in shortest round-trip form)."""
        if self.kind == "hold":
            return f"hold {_fmt(self.start_rpm)} {_fmt(self.duration_s)}s"
        if self.kind == "ramp":
            return f"ramp {_fmt(self.start_rpm)} {_fmt(self.end_rpm)} {_fmt(self.duration_s)}s"
        return f"cut {_fmt(self.duration_s)}s {_fmt(self.traction_pa)}"


@dataclass(frozen=True)
class SpeedProfile:
    """A commanded speed (rpm) and outer-edge traction (Pa) as functions of time (s).

    The speed is continuous and piecewise linear; the traction piecewise constant.
    Build it with :func:`parse_profile`, :func:`load_profile` or from segments.
    """

    segments: tuple[Segment, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.segments, tuple) or not self.segments:
            raise ConfigError("profile", self.segments, "needs at least one segment")
        for i, seg in enumerate(self.segments):
            if not isinstance(seg, Segment):
                raise ConfigError(f"profile segment {i + 1}", seg, "must be a Segment")
            if i > 0:
                prev = self.segments[i - 1].end_rpm
                if not math.isclose(seg.start_rpm, prev, rel_tol=1e-12, abs_tol=1e-9):
                    raise ConfigError(
                        f"profile segment {i + 1} ({seg.to_text()!r}) FROM",
                        seg.start_rpm,
                        f"the speed at the end of segment {i} is {prev:g} rpm (no jumps)",
                    )

    # -- queries ---------------------------------------------------------------------------
    @property
    def duration_s(self) -> float:
        """Total length of the profile, s."""
        return float(sum(s.duration_s for s in self.segments))

    @cached_property
    def boundaries_s(self) -> FloatArray:
        """Start time of every segment and the end time, s (length len(segments) + 1)."""
        return np.concatenate([[0.0], np.cumsum([s.duration_s for s in self.segments])])

    @property
    def max_rpm(self) -> float:
        return max(max(s.start_rpm, s.end_rpm) for s in self.segments)

    @property
    def min_rpm(self) -> float:
        return min(min(s.start_rpm, s.end_rpm) for s in self.segments)

    def speed_rpm(self, t_s: npt.ArrayLike) -> FloatArray:
        """Commanded speed (rpm) at times ``t_s`` (s); clamped outside [0, duration]."""
        knots_t = self.boundaries_s
        knots_v = np.array([self.segments[0].start_rpm] + [s.end_rpm for s in self.segments])
        return np.interp(np.asarray(t_s, dtype=float), knots_t, knots_v)

    def segment_index(self, t_s: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Index of the segment that contains each time (s); the last one at the end."""
        idx = np.searchsorted(self.boundaries_s, np.asarray(t_s, dtype=float), side="right") - 1
        return np.clip(idx, 0, len(self.segments) - 1).astype(np.int64)

    def traction_pa(self, t_s: npt.ArrayLike) -> FloatArray:
        """Extra outer-edge traction (Pa) at times ``t_s`` (s)."""
        tractions = np.array([s.traction_pa for s in self.segments])
        return tractions[self.segment_index(t_s)]

    def cutting(self, t_s: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """Whether a ``cut`` segment is running at times ``t_s`` (s)."""
        kinds = np.array([s.kind == "cut" for s in self.segments])
        return kinds[self.segment_index(t_s)]

    def to_text(self) -> str:
        """The profile in the profile language (parses back to an equal profile)."""
        return "; ".join(s.to_text() for s in self.segments)

    def to_dict(self) -> dict[str, Any]:
        return {
            "text": self.to_text(),
            "duration_s": self.duration_s,
            "segments": [
                {
                    "kind": s.kind,
                    "duration_s": s.duration_s,
                    "start_rpm": s.start_rpm,
                    "end_rpm": s.end_rpm,
                    "traction_pa": s.traction_pa,
                }
                for s in self.segments
            ],
        }


# -- parsing -------------------------------------------------------------------------------
def _number(token: str, units: Mapping[str, float], default_unit: float) -> float | None:
    low = token.strip().lower()
    scale = default_unit
    for suffix in sorted(units, key=len, reverse=True):
        if low.endswith(suffix) and len(low) > len(suffix):
            head = low[: -len(suffix)]
            # "1e6" must not lose its "e": only strip a unit that leaves a number.
            try:
                float(head)
            except ValueError:
                continue
            low, scale = head, units[suffix]
            break
    try:
        value = float(low)
    except ValueError:
        return None
    return value * scale if math.isfinite(value) else None


class _SegmentParser:
    """Parses one segment's tokens; every error names the segment and the token."""

    def __init__(self, index: int, text: str) -> None:
        self.where = f"profile segment {index + 1} ({text!r})"
        self.tokens = text.split()

    def fail(self, name: str, value: object, reason: str) -> ConfigError:
        return ConfigError(f"{self.where} {name}", value, reason)

    def arity(self, names: Sequence[str]) -> None:
        given = len(self.tokens) - 1
        if given != len(names):
            raise self.fail(
                self.tokens[0],
                " ".join(self.tokens[1:]),
                f"expects {len(names)} value(s): {self.tokens[0]} {' '.join(names)}, got {given}",
            )

    def rpm(self, pos: int, name: str) -> float:
        tok = self.tokens[pos]
        v = _number(tok[:-3] if tok.lower().endswith("rpm") else tok, {}, 1.0)
        if v is None:
            raise self.fail(name, tok, "not a speed in rpm (e.g. 1500 or 1500rpm)")
        if not 0 <= v <= MAX_PROFILE_RPM:
            raise self.fail(name, tok, f"speed must be in [0, {MAX_PROFILE_RPM:g}] rpm")
        return v

    def duration(self, pos: int, name: str) -> float:
        tok = self.tokens[pos]
        v = _number(tok, _DURATION_UNITS, 1.0)
        if v is None:
            raise self.fail(name, tok, "not a duration (e.g. 2s, 500ms, 1min)")
        if not 0 < v <= MAX_SEGMENT_S:
            raise self.fail(name, tok, f"duration must be in (0, {MAX_SEGMENT_S:g}] s")
        return v

    def traction(self, pos: int, name: str) -> float:
        tok = self.tokens[pos]
        v = _number(tok, _TRACTION_UNITS, 1.0)
        if v is None:
            raise self.fail(name, tok, "not a traction in Pa (e.g. -2e6 or -2MPa)")
        if abs(v) > MAX_TRACTION_PA:
            raise self.fail(name, tok, f"|traction| must be <= {MAX_TRACTION_PA:g} Pa")
        return v

    def parse(self, current_rpm: float | None) -> Segment:
        if not self.tokens:
            raise self.fail("", "", "empty segment")
        kind = self.tokens[0].lower()
        if kind not in _KINDS:
            raise self.fail("keyword", self.tokens[0], f"unknown segment kind (known: {_KINDS})")
        if kind == "hold":
            self.arity(("RPM", "DURATION"))
            v = self.rpm(1, "RPM")
            return Segment("hold", self.duration(2, "DURATION"), v, v)
        if kind == "ramp":
            if len(self.tokens) == 3 and current_rpm is not None:
                start, end, dur = current_rpm, self.rpm(1, "TO"), self.duration(2, "DURATION")
            else:
                self.arity(("FROM", "TO", "DURATION"))
                start, end = self.rpm(1, "FROM"), self.rpm(2, "TO")
                dur = self.duration(3, "DURATION")
                if current_rpm is not None and not math.isclose(
                    start, current_rpm, rel_tol=1e-12, abs_tol=1e-9
                ):
                    raise self.fail(
                        "FROM",
                        self.tokens[1],
                        f"the speed is {current_rpm:g} rpm at the end of the previous "
                        "segment (no jumps; or write 'ramp TO DURATION')",
                    )
            return Segment("ramp", dur, start, end)
        self.arity(("DURATION", "TRACTION_PA"))
        if current_rpm is None:
            raise self.fail("keyword", "cut", "needs a current speed: put a hold or ramp first")
        dur = self.duration(1, "DURATION")
        return Segment("cut", dur, current_rpm, current_rpm, self.traction(2, "TRACTION_PA"))


def parse_profile(text: str) -> SpeedProfile:
    """Parse the profile language (see the module docstring).

    Raises
    ------
    ConfigError
        Naming the segment (1-based, with its text), the token and the value.
    """
    if not isinstance(text, str):
        raise ConfigError("profile", text, "must be a string")
    lines = [line.split("#", 1)[0] for line in text.splitlines()]
    parts = [p.strip() for p in ";".join(lines).split(";")]
    parts = [p for p in parts if p]
    if not parts:
        raise ConfigError("profile", text, "no segment (e.g. 'hold 1500 2s; ramp 1500 2600 10s')")
    segments: list[Segment] = []
    for i, part in enumerate(parts):
        current = segments[-1].end_rpm if segments else None
        segments.append(_SegmentParser(i, part).parse(current))
    return SpeedProfile(tuple(segments))


def _segment_from_table(i: int, table: object, current: float | None) -> Segment:
    where = f"segments[{i}]"
    if not isinstance(table, Mapping):
        raise ConfigError(where, table, "must be a table")
    kind = table.get("kind")
    keys = {
        "hold": ("kind", "rpm", "duration_s"),
        "ramp": ("kind", "from_rpm", "to_rpm", "duration_s"),
        "cut": ("kind", "duration_s", "traction_pa"),
    }
    if kind not in keys:
        raise ConfigError(f"{where}.kind", kind, f"must be one of {_KINDS}")
    for key in table:
        if key not in keys[kind]:
            raise ConfigError(f"{where}.{key}", table[key], f"unknown key for {kind}")
    optional = {"from_rpm"} if current is not None else set()
    for key in keys[kind]:
        if key not in table and key not in optional:
            raise ConfigError(f"{where}.{key}", None, "missing")
    for key, value in table.items():
        if key != "kind" and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise ConfigError(f"{where}.{key}", value, "must be a number")
    words = [str(kind)]
    if kind == "hold":
        words += [repr(float(table["rpm"])), repr(float(table["duration_s"]))]
    elif kind == "ramp":
        words += [repr(float(table["from_rpm"]))] if "from_rpm" in table else []
        words += [repr(float(table["to_rpm"])), repr(float(table["duration_s"]))]
    else:
        words += [repr(float(table["duration_s"])), repr(float(table["traction_pa"]))]
    return _SegmentParser(i, " ".join(words)).parse(current)


def profile_from_data(data: Mapping[str, Any], source: str = "profile") -> SpeedProfile:
    """Build a profile from TOML-like data: ``profile = "..."`` or ``[[segments]]``."""
    keys = set(data)
    if keys == {"profile"}:
        return parse_profile(data["profile"])
    if keys == {"segments"} and isinstance(data["segments"], list) and data["segments"]:
        segments: list[Segment] = []
        for i, table in enumerate(data["segments"]):
            segments.append(
                _segment_from_table(i, table, segments[-1].end_rpm if segments else None)
            )
        return SpeedProfile(tuple(segments))
    raise ConfigError(
        source, sorted(keys), "needs exactly one of: profile = '...', [[segments]] tables"
    )


def load_profile(path: str | Path) -> SpeedProfile:
    """Read a profile file: ``.toml`` (see module docstring) or plain profile text."""
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise ConfigError("profile file", str(p), f"cannot read ({exc.strerror})") from exc
    if p.suffix.lower() == ".toml":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("profile file", str(p), f"not valid TOML ({exc})") from exc
        return profile_from_data(data, str(p))
    return parse_profile(text)
