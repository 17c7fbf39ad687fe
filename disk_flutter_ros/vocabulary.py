"""The shared vocabulary: wave labels, alarm states and levels, topic names.

Everything that more than one layer spells out lives here, once.
"""

from __future__ import annotations

from enum import Enum


class Wave(str, Enum):
    """Kind of travelling wave a Campbell-diagram branch belongs to (space-fixed frame).

    FW: forward wave, frequency omega_ns + n*Omega.
    BW: backward wave, frequency omega_ns - n*Omega, before its critical speed.
    RW: reflected wave, a backward wave past its critical speed (n*Omega - omega_ns).
    ST: standing (axisymmetric, n = 0) mode: no travelling direction.
    """

    FW = "FW"
    BW = "BW"
    RW = "RW"
    ST = "ST"


def mode_label(wave: Wave | str, n: int, s: int) -> str:
    """Human label of a branch, e.g. ``"BW(2,0)"``."""
    return f"{Wave(wave).value}({n},{s})"


def mode_key(n: int, s: int) -> str:
    """Key of a mode in JSON maps: ``"n,s"``, e.g. ``"2,0"``."""
    return f"{n},{s}"
