"""ROS 2 ``.msg`` definitions: parse one text, or a rosbag2 concatenated definition.

A concatenated definition (what rosbag2 stores as an MCAP ``ros2msg`` schema) is the
root type's .msg text followed, for each dependency, by a line of 80 ``=``, a line
``MSG: pkg/Type`` and that type's .msg text.

Type names: ``pkg/msg/Type`` is the full name (as in ROS 2 topic types and MCAP schema
names); ``pkg/Type`` is the short form used inside .msg files and after ``MSG:``.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass, field

from .errors import SchemaParseError

#: Primitive .msg types -> (struct code, size in bytes); strings have no fixed size.
PRIMITIVES: dict[str, tuple[str, int]] = {
    "bool": ("?", 1),
    "byte": ("B", 1),
    "char": ("B", 1),
    "int8": ("b", 1),
    "uint8": ("B", 1),
    "int16": ("h", 2),
    "uint16": ("H", 2),
    "int32": ("i", 4),
    "uint32": ("I", 4),
    "int64": ("q", 8),
    "uint64": ("Q", 8),
    "float32": ("f", 4),
    "float64": ("d", 8),
}
STRINGS = ("string", "wstring")

_NAME_RE = re.compile(r"^[a-zA-Z][a-zA-Z0-9_]*$")
_TYPE_RE = re.compile(
    r"^(?P<base>[a-zA-Z][a-zA-Z0-9_]*(?:/[a-zA-Z][a-zA-Z0-9_]*){0,2})"
    r"(?:<=(?P<strbound>\d+))?"
    r"(?:\[(?P<array>(?:<=)?\d*)\])?$"
)
SEPARATOR = "=" * 80
_CONST_RE = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)\s*=(.*)$")


def full_name(type_name: str) -> str:
    """``pkg/Type`` or ``pkg/msg/Type`` -> ``pkg/msg/Type``."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3 and parts[1] == "msg":
        return type_name
    raise SchemaParseError(f"not a message type name {type_name!r} (expected pkg/msg/Type)")


def short_name(type_name: str) -> str:
    """``pkg/msg/Type`` or ``pkg/Type`` -> ``pkg/Type``."""
    parts = full_name(type_name).split("/")
    return f"{parts[0]}/{parts[2]}"


@dataclass(frozen=True)
class FieldType:
    """Type of a field: ``base`` is a primitive name, ``string``/``wstring`` or a full
    message name ``pkg/msg/Type``.

    ``array``: None (scalar), -1 (unbounded sequence ``T[]``), N >= 0 (fixed ``T[N]``);
    ``bound``: upper bound of a bounded sequence ``T[<=N]`` (then array == -1);
    ``string_bound``: N of ``string<=N``.
    """

    base: str
    array: int | None = None
    bound: int | None = None
    string_bound: int | None = None

    @property
    def is_primitive(self) -> bool:
        return self.base in PRIMITIVES

    @property
    def is_string(self) -> bool:
        return self.base in STRINGS

    @property
    def is_message(self) -> bool:
        return not (self.is_primitive or self.is_string)


@dataclass(frozen=True)
class Field:
    name: str
    type: FieldType
    default: object = None  # parsed default value, or None


@dataclass(frozen=True)
class Constant:
    name: str
    type: str
    value: object


@dataclass(frozen=True)
class MsgSpec:
    """One parsed message type."""

    name: str  # full name pkg/msg/Type
    fields: tuple[Field, ...]
    constants: tuple[Constant, ...] = ()
    text: str = field(default="", repr=False, compare=False)

    @property
    def package(self) -> str:
        return self.name.split("/")[0]

    def dependencies(self) -> list[str]:
        """Full names of the message types the fields use (each once, in field order)."""
        seen: list[str] = []
        for f in self.fields:
            if f.type.is_message and f.type.base not in seen:
                seen.append(f.type.base)
        return seen


def _strip_comment(line: str) -> str:
    """Drop a ``#`` comment, but not a ``#`` inside a quoted string value."""
    quote: str | None = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            return line[:i]
    return line


def _parse_type(token: str, package: str, where: str) -> FieldType:
    m = _TYPE_RE.match(token)
    if m is None:
        raise SchemaParseError(f"{where}: cannot parse the type {token!r}")
    base = m.group("base")
    strbound = m.group("strbound")
    if strbound is not None and base not in STRINGS:
        raise SchemaParseError(f"{where}: only strings take a bound (<=N), not {token!r}")
    if base not in PRIMITIVES and base not in STRINGS:
        parts = base.split("/")
        if len(parts) == 1:
            base = f"{package}/msg/{parts[0]}"
        elif len(parts) == 2:
            base = f"{parts[0]}/msg/{parts[1]}"
        elif parts[1] != "msg":
            raise SchemaParseError(f"{where}: {token!r} is not a message type")
    array: int | None = None
    bound: int | None = None
    arr = m.group("array")
    if arr is not None:
        if arr == "":
            array = -1
        elif arr.startswith("<="):
            if arr == "<=":
                raise SchemaParseError(f"{where}: bounded array without a bound in {token!r}")
            array, bound = -1, int(arr[2:])
        else:
            array = int(arr)
    return FieldType(base, array, bound, None if strbound is None else int(strbound))


def _parse_value(ftype: FieldType, text: str, where: str) -> object:
    """A constant or default value literal of a field type."""
    text = text.strip()
    try:
        if ftype.array is not None:
            items = ast.literal_eval(text)
            if not isinstance(items, list | tuple):
                raise ValueError(text)
            scalar = FieldType(ftype.base)
            return [
                _parse_value(scalar, repr(x) if not isinstance(x, str) else x, where) for x in items
            ]
        if ftype.is_string:
            if len(text) >= 2 and text[0] == text[-1] and text[0] in "\"'":
                return ast.literal_eval(text)
            return text
        if ftype.base == "bool":
            low = text.lower()
            if low in ("true", "1"):
                return True
            if low in ("false", "0"):
                return False
            raise ValueError(text)
        if ftype.base in ("float32", "float64"):
            return float(text)
        if ftype.is_primitive:
            return int(text, 0)
    except (ValueError, SyntaxError) as exc:
        raise SchemaParseError(f"{where}: bad value {text!r} for {ftype.base}") from exc
    raise SchemaParseError(f"{where}: a {ftype.base} field cannot have a value")


def parse_msg(type_name: str, text: str) -> MsgSpec:
    """Parse one .msg text of type ``type_name`` (``pkg/Type`` or ``pkg/msg/Type``)."""
    name = full_name(type_name)
    package = name.split("/")[0]
    fields: list[Field] = []
    constants: list[Constant] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = _strip_comment(raw).strip()
        if not line:
            continue
        where = f"{name} line {lineno}"
        parts = line.split(None, 1)
        if len(parts) != 2:
            raise SchemaParseError(f"{where}: expected 'type name', got {raw.strip()!r}")
        type_token, rest = parts
        ftype = _parse_type(type_token, package, where)
        const = _CONST_RE.match(rest)
        if const is not None:
            if ftype.array is not None or ftype.is_message:
                raise SchemaParseError(f"{where}: a constant must be a primitive or a string")
            value = _parse_value(ftype, const.group(2), where)
            constants.append(Constant(const.group(1), ftype.base, value))
            continue
        fparts = rest.split(None, 1)
        fname = fparts[0]
        if not _NAME_RE.match(fname):
            raise SchemaParseError(f"{where}: bad field name {fname!r}")
        default = _parse_value(ftype, fparts[1], where) if len(fparts) == 2 else None
        fields.append(Field(fname, ftype, default))
    return MsgSpec(name, tuple(fields), tuple(constants), text)


def split_definition(root_type: str, full_text: str) -> dict[str, str]:
    """Split a rosbag2 concatenated ``ros2msg`` definition into {full name: .msg text}.

    Blocks are separated by lines of ``=`` (80 in rosbag2; at least 3 accepted); every block
    after the first starts with ``MSG: pkg/Type``.
    """
    blocks = re.split(r"^={3,}[ \t]*\r?$\n?", full_text, flags=re.MULTILINE)
    out: dict[str, str] = {full_name(root_type): blocks[0]}
    for i, block in enumerate(blocks[1:], start=1):
        body = block.lstrip("\r\n")
        head, _, rest = body.partition("\n")
        head = head.strip()
        if head.startswith("IDL:"):
            raise SchemaParseError(
                f"{root_type}: block {i} is an IDL definition ({head}); only .msg is supported"
            )
        if not head.startswith("MSG:"):
            raise SchemaParseError(
                f"{root_type}: block {i} of the definition does not start with 'MSG: pkg/Type'"
            )
        out[full_name(head[4:].strip())] = rest
    return out


def parse_definition(root_type: str, full_text: str) -> dict[str, MsgSpec]:
    """Parse a concatenated definition into {full name: MsgSpec} (root type included)."""
    return {
        name: parse_msg(name, text) for name, text in split_definition(root_type, full_text).items()
    }
