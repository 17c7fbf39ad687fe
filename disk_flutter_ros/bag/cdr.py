"""CDR (XCDR1, little endian: what ROS 2 / Fast DDS put on the wire and rosbag2 stores)
encoder and decoder compiled from parsed .msg definitions. Pure Python + numpy, no rclpy.

Layout: a 4-byte encapsulation header ``00 01 00 00`` (CDR_LE), then the fields in order;
every primitive is aligned to its size (8 for 64-bit types) relative to the end of the
header; a string is a uint32 length (with the NUL) + UTF-8 bytes + NUL; a sequence is a
uint32 count + the elements (the elements' alignment is applied only if there is at least
one, as Fast CDR does); a fixed array has no count. Padding is written as zeros.

The output is the serialized data exactly as a publisher sends it (and a recorder stores
it). ``rclpy.serialization.serialize_message`` returns the same bytes, except that its
padding bytes are left uninitialized and its buffer is sized by Fast DDS's size *estimate*,
which for some types (fixed-size ones, empty sequences of 8-byte elements) adds a few
trailing bytes after the data; decoders ignore them.

Decoded messages are instances of small generated classes (attribute access, ``__eq__``,
``to_dict()``, the .msg constants as class attributes, ``_type`` = ``pkg/msg/Type``).
Numeric arrays decode to read-only numpy arrays that share the bag's buffer (no per-element
Python work: a ProbeFrame's float32[] samples are one ``np.frombuffer``); strings to str,
``byte``/``char``/integers to int, ``bool`` to bool.

Encoding accepts rclpy message objects, the decoded objects, or dicts (missing keys take the
field's default). ``byte`` fields accept one-byte ``bytes`` (as rclpy gives them) or int.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from typing import Any, SupportsIndex

import numpy as np

from .errors import SchemaParseError, SerializationError, UnknownSchemaError
from .msgdef import PRIMITIVES, FieldType, MsgSpec, full_name

CDR_LE_HEADER = b"\x00\x01\x00\x00"

_U32 = struct.Struct("<I")
_unpack_u32 = _U32.unpack_from
_pack_u32 = _U32.pack
_DTYPES: dict[str, np.dtype[Any]] = {
    name: np.dtype("<" + code if code != "?" else "?") for name, (code, _) in PRIMITIVES.items()
}
_INT_KINDS = "iu"
_ZEROS = tuple(bytes(k) for k in range(8))

#: Deepest nesting of message types a schema may use (ROS 2's own types nest a few levels;
#: a bag's schema is a file: a deeper one is refused rather than decoded by recursion).
MAX_NESTING = 64

Decoder = Callable[[memoryview, int], tuple[Any, int]]
Encoder = Callable[[bytearray, Any], None]


class Message:
    """Base of the generated message classes."""

    __slots__ = ()
    _type: str = ""
    _fields: tuple[str, ...] = ()

    def __repr__(self) -> str:
        inner = ", ".join(f"{n}={getattr(self, n)!r}" for n in self._fields)
        return f"{self._type.rsplit('/', 1)[-1]}({inner})"

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        for n in self._fields:
            a, b = getattr(self, n), getattr(other, n)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        """Plain data: nested messages to dicts, numpy arrays to lists."""
        return {n: _plain(getattr(self, n)) for n in self._fields}


def _plain(v: Any) -> Any:
    if isinstance(v, Message):
        return v.to_dict()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return v


def _make_class(spec: MsgSpec) -> type[Message]:
    names = tuple(f.name for f in spec.fields)
    ns: dict[str, Any] = {"__slots__": names, "_type": spec.name, "_fields": names}
    nfields, slots = len(names), frozenset(names)

    # No generated code (no exec): the names come from a bag's schema, a file.
    def _init(self: Any, *args: Any, **kwargs: Any) -> None:
        if len(args) > nfields:
            raise TypeError(f"{spec.name}: {len(args)} values for {nfields} fields")
        unknown = set(kwargs) - slots
        if unknown:
            raise TypeError(f"{spec.name}: no field {sorted(unknown)[0]!r}")
        for n, v in zip(names, args, strict=False):
            setattr(self, n, v)
        for n in names[len(args) :]:
            setattr(self, n, kwargs.get(n))

    ns["__init__"] = _init
    for c in spec.constants:
        if c.name not in names:
            ns[c.name] = c.value
    return type(spec.name.rsplit("/", 1)[-1], (Message,), ns)


def _align(n: int) -> int:
    return n - 1


class Codec:
    """Encoder and decoder of one message type (and the types it uses).

    ``specs`` maps full names ``pkg/msg/Type`` to parsed definitions and must hold every type
    reachable from ``type_name``.
    """

    def __init__(self, type_name: str, specs: Mapping[str, MsgSpec]) -> None:
        self.type_name = full_name(type_name)
        self._specs = specs
        #: Fewest bytes each reachable type takes on the wire (no padding counted): a bound
        #: an array's element count must fit in the bytes left before it is decoded.
        self._min_size = _check_graph(self.type_name, specs)
        self._classes: dict[str, type[Message]] = {}
        self._dec: dict[str, Decoder] = {}
        self._enc: dict[str, Encoder] = {}
        self.message_class = self._class(self.type_name)
        self._decode_root = self._struct_decoder(self.type_name)
        self._encode_root = self._struct_encoder(self.type_name)

    # -- public ----------------------------------------------------------------------------
    def decode(self, data: bytes | bytearray | memoryview) -> Any:
        """CDR bytes (with the 4-byte encapsulation header) -> message object."""
        view = memoryview(data)
        if len(view) < 4:
            raise SerializationError(f"{self.type_name}: {len(view)} bytes, no CDR header")
        if view[1] != 1 or view[0] != 0:
            kind = "big-endian CDR" if view[1] == 0 else f"encapsulation {bytes(view[:2]).hex()}"
            raise SerializationError(f"{self.type_name}: {kind} is not supported (CDR_LE only)")
        try:
            msg, _ = self._decode_root(view[4:], 0)
        except (struct.error, IndexError, ValueError, UnicodeDecodeError, RecursionError) as exc:
            if isinstance(exc, SerializationError):
                raise
            raise SerializationError(
                f"{self.type_name}: cannot decode {len(view)} bytes: {exc}"
            ) from exc
        return msg

    def encode(self, msg: Any) -> bytes:
        """Message object or dict -> CDR bytes (with the encapsulation header)."""
        out = bytearray(CDR_LE_HEADER)
        self._encode_root(out, msg)
        return bytes(out)

    def padding_mask(self, msg: Any) -> bytes:
        """One byte per encoded byte: 0 where the encoding of ``msg`` has alignment padding,
        1 elsewhere (padding bytes are unspecified in other serializers' output)."""
        data = self.encode(msg)
        marker = _MaskingBuffer(CDR_LE_HEADER)
        self._encode_root(marker, msg)
        assert bytes(marker) == data
        return bytes(marker.mask)

    # -- classes ---------------------------------------------------------------------------
    def _spec(self, name: str) -> MsgSpec:
        try:
            return self._specs[name]
        except KeyError:
            raise UnknownSchemaError(
                f"no definition of {name} (needed by {self.type_name})"
            ) from None

    def _elem_min_size(self, t: FieldType) -> int:
        if t.is_message:
            return self._min_size[t.base]
        if t.is_string:
            return 4
        return PRIMITIVES[t.base][1]

    def _class(self, name: str) -> type[Message]:
        cls = self._classes.get(name)
        if cls is None:
            cls = self._classes[name] = _make_class(self._spec(name))
        return cls

    # -- decoders --------------------------------------------------------------------------
    def _struct_decoder(self, name: str) -> Decoder:
        if name in self._dec:
            return self._dec[name]
        spec = self._spec(name)
        cls = self._class(name)

        def lazy(buf: memoryview, pos: int) -> tuple[Any, int]:  # recursion guard
            return self._dec[name](buf, pos)

        self._dec[name] = lazy
        ops = tuple(self._field_decoder(spec.name, f.name, f.type) for f in spec.fields)
        if not ops:

            def dec_empty(buf: memoryview, pos: int) -> tuple[Any, int]:
                if pos >= len(buf):
                    raise SerializationError(f"{name}: empty structure past the end of the data")
                return cls(), pos + 1  # uint8 structure_needs_at_least_one_member

            self._dec[name] = dec_empty
            return dec_empty

        def dec(buf: memoryview, pos: int) -> tuple[Any, int]:
            vals: list[Any] = []
            append = vals.append
            for op in ops:
                v, pos = op(buf, pos)
                append(v)
            return cls(*vals), pos

        self._dec[name] = dec
        return dec

    def _field_decoder(self, owner: str, fname: str, t: FieldType) -> Decoder:
        if t.base == "wstring":
            raise UnknownSchemaError(f"{owner}.{fname}: wstring is not supported")
        if t.array is None:
            return self._scalar_decoder(t)
        elem = FieldType(t.base, None, None, t.string_bound)
        fixed = t.array if t.array >= 0 else None
        if t.is_primitive:
            dt = _DTYPES[t.base]
            size = dt.itemsize
            m = _align(size)

            def dec_prim_array(buf: memoryview, pos: int) -> tuple[Any, int]:
                if fixed is None:
                    pos = (pos + 3) & ~3
                    (n,) = _unpack_u32(buf, pos)
                    pos += 4
                else:
                    n = fixed
                if n == 0:
                    return np.empty(0, dt), pos
                pos = (pos + m) & ~m
                end = pos + n * size
                if end > len(buf):
                    raise SerializationError(
                        f"{owner}.{fname}: {n} elements overrun the {len(buf)}-byte message"
                    )
                return np.frombuffer(buf, dt, n, pos), end

            return dec_prim_array
        one = self._scalar_decoder(elem)
        least = self._elem_min_size(elem)

        def dec_array(buf: memoryview, pos: int) -> tuple[Any, int]:
            if fixed is None:
                pos = (pos + 3) & ~3
                (n,) = _unpack_u32(buf, pos)
                pos += 4
            else:
                n = fixed
            if n * least > len(buf) - pos:
                # every element takes at least `least` bytes: the work a schema can ask for
                # is bounded by the message's size, not by the count it declares
                raise SerializationError(
                    f"{owner}.{fname}: {n} elements of at least {least} bytes overrun the "
                    f"{len(buf)}-byte message"
                )
            out = []
            for _ in range(n):
                v, pos = one(buf, pos)
                out.append(v)
            return out, pos

        return dec_array

    def _scalar_decoder(self, t: FieldType) -> Decoder:
        if t.is_message:
            return self._struct_decoder(t.base)
        if t.base == "string":

            def dec_string(buf: memoryview, pos: int) -> tuple[Any, int]:
                pos = (pos + 3) & ~3
                (n,) = _unpack_u32(buf, pos)
                pos += 4
                end = pos + n
                if end > len(buf):
                    raise SerializationError(f"string of {n} bytes overruns the message")
                return (str(buf[pos : end - 1], "utf-8") if n > 1 else ""), end

            return dec_string
        code, size = PRIMITIVES[t.base]
        unpack = struct.Struct("<" + code).unpack_from
        m = _align(size)
        if size == 1:

            def dec_byte(buf: memoryview, pos: int) -> tuple[Any, int]:
                return unpack(buf, pos)[0], pos + 1

            return dec_byte

        def dec_prim(buf: memoryview, pos: int) -> tuple[Any, int]:
            pos = (pos + m) & ~m
            return unpack(buf, pos)[0], pos + size

        return dec_prim

    # -- encoders --------------------------------------------------------------------------
    def _struct_encoder(self, name: str) -> Encoder:
        if name in self._enc:
            return self._enc[name]
        spec = self._spec(name)

        def lazy(out: bytearray, value: Any) -> None:
            self._enc[name](out, value)

        self._enc[name] = lazy
        names = tuple(f.name for f in spec.fields)
        defaults = tuple(f.default for f in spec.fields)
        ops = tuple(self._field_encoder(spec.name, f.name, f.type) for f in spec.fields)
        known = frozenset(names)

        def enc(out: bytearray, msg: Any) -> None:
            if not ops:
                out.append(0)  # uint8 structure_needs_at_least_one_member
                return
            if isinstance(msg, Mapping):
                extra = set(msg) - known
                if extra:
                    raise SerializationError(
                        f"{name}: unknown field(s) {sorted(extra)} (fields: {list(names)})"
                    )
                for fname, default, op in zip(names, defaults, ops, strict=True):
                    op(out, msg.get(fname, default))
                return
            for fname, op in zip(names, ops, strict=True):
                try:
                    v = getattr(msg, fname)
                except AttributeError:
                    raise SerializationError(
                        f"{name}: {type(msg).__name__} object has no field {fname!r}"
                    ) from None
                op(out, v)

        self._enc[name] = enc
        return enc

    def _field_encoder(self, owner: str, fname: str, t: FieldType) -> Encoder:
        where = f"{owner}.{fname}"
        if t.base == "wstring":
            raise UnknownSchemaError(f"{where}: wstring is not supported")
        if t.array is None:
            return self._scalar_encoder(where, t)
        fixed = t.array if t.array >= 0 else None
        bound = t.bound
        elem = FieldType(t.base, None, None, t.string_bound)

        def check_len(n: int) -> None:
            if fixed is not None and n != fixed:
                raise SerializationError(f"{where}: {n} elements for a fixed array of {fixed}")
            if bound is not None and n > bound:
                raise SerializationError(f"{where}: {n} elements, more than the bound {bound}")

        if t.is_primitive:
            dt = _DTYPES[t.base]
            m = _align(dt.itemsize)
            as_int = dt.kind in _INT_KINDS

            def enc_prim_array(out: bytearray, value: Any) -> None:
                arr = _to_array(where, value, dt, as_int)
                n = arr.shape[0]
                check_len(n)
                if fixed is None:
                    out.extend(_ZEROS[-len(out) & 3])
                    out += _pack_u32(n)
                if n:
                    out.extend(_ZEROS[-(len(out) - 4) & m])
                    out += arr.tobytes()

            return enc_prim_array
        one = self._scalar_encoder(where, elem)

        def enc_array(out: bytearray, value: Any) -> None:
            if value is None:
                value = []
            if isinstance(value, str | bytes | Mapping) or not hasattr(value, "__len__"):
                raise SerializationError(
                    f"{where}: expected a sequence, got {type(value).__name__}"
                )
            check_len(len(value))
            if fixed is None:
                out.extend(_ZEROS[-len(out) & 3])
                out += _pack_u32(len(value))
            for v in value:
                one(out, v)

        return enc_array

    def _scalar_encoder(self, where: str, t: FieldType) -> Encoder:
        if t.is_message:
            sub = self._struct_encoder(t.base)

            def enc_msg(out: bytearray, value: Any) -> None:
                sub(out, {} if value is None else value)

            return enc_msg
        if t.base == "string":
            sbound = t.string_bound

            def enc_string(out: bytearray, value: Any) -> None:
                if value is None:
                    value = ""
                if not isinstance(value, str):
                    raise SerializationError(f"{where}: expected str, got {value!r}")
                raw = value.encode("utf-8")
                if sbound is not None and len(raw) > sbound:
                    raise SerializationError(f"{where}: {len(raw)} bytes > bound {sbound}")
                out.extend(_ZEROS[-len(out) & 3])
                out += _pack_u32(len(raw) + 1)
                out += raw
                out.append(0)

            return enc_string
        code, size = PRIMITIVES[t.base]
        pack = struct.Struct("<" + code).pack
        m = _align(size)
        base = t.base

        def enc_prim(out: bytearray, value: Any) -> None:
            if value is None:
                value = False if base == "bool" else 0
            elif isinstance(value, bytes | bytearray) and base in ("byte", "char", "uint8"):
                if len(value) != 1:
                    raise SerializationError(f"{where}: {len(value)} bytes for a {base}")
                value = value[0]
            elif isinstance(value, str) and base == "char" and len(value) == 1:
                value = ord(value)
            elif code in "bBhHiIqQ":
                if isinstance(value, float) or not isinstance(value, int | np.integer):
                    raise SerializationError(f"{where}: expected an integer, got {value!r}")
            elif code in "fd" and not isinstance(value, int | float | np.integer | np.floating):
                raise SerializationError(f"{where}: expected a number, got {value!r}")
            if m:
                out.extend(_ZEROS[-(len(out) - 4) & m])
            try:
                out += pack(value)
            except (struct.error, OverflowError, TypeError) as exc:
                raise SerializationError(f"{where}: {value!r} does not fit a {base}") from exc

        return enc_prim


def _check_graph(root: str, specs: Mapping[str, MsgSpec]) -> dict[str, int]:
    """Refuse a type graph that cannot be decoded in bounded work: a type that contains
    itself (directly or through others: it has no finite encoding in ROS 2) or nesting deeper
    than ``MAX_NESTING``. Returns the fewest bytes each reachable type takes (no padding;
    an empty structure takes its 1 placeholder byte). Iterative: no recursion on file data.
    """

    def deps(name: str) -> list[FieldType]:
        spec = specs.get(name)
        if spec is None:
            raise UnknownSchemaError(f"no definition of {name} (needed by {root})")
        return [f.type for f in spec.fields if f.type.is_message]

    sizes: dict[str, int] = {}
    on_path: set[str] = set()
    stack: list[tuple[str, int]] = [(root, 0)]
    while stack:
        name, state = stack.pop()
        if state == 0:
            if name in sizes:
                continue
            if name in on_path:
                raise SchemaParseError(f"{root}: type {name} contains itself (recursive schema)")
            if len(on_path) >= MAX_NESTING:
                raise SchemaParseError(f"{root}: types nested more than {MAX_NESTING} levels deep")
            on_path.add(name)
            stack.append((name, 1))
            for t in deps(name):
                if t.base in on_path:
                    raise SchemaParseError(
                        f"{root}: type {t.base} contains itself (recursive schema)"
                    )
                if t.base not in sizes:
                    stack.append((t.base, 0))
            continue
        on_path.discard(name)
        total = 0
        for f in specs[name].fields:
            t = f.type
            if t.is_message:
                one = sizes[t.base]
            elif t.is_string:
                one = 4
            else:
                one = PRIMITIVES[t.base][1]
            if t.array is None:
                total += one
            elif t.array >= 0:
                total += t.array * one
            else:
                total += 4
        sizes[name] = max(total, 1)
    return sizes


def _to_array(where: str, value: Any, dt: np.dtype[Any], as_int: bool) -> np.ndarray:
    if value is None:
        return np.empty(0, dt)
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
    if as_int:
        if src.dtype.kind not in "iub":
            raise SerializationError(f"{where}: expected integers, got {src.dtype} values")
        info = np.iinfo(dt)
        lo, hi = int(src.min()), int(src.max())
        if lo < info.min or hi > info.max:
            raise SerializationError(f"{where}: values {lo}..{hi} do not fit {dt}")
    elif dt.kind == "f" and src.dtype.kind not in "iufb":
        raise SerializationError(f"{where}: expected numbers, got {src.dtype} values")
    return np.ascontiguousarray(src, dtype=dt)


class _MaskingBuffer(bytearray):
    """A bytearray that records which bytes are alignment padding: the encoders write
    padding with ``extend`` and everything else with ``+=`` / ``append``."""

    def __init__(self, initial: bytes) -> None:
        super().__init__(initial)
        self.mask = bytearray(b"\x01" * len(initial))

    def extend(self, other: Any) -> None:
        b = bytes(other)
        super().extend(b)
        self.mask += b"\x00" * len(b)

    def __iadd__(self, other: Any) -> _MaskingBuffer:  # type: ignore[misc]
        b = bytes(other)
        super().extend(b)
        self.mask += b"\x01" * len(b)
        return self

    def append(self, item: SupportsIndex) -> None:
        super().append(item)
        self.mask.append(1)
