"""ROS 2 ``.msg`` definitions, parsed with rosbags, behind bounds of our own.

A rosbag2 concatenated definition (the MCAP ``ros2msg`` schema) is the root type's .msg text
followed, for each dependency, by a line of 80 ``=``, a line ``MSG: pkg/Type`` and that
type's text. :func:`parse_definition` parses it with rosbags' MSG parser into rosbags'
``Typesdict`` ({full name: (constants, fields)}), keeps the types the root reaches, and
checks them before anything is built from them.

Why the checks: a bag's schema is file data, and rosbags builds Python code from it
(``Typestore.register`` and the serializers of ``get_msgdef``), which it does not bound:

* ``get_msgdef`` recurses into nested types: a type that contains itself never ends
  (RecursionError), and deep nesting costs several frames a level;
* its code generators unroll fixed arrays of strings or messages, one block of code per
  element: ``Nothing[1000000000] n`` (8.6 KB in issue 18) asks for billions of lines;
* every type of the text is compiled, reached by the root or not.

So: the text is at most :data:`MAX_SCHEMA_CHARS`; only the types the root reaches are kept;
the walk over them is iterative and refuses a type that contains itself, nesting deeper
than :data:`MAX_NESTING`, more than :data:`MAX_FIELDS` fields (fixed arrays of strings or
messages count each element), unknown types and ``wstring``. The parser itself is a flat
PEG grammar over lines (no recursion on the input, linear time). Parse errors name the type
and the line, not rosbags' repr of the whole text.

Type names: ``pkg/msg/Type`` is the full name (as in ROS 2 topic types and MCAP schema
names); ``pkg/Type`` is the short form used inside .msg files and after ``MSG:``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rosbags.interfaces import Nodetype
from rosbags.typesys import TypesysError
from rosbags.typesys.base import make_typesdict
from rosbags.typesys.msg import MSGParser

from .errors import SchemaParseError, UnknownSchemaError

#: rosbags' parse tree: {full name: (constants, fields)}; a field is (name, descriptor).
Typesdict = dict[str, tuple[list[Any], list[tuple[str, Any]]]]

SEPARATOR = "=" * 80
#: Longest definition text taken (the largest installed ROS 2 definition has 16 K characters).
MAX_SCHEMA_CHARS = 1 << 20
#: Deepest nesting of message types a schema may use (ROS 2's own types nest a few levels).
MAX_NESTING = 64
#: Most fields the types of one schema may have together, each element of a fixed array of
#: strings or messages counted as a field (rosbags generates code for each).
MAX_FIELDS = 4096

_TYPE_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*/(?:msg/)?[A-Za-z][A-Za-z0-9_]*$")


def full_name(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    if not isinstance(type_name, str) or not _TYPE_NAME.match(type_name):
        raise SchemaParseError(
            f"not a message type name {str(type_name)[:80]!r} (expected pkg/msg/Type)"
        )
    pkg, *_, typ = type_name.split("/")
    return f"{pkg}/msg/{typ}"


@dataclass(frozen=True)
class Definition:
    """A parsed and checked definition: ``types`` holds the root (first) and every type it
    reaches; ``defaults`` the .msg default values, {type: {field: value}}."""

    root: str
    types: Typesdict
    defaults: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


def parse_definition(root_type: str, text: str) -> Definition:
    """Parse a rosbag2 concatenated ``ros2msg`` definition of ``root_type`` (module doc)."""
    root = full_name(root_type)
    if len(text) > MAX_SCHEMA_CHARS:
        raise SchemaParseError(
            f"{root}: definition of {len(text)} characters, more than {MAX_SCHEMA_CHARS}"
        )
    text = text.replace("\r\n", "\n")
    if re.search(r"^IDL: ", text, re.MULTILINE):
        raise SchemaParseError(f"{root}: holds an IDL definition; only .msg is supported")
    head = f"MSG: {root}\n"
    try:
        msgs = MSGParser(head + text).specification()
    except TypesysError as exc:
        raise _parse_error(root, text, len(head), exc) from None
    types = make_typesdict(msgs)
    reachable = _check_graph(root, types)
    return Definition(
        root,
        {name: types[name] for name in reachable},
        {
            m.name: {f.name: f.value for f in m.fields if f.value is not None}
            for m in msgs
            if m.name in reachable and any(f.value is not None for f in m.fields)
        },
    )


def _parse_error(root: str, text: str, head: int, exc: TypesysError) -> SchemaParseError:
    """The line rosbags stopped at. Its message is 'Could not parse:', the repr of the whole
    text, then the offset; the text itself is not repeated here (it can be megabytes)."""
    parts = str(exc).split("\n")
    try:
        at = max(int(parts[2]) - head, 0)
    except (IndexError, ValueError):
        return SchemaParseError(f"{root}: cannot parse the definition")
    line = text.count("\n", 0, at) + 1
    start = text.rfind("\n", 0, at) + 1
    end = text.find("\n", at)
    bad = text[start : end if end >= 0 else len(text)]
    owner = root
    for m in re.finditer(r"^MSG: (\S+)$", text[:start], re.MULTILINE):
        owner = m.group(1)
    return SchemaParseError(
        f"{root}: cannot parse line {line} of the definition (in {owner}): {bad[:120]!r}"
    )


def nested(desc: Any, *, scalar: bool = False) -> str | None:
    """The message type a field descriptor refers to: a field of that type, or (unless
    ``scalar``) an array or sequence of it."""
    if desc[0] == Nodetype.NAME:
        return str(desc[1])
    if scalar:
        return None
    if desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE) and desc[1][0][0] == Nodetype.NAME:
        return str(desc[1][0][1])
    return None


def _cost(desc: Any) -> int:
    """Fields' worth of generated code: a fixed array of strings or messages, its length."""
    if desc[0] == Nodetype.ARRAY:
        inner, size = desc[1]
        if inner[0] == Nodetype.NAME or inner[1][0] == "string":
            return max(int(size), 1)
    return 1


def _check_graph(root: str, types: Typesdict) -> list[str]:
    """The types ``root`` reaches (depth first), refusing what cannot be built or decoded in
    bounded work (module doc). Iterative: no recursion on file data."""
    order: list[str] = []
    done: set[str] = set()
    on_path: list[str] = []
    budget = 0
    stack: list[tuple[str, bool]] = [(root, False)]
    while stack:
        name, leaving = stack.pop()
        if leaving:
            on_path.pop()
            done.add(name)
            continue
        if name in done:
            continue
        if name in on_path:
            raise SchemaParseError(f"{root}: type {name} contains itself (recursive schema)")
        if len(on_path) >= MAX_NESTING:
            raise SchemaParseError(f"{root}: types nested more than {MAX_NESTING} levels deep")
        if name not in types:
            owner = on_path[-1] if on_path else root
            raise UnknownSchemaError(f"no definition of {name} (needed by {owner})")
        on_path.append(name)
        order.append(name)
        stack.append((name, True))
        short = name.rsplit("/", 1)[-1]
        for fname, desc in types[name][1]:
            budget += _cost(desc)
            if budget > MAX_FIELDS:
                raise SchemaParseError(
                    f"{root}: {short}.{fname} takes the schema past {MAX_FIELDS} fields "
                    f"(fixed arrays of strings or messages count each element: "
                    f"{_describe(desc)})"
                )
            dep = nested(desc)
            if dep is None:
                continue
            if dep.rsplit("/", 1)[-1] == "wstring":
                raise UnknownSchemaError(f"{root}: {short}.{fname}: wstring is not supported")
            if dep in on_path:
                raise SchemaParseError(f"{root}: type {dep} contains itself (recursive schema)")
            if dep not in done:
                stack.append((dep, False))
    return order


def _describe(desc: Any) -> str:
    if desc[0] == Nodetype.ARRAY:
        inner, size = desc[1]
        elem = inner[1] if inner[0] == Nodetype.NAME else inner[1][0]
        return f"{elem}[{size}]"
    return "a field"


def retype(types: Typesdict, renames: Mapping[str, str]) -> Typesdict:
    """``types`` with primitive type names replaced (e.g. ``byte`` -> ``uint8``), in scalar
    fields, arrays and sequences; constants too."""

    def base(desc: Any) -> Any:
        if desc[0] == Nodetype.BASE and desc[1][0] in renames:
            return (desc[0], (renames[desc[1][0]], desc[1][1]))
        if desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            return (desc[0], (base(desc[1][0]), desc[1][1]))
        return desc

    return {
        name: (
            [(c[0], renames.get(c[1], c[1]), c[2]) for c in consts],
            [(fname, base(desc)) for fname, desc in fields],
        )
        for name, (consts, fields) in types.items()
    }


__all__ = [
    "MAX_FIELDS",
    "MAX_NESTING",
    "MAX_SCHEMA_CHARS",
    "SEPARATOR",
    "Definition",
    "Typesdict",
    "full_name",
    "nested",
    "parse_definition",
    "retype",
]
