"""The one way a flutter map is found for a disk: a map file checked against every disk
identity the caller knows, or the map computed for the disk (within its cost bounds).

The CLI (``map``, ``sim``, ``replay``), the node and the dashboard all call
:func:`resolve_map`; a map made for another disk is refused with one :class:`MapError`
naming both map ids ("MAP MISMATCH").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import MapError
from ..vocabulary import map_id
from .flutter_map import FlutterMap, model_hash
from .model import DiskModel

#: Where the map of a run came from when no disk was given.
DEFAULT_DISK_SOURCE = "embedded default disk"


@dataclass(frozen=True)
class Identity:
    """A disk the map must have been made for: its map id and where it comes from, in
    words (e.g. ``"disk_file saw.toml"``, ``"the bag b.mcap"``)."""

    map_id: str
    source: str


@dataclass(frozen=True)
class ResolvedMap:
    """The map and where it came from, in words (shown to the user)."""

    flutter_map: FlutterMap
    source: str


def identity_of(model: DiskModel, source: str) -> Identity:
    """The identity of ``model`` (the map id its map would carry)."""
    return Identity(map_id(model_hash(model)), source)


def resolve_map(
    map_file: str | Path | None = None,
    model: DiskModel | None = None,
    *,
    model_source: str = DEFAULT_DISK_SOURCE,
    expected: Sequence[Identity] = (),
    flag: str = "--map",
    hint: str = "",
    announce: Callable[[str], None] | None = None,
) -> ResolvedMap:
    """The flutter map of a run.

    Parameters
    ----------
    map_file : path, optional
        A saved map. It must have been made for ``model`` (if given) and for every disk
        in ``expected``; otherwise :class:`MapError` names both map ids.
    model : DiskModel, optional
        The disk of the run. Without ``map_file`` its map is computed (the embedded
        default disk if None), after the cost check of :mod:`.cost`.
    model_source : str
        Where ``model`` comes from, in words (e.g. ``"disk file saw.toml"``).
    expected : sequence of Identity
        Further identities the map must match (a bag's recorded map id).
    flag : str
        The option or parameter that named ``map_file`` (``--map``, ``map_file``).
    hint : str
        What to do about a mismatch, appended to the error.
    announce : callable, optional
        Told, in words, when a map is about to be computed (the node's log).
    """
    if map_file is not None:
        fmap = FlutterMap.load(map_file)
        mine = map_id(fmap.model_sha256)
        wanted = list(expected)
        if model is not None:
            wanted.insert(0, identity_of(model, model_source))
        for other in wanted:
            if other.map_id != mine:
                raise MapError(
                    f"{flag} {map_file}: map {mine} ({fmap.model.name!r}) was made for another "
                    f"disk than {other.source} (map {other.map_id}): MAP MISMATCH"
                    + (f"; {hint}" if hint else "")
                )
        return ResolvedMap(fmap, f"map file {map_file} (map {mine})")
    from .analysis import compute_map
    from .cost import check_map_cost
    from .diskfile import load_disk

    disk = model if model is not None else load_disk()
    check_map_cost(disk)  # a map of hours is refused with its estimate, not started
    if announce is not None:
        announce(f"computing the flutter map of {disk.name!r} ({model_source})")
    return ResolvedMap(compute_map(disk), model_source)
