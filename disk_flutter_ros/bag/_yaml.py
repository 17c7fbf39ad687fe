"""A tiny block-style YAML emitter for the rosbag2 metadata (no YAML library needed).

Emits what yaml-cpp's ``YAML::Dump`` emits for the same maps and sequences: two-space
indentation, sequences of maps as ``- key: value``, ``~`` for None, ``true``/``false``.
Strings are plain when that is unambiguous, else double-quoted with JSON escapes (a subset
of YAML's double-quoted escapes).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from typing import Any

_PLAIN = re.compile(r"^[A-Za-z_/][A-Za-z0-9_./+\-]*$")
_RESERVED = {"true", "false", "yes", "no", "on", "off", "null", "y", "n", "~"}


def scalar(v: Any) -> str:
    if v is None:
        return "~"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    s = str(v)
    if _PLAIN.match(s) and s.lower() not in _RESERVED:
        return s
    return json.dumps(s)


def _is_seq(v: Any) -> bool:
    return isinstance(v, Sequence) and not isinstance(v, str | bytes)


def _lines(v: Any, indent: int) -> list[str]:
    pad = " " * indent
    if isinstance(v, Mapping):
        if not v:
            return [pad + "{}"]
        out: list[str] = []
        for k, x in v.items():
            key = scalar(k)
            if (isinstance(x, Mapping) or _is_seq(x)) and x:
                out.append(f"{pad}{key}:")
                out += _lines(x, indent + 2)
            else:
                out.append(f"{pad}{key}: {_inline(x)}")
        return out
    if _is_seq(v):
        if not v:
            return [pad + "[]"]
        out = []
        for x in v:
            if (isinstance(x, Mapping) or _is_seq(x)) and x:
                sub = _lines(x, indent + 2)
                out.append(f"{pad}- {sub[0][indent + 2 :]}")
                out += sub[1:]
            else:
                out.append(f"{pad}- {_inline(x)}")
        return out
    return [pad + scalar(v)]


def _inline(v: Any) -> str:
    if isinstance(v, Mapping):
        return "{}"
    if _is_seq(v):
        return "[]"
    return scalar(v)


def dump(v: Any) -> str:
    """YAML text of ``v`` (maps, sequences, str, int, float, bool, None), no trailing
    newline (as YAML::Dump)."""
    return "\n".join(_lines(v, 0))
