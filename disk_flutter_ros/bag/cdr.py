"""CDR encode and decode of ROS 2 messages with rosbags, from parsed definitions (msgdef.py).

rosbags (pure Python, no ROS) compiles a serializer and a deserializer per message type
into a ``Typestore``; one store per definition, so that two bags (or two channels) may
define the same type name differently. What this module adds to it:

* Encode input: rosbags serializes its own message classes and trusts their values (a
  float64 array in a float32 field is written as its raw bytes, an int out of range is a
  bare ``struct.error``). :meth:`Codec.to_message` converts dicts (missing keys take the
  .msg default), rclpy messages and decoded messages to rosbags' classes, checking every
  value; errors name the field (``FlutterStatus.level: 300 does not fit a uint8``).
* Decode: the generated little/big-endian deserializer is called directly.
  ``Typestore.deserialize_cdr`` also refuses more than 3 bytes after the data, and
  ``rclpy.serialization.serialize_message`` output carries such a tail for some types
  (Fast DDS sizes its buffer by an estimate); every other decoder ignores it, so does this
  one. Errors are :class:`SerializationError` naming the type and what rosbags found.
* ``byte`` is ROS 2's unsigned octet (rclpy: one-byte ``bytes``); rosbags reads it as
  int8, so the codec's store has it as uint8 (the same bytes, 0..255 as ints).

The bytes are the serialized data exactly as a publisher sends it (padding zeros). Decoded
messages are rosbags' dataclasses: attribute access, ``__msgtype__`` = ``pkg/msg/Type``,
the .msg constants as class attributes; numeric arrays are numpy arrays sharing the bag's
buffer (read-only: a ProbeFrame's samples are one ``np.frombuffer``), strings str,
``byte``/``char``/integers int, ``bool`` bool.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.serde import SerdeError
from rosbags.typesys.base import normalize_fieldname
from rosbags.typesys.store import Typestore

from .errors import SchemaParseError, SerializationError
from .msgdef import Definition, retype

#: The field rosbags (as rosidl) gives a message type without fields.
PLACEHOLDER = "structure_needs_at_least_one_member"

_INTS = ("int8", "uint8", "char", "int16", "uint16", "int32", "uint32", "int64", "uint64")
_RANGES = {n: (int(np.iinfo(n).min), int(np.iinfo(n).max)) for n in _INTS if n != "char"}
_RANGES["char"] = (0, 255)
_DTYPES: dict[str, np.dtype[Any]] = {
    **{n: np.dtype(n).newbyteorder("<") for n in _INTS if n != "char"},
    "char": np.dtype(np.uint8),
    "bool": np.dtype(np.bool_),
    "float32": np.dtype("<f4"),
    "float64": np.dtype("<f8"),
}
_F32 = struct.Struct("<f")
_MISSING = object()

Convert = Callable[[Any], Any]


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class Codec:
    """Encoder and decoder of one message type (the root of ``definition``)."""

    def __init__(self, definition: Definition) -> None:
        self.type_name = definition.root
        self.definition = definition
        self.typestore = Typestore()
        try:
            self.typestore.register(retype(definition.types, {"byte": "uint8"}))
            msgdef = self.typestore.get_msgdef(self.type_name)
        except Exception as exc:  # file data through a code generator: any failure is its
            raise SchemaParseError(
                f"{self.type_name}: rosbags cannot build its codec: "
                f"{type(exc).__name__}: {str(exc)[:200]}"
            ) from exc
        self.message_class: type = msgdef.cls
        self._decode = {1: msgdef.deserialize_cdr_le, 0: msgdef.deserialize_cdr_be}
        self._converters: dict[str, Convert] = {}
        self._root = self._struct(self.type_name)

    # -- public ----------------------------------------------------------------------------
    def decode(self, data: bytes | bytearray | memoryview) -> Any:
        """CDR bytes (with the 4-byte encapsulation header) -> message object."""
        view = memoryview(data)
        if len(view) < 4:
            raise SerializationError(f"{self.type_name}: {len(view)} bytes, no CDR header")
        func = self._decode.get(view[1]) if view[0] == 0 else None
        if func is None:
            raise SerializationError(
                f"{self.type_name}: encapsulation {bytes(view[:2]).hex()} is not supported "
                "(plain CDR only)"
            )
        try:
            msg, _ = func(view[4:], 0, self.message_class, self.typestore)
        except (SerdeError, struct.error, ValueError, IndexError) as exc:
            raise SerializationError(
                f"{self.type_name}: cannot decode {len(view)} bytes{self._failing_field(exc)}: "
                f"{exc}"
            ) from exc
        return msg

    def _failing_field(self, exc: BaseException) -> str:
        """``" at field A.b > B.c"``: where the generated deserializers were when ``exc``
        was raised (rosbags' error names only the offset). Each frame of a generated
        ``deserialize_cdr`` holds its type (``cls``) and the field values decoded so far
        (``values``): the failing field is the next one. Empty if that is not found."""
        path = []
        tb = exc.__traceback__
        while tb is not None:
            frame = tb.tb_frame
            if frame.f_code.co_name == "deserialize_cdr":
                name = getattr(frame.f_locals.get("cls"), "__msgtype__", "")
                values = frame.f_locals.get("values")
                fields = self.typestore.fielddefs.get(name, ([], []))[1]
                if isinstance(values, list) and len(values) < len(fields):
                    path.append(f"{name.rsplit('/', 1)[-1]}.{fields[len(values)][0]}")
            tb = tb.tb_next
        return f" at field {' > '.join(path)}" if path else ""

    def encode(self, msg: Any) -> bytes:
        """Message object or dict -> CDR bytes (little endian, with the header)."""
        obj = self._root(msg)
        try:
            return bytes(self.typestore.serialize_cdr(obj, self.type_name, little_endian=True))
        except (SerdeError, struct.error, ValueError, TypeError, OverflowError) as exc:
            raise SerializationError(f"{self.type_name}: cannot encode: {exc}") from exc

    def to_message(self, msg: Any) -> Any:
        """A dict, rclpy message or decoded message as this codec's (rosbags) message
        object, every value checked against the definition."""
        return self._root(msg)

    # -- input conversion --------------------------------------------------------------------
    def _struct(self, name: str) -> Convert:
        known_conv = self._converters.get(name)
        if known_conv is not None:
            return known_conv
        cls = self.typestore.types[name]
        _consts, fields = self.typestore.fielddefs[name]
        defaults = self.definition.defaults.get(name, {})
        short = name.rsplit("/", 1)[-1]
        ops = tuple(
            (f, normalize_fieldname(f), defaults.get(f), self._field(f"{short}.{f}", desc))
            for f, desc in fields
        )
        names = [f for f, *_ in ops if f != PLACEHOLDER]
        known = frozenset(f for f, *_ in ops)
        by_key = tuple((f, d, op) for f, _a, d, op in ops)

        def convert(value: Any) -> Any:
            if type(value) is dict or isinstance(value, Mapping):
                if not known.issuperset(value):
                    extra = sorted(str(k) for k in value if k not in known)
                    raise SerializationError(
                        f"{name}: unknown field(s) {extra[:5]} (fields: {names})"
                    )
                return cls(*[op(value.get(f, d)) for f, d, op in by_key])
            if value is None:
                return cls(*[op(d) for _f, d, op in by_key])
            vals = []
            for f, attr, _d, op in ops:
                v = getattr(value, attr, _MISSING)
                if v is _MISSING:
                    if f != PLACEHOLDER:
                        raise SerializationError(
                            f"{name}: {type(value).__name__} object has no field {f!r}"
                        )
                    v = 0
                vals.append(op(v))
            return cls(*vals)

        self._converters[name] = convert
        return convert

    def _field(self, where: str, desc: Any) -> Convert:
        kind, arg = desc
        if kind == Nodetype.NAME:
            return self._struct(arg)
        if kind == Nodetype.BASE:
            return _scalar(where, *arg)
        inner, size = arg
        fixed = int(size) if kind == Nodetype.ARRAY else None
        bound = int(size) if kind == Nodetype.SEQUENCE and size else None
        if inner[0] == Nodetype.BASE and inner[1][0] != "string":
            dt = _DTYPES[inner[1][0]]
            return lambda value: _array(where, value, dt, fixed, bound)
        one = self._struct(inner[1]) if inner[0] == Nodetype.NAME else _scalar(where, *inner[1])

        def convert_list(value: Any) -> list[Any]:
            if value is None:
                value = [None] * (fixed or 0)
            if isinstance(value, str | bytes | Mapping) or not hasattr(value, "__len__"):
                raise SerializationError(
                    f"{where}: expected a sequence, got {type(value).__name__}"
                )
            _check_len(where, len(value), fixed, bound)
            return [one(v) for v in value]

        return convert_list


def _check_len(where: str, n: int, fixed: int | None, bound: int | None) -> None:
    if fixed is not None and n != fixed:
        raise SerializationError(f"{where}: {n} elements for a fixed array of {fixed}")
    if bound is not None and n > bound:
        raise SerializationError(f"{where}: {n} elements, more than the bound {bound}")


def _scalar(where: str, base: str, string_bound: int) -> Convert:
    if base == "string":

        def convert_string(v: Any) -> str:
            if type(v) is str and not string_bound:
                return v
            if v is None:
                return ""
            if not isinstance(v, str):
                raise SerializationError(f"{where}: expected str, got {_show(v)}")
            if string_bound and len(v.encode("utf-8", "surrogatepass")) > string_bound:
                raise SerializationError(
                    f"{where}: {len(v.encode('utf-8', 'surrogatepass'))} bytes > bound "
                    f"{string_bound}"
                )
            return v

        return convert_string
    if base == "bool":

        def convert_bool(v: Any) -> bool:
            if type(v) is bool:
                return v
            if v is None:
                return False
            if not isinstance(v, bool | int | np.bool_ | np.integer):
                raise SerializationError(f"{where}: expected a bool, got {_show(v)}")
            return bool(v)

        return convert_bool
    if base in ("float32", "float64"):
        single = base == "float32"

        def convert_float(v: Any) -> float:
            if type(v) is float and not single:
                return v
            if v is None:
                return 0.0
            if not isinstance(v, int | float | np.integer | np.floating):
                raise SerializationError(f"{where}: expected a number, got {_show(v)}")
            try:
                f = float(v)
                if single:
                    _F32.pack(f)
            except (OverflowError, struct.error) as exc:
                raise SerializationError(f"{where}: {_show(v)} does not fit a {base}") from exc
            return f

        return convert_float
    lo, hi = _RANGES[base]

    def convert_int(v: Any) -> int:
        if type(v) is int and lo <= v <= hi:
            return v
        if v is None:
            return 0
        if isinstance(v, bytes | bytearray) and hi == 255:  # rclpy's byte: one-byte bytes
            if len(v) != 1:
                raise SerializationError(f"{where}: {len(v)} bytes for a {base}")
            return v[0]
        if isinstance(v, str) and base == "char" and len(v) == 1:
            v = ord(v)
        if isinstance(v, float) or not isinstance(v, int | np.integer):
            raise SerializationError(f"{where}: expected an integer, got {_show(v)}")
        if not lo <= v <= hi:
            raise SerializationError(f"{where}: {_show(v)} does not fit a {base}")
        return int(v)

    return convert_int


def _array(
    where: str, value: Any, dt: np.dtype[Any], fixed: int | None, bound: int | None
) -> np.ndarray:
    if value is None:
        arr = np.zeros(fixed or 0, dt)
    elif (
        type(value) is np.ndarray
        and value.dtype == dt
        and value.ndim == 1
        and value.flags.c_contiguous
    ):
        arr = value
    else:
        arr = _to_array(where, value, dt)
    _check_len(where, arr.shape[0], fixed, bound)
    return arr


def _to_array(where: str, value: Any, dt: np.dtype[Any]) -> np.ndarray:
    if isinstance(value, bytes | bytearray | memoryview) and dt.itemsize == 1 and dt.kind != "b":
        src: np.ndarray = np.frombuffer(value, np.uint8)
    else:
        try:
            src = np.asarray(value)
        except (ValueError, TypeError) as exc:
            raise SerializationError(f"{where}: not an array: {exc}") from exc
    if src.ndim != 1:
        if src.ndim == 0 or src.size == 0:
            src = src.reshape(-1)
        else:
            raise SerializationError(f"{where}: expected a 1-d array, got shape {src.shape}")
    if src.size == 0:
        return np.empty(0, dt)
    if src.dtype == np.dtype("S1") and dt.itemsize == 1:  # rclpy's byte[]: one-byte bytes
        src = src.view(np.uint8)
    if dt.kind in "iu":
        if src.dtype.kind not in "iub":
            raise SerializationError(f"{where}: expected integers, got {src.dtype} values")
        info = np.iinfo(dt)
        lo, hi = int(src.min()), int(src.max())
        if lo < info.min or hi > info.max:
            raise SerializationError(f"{where}: values {lo}..{hi} do not fit {dt}")
    elif dt.kind == "f" and src.dtype.kind not in "iufb":
        raise SerializationError(f"{where}: expected numbers, got {src.dtype} values")
    elif dt.kind == "b" and src.dtype.kind not in "iub":
        raise SerializationError(f"{where}: expected bools, got {src.dtype} values")
    return np.ascontiguousarray(src, dtype=dt)
