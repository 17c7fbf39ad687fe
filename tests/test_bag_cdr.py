"""The CDR codec (rosbags' serializers behind bag/cdr.py's input checks) against rclpy's
serializer (the reference: what is on the wire).

For every installed message type with a Python class (the project's 5, DiagnosticArray,
Float64, Clock, and ~150 standard ones), random messages are serialized both ways: the
bytes must be equal (except alignment padding, which rclpy leaves uninitialized), our
decoder must read rclpy's bytes field by field, and rclpy must read ours.
"""

from __future__ import annotations

import importlib
import os
import sys
import tempfile
import zlib
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault(
    "ROS_LOG_DIR", os.path.join(tempfile.gettempdir(), "disk_flutter_ros-test-roslog")
)

from rclpy.serialization import deserialize_message, serialize_message
from rosbags.interfaces import Nodetype

from disk_flutter_ros.bag import schemas
from disk_flutter_ros.bag.cdr import Codec
from disk_flutter_ros.bag.errors import SerializationError, UnknownSchemaError
from disk_flutter_ros.bag.msgdef import parse_definition

from cdr_support import padding_mask, plain

SHARE = Path(sys.prefix) / "share"
NAMED = (
    "disk_flutter_msgs/msg/SpindleSpeed",
    "disk_flutter_msgs/msg/ProbeFrame",
    "disk_flutter_msgs/msg/FlutterStatus",
    "disk_flutter_msgs/msg/SafeSpeed",
    "disk_flutter_msgs/msg/Spectrum",
    "diagnostic_msgs/msg/DiagnosticArray",
    "std_msgs/msg/Float64",
    "rosgraph_msgs/msg/Clock",
)
_INT_RANGE = {
    "int8": (-(2**7), 2**7 - 1),
    "uint8": (0, 2**8 - 1),
    "byte": (0, 255),
    "char": (0, 255),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}
WORDS = ("", "a", "saw1", "p0", "Grüße ✓", "x" * 37, "tab\tnew\nline")


def python_class(type_name: str):
    pkg, _, typ = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), typ)


def importable_types() -> list[str]:
    out = []
    for p in sorted(SHARE.glob("*/msg/*.msg")):
        name = f"{p.parent.parent.name}/msg/{p.stem}"
        try:
            python_class(name)
        except (ImportError, AttributeError):
            continue
        out.append(name)
    return out


# -- random messages in "decoded" form (what our decoder returns, as plain data) -----------
def fields_of(type_name: str) -> list:
    """[(name, rosbags field descriptor)] of an installed type."""
    return schemas.parsed(type_name).types[type_name][1]


def rand_base(rng, base: str, string_bound: int):
    if base == "string":
        if string_bound:
            return "b" * int(rng.integers(0, string_bound + 1))
        return WORDS[int(rng.integers(len(WORDS)))]
    if base == "bool":
        return bool(rng.integers(2))
    if base == "float32":
        return float(np.float32(rng.normal() * 10.0 ** rng.integers(-6, 6)))
    if base == "float64":
        return float(rng.normal() * 10.0 ** rng.integers(-12, 12))
    lo, hi = _INT_RANGE[base]
    pick = int(rng.integers(4))
    return (lo, hi, 0, int(rng.integers(lo // 2, hi // 2 + 1)) if hi < 2**62 else 12345)[pick]


def rand_field(rng, desc):
    kind, arg = desc
    if kind == Nodetype.NAME:
        return rand_msg(rng, arg)
    if kind == Nodetype.BASE:
        return rand_base(rng, *arg)
    inner, size = arg
    if kind == Nodetype.ARRAY:
        n = size
    else:
        n = int(rng.integers(0, 6 if not size else size + 1))
    return [rand_field(rng, inner) for _ in range(n)]


def rand_msg(rng, type_name: str) -> dict:
    return {name: rand_field(rng, desc) for name, desc in fields_of(type_name)}


def to_rclpy(type_name: str, d: dict):
    """Build the rclpy message of a plain dict (byte fields as one-byte bytes)."""
    msg = python_class(type_name)()
    for name, (kind, arg) in fields_of(type_name):
        v = d[name]
        if kind == Nodetype.NAME:
            v = to_rclpy(arg, v)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE) and arg[0][0] == Nodetype.NAME:
            v = [to_rclpy(arg[0][1], x) for x in v]
        elif kind == Nodetype.BASE and arg[0] == "byte":
            v = bytes([v])
        elif kind != Nodetype.BASE and arg[0] == (Nodetype.BASE, ("byte", 0)):
            v = [bytes([x]) for x in v]
        setattr(msg, name, v)
    return msg


def masked_equal(ours: bytes, theirs: bytes, mask: bytes, exact: bool = True) -> bool:
    """Equal except where ``mask`` marks alignment padding (rclpy leaves it uninitialized).

    ``exact=False``: rclpy's buffer may be longer than the data, by what Fast DDS's size
    *estimate* over-counts (fixed-size types rounded up to 4 bytes, 4 bytes of alignment per
    empty sequence of 8-byte elements): a tail after the data is then allowed. (The bytes a
    publisher really sends carry no such tail: test_recorder compares them exactly.)
    """
    extra = len(theirs) - len(ours)
    if len(mask) != len(ours) or extra < 0 or (exact and extra != 0):
        return False
    return all(a == b for a, b, keep in zip(ours, theirs, mask, strict=False) if keep)


TYPES = importable_types()


def test_sweep_covers_the_named_types():
    assert set(NAMED) <= set(TYPES)
    assert len(TYPES) > 120


@pytest.mark.parametrize("type_name", TYPES)
def test_cdr_equals_rclpy_serialization(type_name):
    codec = schemas.codec(type_name)
    cls = python_class(type_name)
    rng = np.random.default_rng(zlib.crc32(type_name.encode()))
    samples = [rand_msg(rng, type_name) for _ in range(4)]
    # the default-constructed message too (rclpy's defaults, including .msg default values)
    default = cls()
    theirs = serialize_message(default)
    ours = codec.encode(default)
    exact = type_name in NAMED
    assert masked_equal(ours, theirs, padding_mask(codec, default), exact), type_name
    for d in samples:
        ref = to_rclpy(type_name, d)
        theirs = serialize_message(ref)
        ours = codec.encode(d)
        assert masked_equal(ours, theirs, padding_mask(codec, d), exact), (type_name, d)
        # encoding the rclpy object gives the same bytes as encoding the dict
        assert codec.encode(ref) == ours
        # our decoder reads rclpy's bytes, field by field
        back = codec.decode(theirs)
        assert back.__msgtype__ == type_name
        assert plain(back) == d
        # rclpy reads ours
        assert deserialize_message(ours, cls) == ref
        # and a decoded message re-encodes to the same bytes
        assert codec.encode(back) == ours


@pytest.mark.parametrize("type_name", NAMED)
def test_named_types_field_by_field(type_name):
    """The types the project records, with attribute access on the decoded object."""
    codec = schemas.codec(type_name)
    rng = np.random.default_rng(7)
    for _ in range(20):
        d = rand_msg(rng, type_name)
        ref = to_rclpy(type_name, d)
        msg = codec.decode(serialize_message(ref))
        for name, (kind, arg) in fields_of(type_name):
            got, want = getattr(msg, name), getattr(ref, name)
            if kind == Nodetype.NAME or (kind != Nodetype.BASE and arg[0][0] == Nodetype.NAME):
                assert codec_eq(got, want), (type_name, name)
            elif kind != Nodetype.BASE:
                np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
            elif arg[0] == "byte":
                assert bytes([got]) == want
            else:
                assert got == want, (type_name, name)


def codec_eq(ours, ref) -> bool:
    if isinstance(ref, list):
        return len(ours) == len(ref) and all(codec_eq(a, b) for a, b in zip(ours, ref, strict=True))
    if not hasattr(ref, "get_fields_and_field_types"):
        if isinstance(ref, bytes):
            return bytes([ours]) == ref
        if isinstance(ref, np.ndarray | list) or hasattr(ref, "typecode"):
            return np.array_equal(np.asarray(ours), np.asarray(ref))
        return ours == ref
    return all(
        codec_eq(getattr(ours, k), getattr(ref, k)) for k in ref.get_fields_and_field_types()
    )


def test_probe_frame_samples_are_a_numpy_view():
    from disk_flutter_msgs.msg import ProbeFrame

    m = ProbeFrame(probe_id="p3", sample_rate_hz=20_000.0)
    m.samples_m = (np.arange(1000, dtype=np.float32) * 1e-6).astype(np.float32)
    data = serialize_message(m)
    d = schemas.codec("disk_flutter_msgs/msg/ProbeFrame").decode(data)
    assert isinstance(d.samples_m, np.ndarray) and d.samples_m.dtype == np.float32
    assert not d.samples_m.flags.writeable  # shares the message buffer, no copy
    np.testing.assert_array_equal(d.samples_m, np.asarray(m.samples_m))
    assert d.probe_id == "p3" and d.sample_rate_hz == 20_000.0


def test_diagnostic_level_bytes_and_int_encode_alike():
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    c = schemas.codec("diagnostic_msgs/msg/DiagnosticArray")
    ref = DiagnosticArray(
        status=[DiagnosticStatus(level=b"\x02", name="n", values=[KeyValue(key="k", value="v")])]
    )
    as_int = {"status": [{"level": 2, "name": "n", "values": [{"key": "k", "value": "v"}]}]}
    assert c.encode(ref) == c.encode(as_int)
    assert c.decode(serialize_message(ref)).status[0].level == 2


def test_decoded_classes_carry_constants_and_compare():
    c = schemas.codec("disk_flutter_msgs/msg/FlutterStatus")
    a = c.decode(c.encode({"state": "FLUTTER", "level": 2}))
    assert a.ERROR == 2 and a.STATE_FLUTTER == "FLUTTER"
    assert a.level == a.ERROR and a.state == a.STATE_FLUTTER
    b = c.decode(c.encode({"state": "FLUTTER", "level": 2}))
    assert a == b and a != c.decode(c.encode({"state": "OK"}))
    assert "FlutterStatus(" in repr(a)


@pytest.mark.parametrize(
    ("type_name", "value", "match"),
    [
        ("disk_flutter_msgs/msg/FlutterStatus", {"level": 300}, "FlutterStatus.level"),
        ("disk_flutter_msgs/msg/FlutterStatus", {"level": -1}, "FlutterStatus.level"),
        ("disk_flutter_msgs/msg/FlutterStatus", {"level": 1.5}, "FlutterStatus.level"),
        ("disk_flutter_msgs/msg/FlutterStatus", {"speed_rpm": "fast"}, "speed_rpm"),
        ("disk_flutter_msgs/msg/FlutterStatus", {"state": 3}, "FlutterStatus.state"),
        ("disk_flutter_msgs/msg/FlutterStatus", {"sate": "OK"}, "unknown field"),
        ("disk_flutter_msgs/msg/ProbeFrame", {"samples_m": [[1.0, 2.0]]}, "samples_m"),
        ("disk_flutter_msgs/msg/ProbeFrame", {"samples_m": ["a"]}, "samples_m"),
        ("disk_flutter_msgs/msg/SafeSpeed", {"direction": 200}, "SafeSpeed.direction"),
        ("sensor_msgs/msg/Imu", {"orientation_covariance": [0.0] * 8}, "fixed array of 9"),
        ("diagnostic_msgs/msg/DiagnosticArray", {"status": "x"}, "expected a sequence"),
    ],
)
def test_encode_errors_name_the_field(type_name, value, match):
    with pytest.raises(SerializationError, match=match):
        schemas.codec(type_name).encode(value)


def test_encode_object_missing_a_field():
    class Partial:
        saw_id = "s"

    with pytest.raises(SerializationError, match="header"):
        schemas.codec("disk_flutter_msgs/msg/SpindleSpeed").encode(Partial())


def test_decode_errors():
    c = schemas.codec("disk_flutter_msgs/msg/ProbeFrame")
    good = c.encode({"probe_id": "p0", "samples_m": np.ones(10, np.float32)})
    for cut in (2, 10, 30, len(good) - 3):
        with pytest.raises(SerializationError, match="ProbeFrame"):
            c.decode(good[:cut])
    with pytest.raises(SerializationError, match="encapsulation 0003 is not supported"):
        c.decode(b"\x00\x03\x00\x00" + good[4:])  # PL_CDR_LE
    bad_len = bytearray(good)
    bad_len[-44:-40] = (10**6).to_bytes(4, "little")  # the samples count
    with pytest.raises(SerializationError, match=r"at field ProbeFrame\.samples_m: .*1000000"):
        c.decode(bytes(bad_len))
    bad_string = bytearray(good)
    bad_string[12:16] = (2**32 - 1).to_bytes(4, "little")  # the frame_id length
    with pytest.raises(
        SerializationError, match=r"ProbeFrame\.header > Header\.frame_id: .*4294967295"
    ):
        c.decode(bytes(bad_string))


def test_big_endian_cdr_is_read():
    c = schemas.codec("disk_flutter_msgs/msg/ProbeFrame")
    msg = {"probe_id": "p0", "radius_m": 0.25, "samples_m": np.arange(5, dtype=np.float32)}
    big = bytes(c.typestore.serialize_cdr(c.to_message(msg), c.type_name, little_endian=False))
    assert big[:2] == b"\x00\x00" and big != c.encode(msg)
    back = c.decode(big)
    assert back.probe_id == "p0" and back.radius_m == 0.25
    assert back.samples_m.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_a_size_estimate_tail_is_ignored():
    """rclpy's serialize_message may leave a few bytes after the data (Fast DDS sizes the
    buffer by an estimate); they are not part of the message."""
    c = schemas.codec("disk_flutter_msgs/msg/Spectrum")
    data = c.encode({"probe_id": "p", "freq_hz": [1.0], "amplitude_m": [2.0]})
    back = c.decode(data + bytes(8))
    assert back.freq_hz.tolist() == [1.0] and back.amplitude_m.tolist() == [2.0]


def test_bounded_types_are_enforced():
    c = Codec(parse_definition("t/msg/B", "string<=3 s\nint32[<=2] v\nfloat32[2] f\n"))
    ok = c.decode(c.encode({"s": "abc", "v": [1, 2], "f": [1.0, 2.0]}))
    assert ok.s == "abc" and ok.v.tolist() == [1, 2] and ok.f.tolist() == [1.0, 2.0]
    with pytest.raises(SerializationError, match="bound 3"):
        c.encode({"s": "abcd"})
    with pytest.raises(SerializationError, match="bound 2"):
        c.encode({"v": [1, 2, 3]})
    with pytest.raises(SerializationError, match="fixed array of 2"):
        c.encode({"f": [1.0]})
    # a missing fixed array takes its default (zeros), as in rclpy
    assert c.decode(c.encode({})).f.tolist() == [0.0, 0.0]


def test_msg_default_values_are_used_and_checked():
    c = schemas.codec("geometry_msgs/msg/Quaternion")
    assert c.decode(c.encode({})).w == 1.0  # float64 w 1
    # rosbags parses any text after a field as its default: it is checked when it is used
    bad = Codec(parse_definition("t/msg/D", "float64 a nope\nint32 b\n"))
    assert bad.decode(bad.encode({"a": 2.0})).a == 2.0
    with pytest.raises(SerializationError, match=r"D\.a: expected a number, got 'nope'"):
        bad.encode({"b": 1})


def test_empty_message_and_unknown_nested_type():
    from std_msgs.msg import Empty

    c = schemas.codec("std_msgs/msg/Empty")
    assert c.encode({}) == b"\x00\x01\x00\x00\x00"
    assert c.encode(Empty()) == b"\x00\x01\x00\x00\x00"
    assert plain(c.decode(serialize_message(Empty()))) == {}
    with pytest.raises(UnknownSchemaError, match="t/msg/Missing"):
        parse_definition("t/msg/A", "Missing m\n")
    with pytest.raises(UnknownSchemaError, match="wstring"):
        parse_definition("t/msg/W", "wstring w\n")


def test_numeric_array_inputs():
    """numpy arrays, array.array (rclpy), lists, bytes all encode a numeric sequence."""
    import array

    c = schemas.codec("disk_flutter_msgs/msg/Spectrum")
    want = c.encode({"freq_hz": [1.0, 2.5], "amplitude_m": [0.0, 1e-6]})
    for fr, amp in (
        (np.array([1.0, 2.5]), np.array([0.0, 1e-6], np.float32)),
        (array.array("f", [1.0, 2.5]), array.array("d", [0.0, 1e-6])),
        ((1.0, 2.5), (0.0, np.float32(1e-6))),
    ):
        assert c.encode({"freq_hz": fr, "amplitude_m": amp}) == want
    u8 = schemas.codec("std_msgs/msg/UInt8MultiArray")
    assert u8.encode({"data": b"\x01\x02"}) == u8.encode({"data": [1, 2]})
    with pytest.raises(SerializationError, match="integers"):
        u8.encode({"data": [1.5]})


def test_byte_is_an_unsigned_octet():
    """ROS 2's byte is an octet (rclpy: one-byte bytes, 0..255); rosbags alone reads it as
    int8: the codec reads 0xff as 255, as rclpy does."""
    from std_msgs.msg import Byte, ByteMultiArray

    c = schemas.codec("std_msgs/msg/Byte")
    assert c.decode(serialize_message(Byte(data=b"\xff"))).data == 255
    assert c.encode({"data": 255}) == serialize_message(Byte(data=b"\xff"))[:5]
    arr = schemas.codec("std_msgs/msg/ByteMultiArray")
    ref = ByteMultiArray(data=[b"\x00", b"\x80", b"\xff"])
    assert arr.decode(serialize_message(ref)).data.tolist() == [0, 128, 255]
