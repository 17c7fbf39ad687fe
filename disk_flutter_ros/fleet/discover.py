"""Find the bags of a mill and tell each one's saw and shift (without reading messages)."""

from __future__ import annotations

import glob
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..bag import PROJECT_METADATA, BagError, BagReader
from ..errors import ConfigError
from ..vocabulary import NS_PER_S, PROBE_TOPIC, SPEED_RPM_TOPIC, SPEED_TOPIC

#: Default shift length (h): three shifts a day, from midnight UTC.
SHIFT_HOURS = 8.0


@dataclass(frozen=True)
class BagInfo:
    """One bag: its path, saw, shift and first message time.

    Attributes
    ----------
    path : str
        The bag (a .mcap file or a rosbag2 bag directory).
    saw : str
        The saw: ``saw_id`` from the project metadata, else its namespace (from the
        metadata, else from the input topics), without the leading slash; ``"unknown"``.
    shift : str
        ``YYYY-MM-DD/k`` (UTC date, shift k = 1, 2, ... of ``shift_hours``), or
        ``"unknown"`` when the bag has no readable time.
    start_ns : int
        First message's log time (ns since the epoch), -1 if unknown.
    """

    path: str
    saw: str
    shift: str
    start_ns: int


def find_bags(patterns: Sequence[str]) -> list[Path]:
    """The bags under ``patterns`` (folders searched recursively, globs expanded), sorted.

    A folder holding ``metadata.yaml`` next to ``.mcap`` files is one rosbag2 bag; any other
    ``.mcap`` file is a bag of its own.

    Raises
    ------
    ConfigError
        If a pattern names nothing (field ``DIR_OR_GLOB``).
    """
    found: set[Path] = set()
    for pattern in patterns:
        hits = [Path(p) for p in glob.glob(pattern, recursive=True)] or [Path(pattern)]
        if not any(h.exists() for h in hits):
            raise ConfigError("DIR_OR_GLOB", pattern, "no such file, folder or match")
        for hit in hits:
            found |= _bags_in(hit)
    return sorted(found)


def _bags_in(path: Path) -> set[Path]:
    if path.is_file():
        return {path} if path.suffix == ".mcap" else set()
    if not path.is_dir():
        return set()
    if (path / "metadata.yaml").is_file() and any(path.glob("*.mcap")):
        return {path}
    out: set[Path] = set()
    for child in path.iterdir():
        out |= _bags_in(child)
    return out


def shift_of(start_ns: int, shift_hours: float = SHIFT_HOURS) -> str:
    """``YYYY-MM-DD/k`` of a time (ns since the epoch, UTC)."""
    if start_ns < 0:
        return "unknown"
    seconds = start_ns / NS_PER_S
    day = time.strftime("%Y-%m-%d", time.gmtime(seconds))
    k = int((seconds % 86400.0) // (shift_hours * 3600.0)) + 1
    return f"{day}/{k}"


def bag_info(path: str | Path, shift_hours: float = SHIFT_HOURS) -> BagInfo:
    """Saw and shift of the bag at ``path`` from its metadata and summary (a damaged bag
    still gets what can be read)."""
    saw, start = "", -1
    try:
        reader = BagReader(path, on_damage="report")
        project = reader.metadata().get(PROJECT_METADATA, {})
        saw = _text(project.get("saw_id")) or _text(project.get("namespace"))
        summ = reader.summary()
        if summ.start_ns is not None:
            start = summ.start_ns
        if not saw:
            saw = next(
                (
                    t.rsplit("/", 1)[0]
                    for t in summ.topics
                    if t.rsplit("/", 1)[-1] in (SPEED_TOPIC, SPEED_RPM_TOPIC, PROBE_TOPIC)
                ),
                "",
            )
    except BagError:
        pass
    saw = saw.strip("/") or "unknown"
    return BagInfo(str(path), saw, shift_of(start, shift_hours), start)


def _text(value: str | None) -> str:
    """A metadata value: plain text, or JSON text (the simulator stores values as JSON)."""
    if not value:
        return ""
    try:
        decoded = json.loads(value)
    except ValueError:
        return value
    return decoded if isinstance(decoded, str) else value
