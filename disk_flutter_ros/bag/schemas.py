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
:func:`parsed` is its parse (rosbags' MSG parser behind msgdef.py's bounds), :func:`codec`
the CDR codec (cdr.py), :func:`type_hash` the ROS 2 type-description hash (RIHS01, by
rosbags) that rosbag2 records as ``topic_type_hash``.
"""

from __future__ import annotations

import re
import sys
from functools import lru_cache
from pathlib import Path

from rosbags.typesys.store import Typestore

from ._builtin_msgs import TEXTS as _FALLBACK
from .cdr import Codec
from .errors import UnknownSchemaError
from .msgdef import SEPARATOR, Definition, full_name, parse_definition, retype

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
    parsed.cache_clear()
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
def parsed(type_name: str) -> Definition:
    """The checked parse (msgdef.py) of a type's definition() and every type it uses."""
    name = full_name(type_name)
    return parse_definition(name, definition(name))


@lru_cache(maxsize=256)
def codec(type_name: str) -> Codec:
    """The CDR codec of a type whose .msg files are found (see the module docstring)."""
    return Codec(parsed(type_name))


@lru_cache(maxsize=256)
def type_hash(type_name: str) -> str:
    """RIHS01 hash of a type whose .msg files are found (rosbag2's ``topic_type_hash``),
    computed by rosbags. rosidl maps a .msg ``char`` to ``uint8`` before hashing (rosbags
    hashes it as the IDL char): the types are hashed with that mapping."""
    d = parsed(type_name)
    store = Typestore()
    store.register(retype(d.types, {"char": "uint8"}))
    return store.hash_rihs01(d.root)


__all__ = [
    "PROJECT_PACKAGE",
    "REPO_MSG_DIR",
    "add_search_dir",
    "codec",
    "definition",
    "msg_text",
    "parsed",
    "rosbag2_dependencies",
    "search_dirs",
    "type_hash",
]
