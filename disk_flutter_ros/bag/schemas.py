"""Message definitions for the bag writer: .msg texts, rosbag2 full definitions, type hashes.

Where a type's .msg text comes from (first hit wins, no ament index at run time):

1. ``disk_flutter_msgs``: the package data ``disk_flutter_ros/msg/`` (in a checkout a link
   to ``msg_schemas/msg/``, the source of truth; a wheel carries copies);
2. any directory added with :func:`add_search_dir` for that package;
3. ``sys.prefix/share/<pkg>/msg/<Type>.msg`` (the ROS wheels / the built project messages);
4. the fallback copies of the few standard types the project uses (_builtin_msgs), so
   that bags can be written on a machine without ROS.

:func:`definition` builds the text rosbag2 stores as the MCAP ``ros2msg`` schema: the
type's .msg text, then for each dependency (depth first, each once, in the sorted order
rosbag2 uses) a newline, a line of 80 ``=``, ``MSG: pkg/Type`` and its .msg text.
:func:`type_hash` is the ROS 2 type-description hash (RIHS01) that rosbag2 records as
``topic_type_hash``.
"""

from __future__ import annotations

import hashlib
import json
import re
import sys
from functools import lru_cache
from pathlib import Path
from typing import Any

from ._builtin_msgs import TEXTS as _FALLBACK
from .cdr import Codec
from .errors import UnknownSchemaError
from .msgdef import SEPARATOR, MsgSpec, full_name, parse_definition

PROJECT_PACKAGE = "disk_flutter_msgs"
#: The project's .msg files, shipped as package data (a link to msg_schemas/msg in a checkout).
REPO_MSG_DIR = Path(__file__).resolve().parents[1] / "msg"

_extra_dirs: dict[str, list[Path]] = {}

# rosbag2's dependency scan of a .msg text (rosbag2_cpp local_message_definition_source):
# the first word of every line that is not a primitive type.
_DEP_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_ROSBAG2_PRIMITIVES = frozenset(
    (
        *("bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16"),
        *("int32", "uint32", "int64", "uint64", "string", "wstring", "time", "duration"),
    )
)


def add_search_dir(package: str, directory: str | Path) -> None:
    """Look for ``package``'s .msg files in ``directory`` too (before sys.prefix/share)."""
    _extra_dirs.setdefault(package, []).append(Path(directory))
    _clear_caches()


def _clear_caches() -> None:
    msg_text.cache_clear()
    definition.cache_clear()
    specs.cache_clear()
    codec.cache_clear()
    type_hash.cache_clear()


def search_dirs(package: str) -> list[Path]:
    dirs = [REPO_MSG_DIR] if package == PROJECT_PACKAGE else []
    dirs += _extra_dirs.get(package, [])
    dirs.append(Path(sys.prefix) / "share" / package / "msg")
    return dirs


@lru_cache(maxsize=256)
def msg_text(type_name: str) -> str:
    """The .msg text of ``pkg/msg/Type`` (or ``pkg/Type``), exactly as in the file."""
    name = full_name(type_name)
    package, _, typ = name.split("/")
    tried = []
    for d in search_dirs(package):
        path = d / f"{typ}.msg"
        if path.is_file():
            return path.read_text(encoding="utf-8")
        tried.append(str(path))
    if name in _FALLBACK:
        return _FALLBACK[name]
    raise UnknownSchemaError(f"no .msg definition of {name}; looked for {', '.join(tried)}")


def rosbag2_dependencies(text: str, package: str) -> list[str]:
    """The dependencies rosbag2 finds in a .msg text: ``pkg/Type`` names, sorted (a
    ``std::set``), a bare ``Type`` taken in ``package``."""
    deps = set()
    for m in _DEP_RE.finditer(text):
        t = m.group(1)
        if t in _ROSBAG2_PRIMITIVES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


@lru_cache(maxsize=256)
def definition(type_name: str) -> str:
    """The full ``ros2msg`` definition of a type as rosbag2 writes it into MCAP schemas."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth > 50:
            raise UnknownSchemaError(f"{type_name}: message definitions nest too deep at {name}")
        text = msg_text(name)
        out = text
        for dep in rosbag2_dependencies(text, full_name(name).split("/")[0]):
            if dep not in seen:
                seen.add(dep)
                out += "\n" + SEPARATOR + "\n" + f"MSG: {dep}\n" + append(dep, depth + 1)
        return out

    return append(full_name(type_name), 0)


@lru_cache(maxsize=256)
def specs(type_name: str) -> dict[str, MsgSpec]:
    """{full name: MsgSpec} of a type and every type it uses (parsed from definition())."""
    name = full_name(type_name)
    return parse_definition(name, definition(name))


@lru_cache(maxsize=256)
def codec(type_name: str) -> Codec:
    """The CDR codec of a type whose .msg files are found (see the module docstring)."""
    name = full_name(type_name)
    return Codec(name, specs(name))


# -- RIHS01 type hash ----------------------------------------------------------------------
_TYPE_IDS = {
    "int8": 2,
    "uint8": 3,
    "int16": 4,
    "uint16": 5,
    "int32": 6,
    "uint32": 7,
    "int64": 8,
    "uint64": 9,
    "float32": 10,
    "float64": 11,
    "char": 3,  # rosidl maps .msg char to IDL uint8
    "bool": 15,
    "byte": 16,
    "string": 17,
    "wstring": 18,
}
_BOUNDED = {"string": 21, "wstring": 22}


def type_description(type_name: str, all_specs: dict[str, MsgSpec]) -> dict[str, Any]:
    """The type description (type_description_interfaces/TypeDescription as a dict, without
    default values) that the RIHS01 hash is computed from."""
    described: dict[str, dict[str, Any]] = {}

    def field_type(t: Any) -> dict[str, Any]:
        if t.is_message:
            tid, nested = 1, t.base
            describe(t.base)
        elif t.string_bound is not None:
            tid, nested = _BOUNDED[t.base], ""
        else:
            tid, nested = _TYPE_IDS[t.base], ""
        capacity = 0
        if t.array is not None:
            if t.array >= 0:
                tid, capacity = tid + 48, t.array
            elif t.bound is not None:
                tid, capacity = tid + 96, t.bound
            else:
                tid += 144
        return {
            "type_id": tid,
            "capacity": capacity,
            "string_capacity": t.string_bound or 0,
            "nested_type_name": nested,
        }

    def describe(name: str) -> None:
        if name in described:
            return
        described[name] = {}  # recursion guard
        try:
            spec = all_specs[name]
        except KeyError:
            raise UnknownSchemaError(f"no definition of {name} (needed by {type_name})") from None
        fields = [{"name": f.name, "type": field_type(f.type)} for f in spec.fields] or [
            {
                "name": "structure_needs_at_least_one_member",
                "type": {"type_id": 3, "capacity": 0, "string_capacity": 0, "nested_type_name": ""},
            }
        ]
        described[name] = {"type_name": name, "fields": fields}

    root = full_name(type_name)
    describe(root)
    return {
        "type_description": described[root],
        "referenced_type_descriptions": [described[k] for k in sorted(described) if k != root],
    }


def hash_of(type_name: str, all_specs: dict[str, MsgSpec]) -> str:
    """RIHS01 hash of ``type_name`` given its specs."""
    text = json.dumps(type_description(type_name, all_specs))
    return "RIHS01_" + hashlib.sha256(text.encode()).hexdigest()


@lru_cache(maxsize=256)
def type_hash(type_name: str) -> str:
    """RIHS01 hash of a type whose .msg files are found (rosbag2's ``topic_type_hash``)."""
    return hash_of(full_name(type_name), specs(type_name))


__all__ = [
    "PROJECT_PACKAGE",
    "REPO_MSG_DIR",
    "add_search_dir",
    "codec",
    "definition",
    "hash_of",
    "msg_text",
    "rosbag2_dependencies",
    "search_dirs",
    "specs",
    "type_description",
    "type_hash",
]
