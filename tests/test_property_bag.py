"""Property tests (hypothesis) of the bag reading and the replay over random and adversarial
input: no exception but the documented BagError subclasses escapes, damage never leaks
altered messages into the analysis, and the replay never reads OK on invalid probe data.

1. Random files: bytes, MCAP-framed random records (chunks with every compression, right
   or wrong lengths and CRCs) and well-formed bags whose messages carry random CDR bytes.
2. The recorded bags in bags/ mutated (bytes flipped, overwritten, cut, deleted, inserted,
   ranges duplicated): what the reader delivers is a subset of the original messages, the
   replay never raises, and messages lost are visible in its report (an error, or fewer
   analysed than present).
3. Random message dicts (any float, float32 overflow, unicode and NUL in strings,
   out-of-range stamps) written and read back: the same values, or a SerializationError.
4. A healthy stream written to a bag with adversarial probe frames and speeds in between
   (NaN, inf, saturated, empty, impossible rates, duplicate / old / negative stamps, too
   many probe ids): the replay's next update after each invalid message is not OK, and it
   is OK again once good data returns.
"""

from __future__ import annotations

import functools
import itertools
import math
import struct
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
import zstandard
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from test_monitor_support import toy_map

from disk_flutter_ros.bag import (
    BagError,
    BagFormatError,
    BagReader,
    BagWriter,
    SerializationError,
    UnsupportedCompressionError,
    read_messages,
    read_raw_messages,
)
from disk_flutter_ros.monitor import MonitorConfig
from disk_flutter_ros.replay import replay

from rosproc import REPO

MAGIC = b"\x89MCAP0\r\n"
PROBE_TYPE = "disk_flutter_msgs/msg/ProbeFrame"
SPEED_TYPE = "disk_flutter_msgs/msg/SpindleSpeed"
PROBES, SPEED = "/saw1/probes", "/saw1/spindle_speed"
NS = 1_000_000_000
_counter = itertools.count()

PROPERTY = settings(
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("property_bag")


def _file(workdir: Path, data: bytes) -> Path:
    path = workdir / f"f{next(_counter)}.mcap"
    path.write_bytes(data)
    return path


def _read_everything(path: Path) -> tuple[int, list[BagError]]:
    """Read a file every way in report mode; returns the messages decoded and the damages.

    Report mode raises only for a file that is no MCAP file at all (BagFormatError "not an
    MCAP file", at byte 0). A chunk compression it cannot decompress (unknown, such as a
    damaged name) is damage like a corrupt chunk: listed (an UnsupportedCompressionError
    naming the chunk's compression), never raised. Every error names the file."""
    n = 0
    try:
        reader = BagReader(path, on_damage="report")
        reader.summary()
        reader.summary(scan=True)
        reader.metadata()
        for _ in reader.raw_messages():
            pass
        for _ in reader.messages():
            n += 1
        damages = list(reader.damages)
    except BagFormatError as exc:
        documented = "not an MCAP file" in str(exc) and exc.offset == 0
        assert documented and str(path) in str(exc), exc
        return 0, [exc]
    for d in damages:
        assert isinstance(d, BagError) and str(path) in str(d), d
        if isinstance(d, UnsupportedCompressionError):
            assert "compress" in d.reason and d.offset is not None, d
    # raise mode: the first problem as a BagError naming the file, nothing else
    try:
        for _ in read_messages(path):
            pass
    except BagError as exc:
        assert str(path) in str(exc), exc
    return n, damages


#: Replay settings of the random-file tests (fewer spectra: the analysis is not the point).
CFG_REPLAY = MonitorConfig(spectrum_rate_hz=1.0)


# -- 1. random files --------------------------------------------------------------------------
def _record(op: int, body: bytes, length: int | None = None) -> bytes:
    return struct.pack("<BQ", op, len(body) if length is None else length) + body


def _mcap_str(s: bytes) -> bytes:
    return struct.pack("<I", len(s)) + s


@st.composite
def chunk_records(draw) -> bytes:
    """A chunk record whose head is plausible and whose content is random records."""
    inner = b"".join(
        _record(draw(st.sampled_from([3, 4, 5, 0x0C, 0x42])), draw(st.binary(max_size=40)))
        for _ in range(draw(st.integers(0, 4)))
    )
    comp = draw(st.sampled_from(["", "zstd", "lz4", "bz2"]))
    if comp == "zstd" and draw(st.booleans()):
        payload = zstandard.ZstdCompressor().compress(inner)
    else:
        payload = inner if comp == "" or draw(st.booleans()) else draw(st.binary(max_size=60))
    usize = len(inner) if draw(st.booleans()) else draw(st.integers(0, 2**64 - 1))
    crc = draw(st.sampled_from([0, zlib.crc32(inner), draw(st.integers(0, 2**32 - 1))]))
    head = struct.pack("<QQQI", 0, 0, usize, crc) + _mcap_str(comp.encode())
    body = head + struct.pack("<Q", len(payload)) + payload
    lie = draw(st.one_of(st.none(), st.integers(0, len(body) + 10)))
    return _record(6, body, lie)


framed = st.lists(
    st.one_of(
        st.tuples(
            st.integers(0, 0x11) | st.integers(0, 255),
            st.binary(max_size=48),
            st.none() | st.integers(0, 2**64 - 1),
        ).map(lambda r: _record(*r)),
        chunk_records(),
    ),
    max_size=8,
).map(lambda rs: MAGIC + b"".join(rs))

random_files = st.one_of(
    st.binary(max_size=200),
    st.binary(max_size=200).map(lambda b: MAGIC + b),
    framed,
    framed.map(lambda b: b + MAGIC),
)


@settings(PROPERTY, max_examples=300)
@given(random_files)
def test_random_files_raise_only_documented_errors(workdir, data):
    path = _file(workdir, data)
    _read_everything(path)
    result = replay([path], toy_map(), CFG_REPLAY)
    assert "OK" not in result.state_sequence()
    path.unlink()


@settings(PROPERTY, max_examples=150)
@given(
    st.lists(
        st.tuples(st.sampled_from([PROBES, SPEED]), st.binary(max_size=80), st.booleans()),
        min_size=1,
        max_size=10,
    )
)
def test_random_cdr_payloads_in_a_valid_bag(workdir, messages):
    """Well-formed bags with the project's schemas whose messages are random bytes (behind
    a valid CDR header, or not): undecodable messages are counted and skipped."""
    path = workdir / f"cdr{next(_counter)}.mcap"
    with BagWriter(path, chunk_size=256) as w:
        w.add_topic(PROBES, PROBE_TYPE)
        w.add_topic(SPEED, SPEED_TYPE)
        for k, (topic, payload, header) in enumerate(messages):
            data = (b"\x00\x01\x00\x00" + payload) if header else b"\x00\x01" + payload + b"xx"
            w.write_raw(topic, PROBE_TYPE if topic == PROBES else SPEED_TYPE, data, k + 1)
    n, _ = _read_everything(path)
    reader = BagReader(path, on_damage="report")
    decoded = list(reader.messages())
    assert len(decoded) == n
    assert n + sum(reader.undecodable.values()) == len(messages)
    assert len(reader.damages) == sum(reader.undecodable.values())
    result = replay([path], toy_map(), CFG_REPLAY)
    assert "OK" not in result.state_sequence()
    for topic, c in result.message_counts.items():
        assert c["analysed"] == reader.counts.get(topic, 0) <= c["present"]
    path.unlink()


# -- 2. mutated recorded bags -------------------------------------------------------------------
RECORDED = ["steady-stable", "sensor-fault"]


@functools.cache
def _original(name: str) -> tuple[bytes, frozenset, int, tuple[int, ...]]:
    path = REPO / "bags" / f"{name}.mcap"
    data = path.read_bytes()
    msgs = frozenset((r.topic, r.log_time_ns, r.data) for r in read_raw_messages(path))
    total = sum(1 for _ in read_raw_messages(path))
    starts, pos = [], 8
    while pos + 9 <= len(data):
        starts.append(pos)
        _op, ln = struct.unpack_from("<BQ", data, pos)
        pos += 9 + ln
    return data, msgs, total, tuple(starts)


@st.composite
def mutated(draw) -> tuple[str, bytes]:
    name = draw(st.sampled_from(RECORDED))
    data, _msgs, _total, starts = _original(name)
    b = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        if draw(st.booleans()):  # near a record boundary: heads, lengths, CRCs
            at = starts[draw(st.integers(0, len(starts) - 1))] + draw(st.integers(-12, 60))
        else:
            at = draw(st.integers(0, 2**40))
        at = min(max(at, 0), max(len(b) - 1, 0))
        kind = draw(st.sampled_from(["flip", "overwrite", "cut", "delete", "insert", "dup"]))
        if kind == "flip":
            b[at] ^= draw(st.integers(1, 255))
        elif kind == "overwrite":
            junk = draw(st.binary(min_size=1, max_size=16))
            b[at : at + len(junk)] = junk
        elif kind == "cut":
            del b[at:]
        elif kind == "delete":
            del b[at : at + draw(st.integers(1, 5000))]
        elif kind == "insert":
            b[at:at] = draw(st.binary(min_size=1, max_size=32))
        else:
            n = draw(st.integers(1, 200_000))
            b[at:at] = b[at : at + n]
        if not b:
            break
    return name, bytes(b)


@settings(PROPERTY, max_examples=60)
@given(mutated())
def test_mutated_recorded_bags_never_leak_damage_into_the_analysis(workdir, case):
    name, data = case
    original, msgs, total, _ = _original(name)
    assume(data != original)
    path = _file(workdir, data)
    _read_everything(path)
    try:
        reader = BagReader(path, on_damage="report")
        delivered = [(r.topic, r.log_time_ns, r.data) for r in reader.raw_messages()]
    except BagFormatError:  # the magic itself was hit
        delivered = []
    # damage never turns into altered messages: everything delivered is an original one
    assert all(m in msgs for m in delivered), "an altered message was delivered"
    result = replay([path], toy_map(), CFG_REPLAY)
    got = sum(c["analysed"] for c in result.message_counts.values())
    present = sum(c["present"] for c in result.message_counts.values())
    assert got <= present
    if got < total:  # messages lost: the report shows it
        assert result.errors or got < present, (got, present, total, result.errors)
    path.unlink()


# -- 3. random message dicts round trip --------------------------------------------------------
any_float = st.floats(allow_nan=True, allow_infinity=True)
text = st.text(max_size=20)
stamp = st.fixed_dictionaries(
    {"sec": st.integers(-(2**31), 2**31 - 1), "nanosec": st.integers(0, 2**32 - 1)}
)
bad_stamp = st.fixed_dictionaries(
    {"sec": st.integers(2**31, 2**40) | st.integers(-(2**40), -(2**31) - 1), "nanosec": st.just(0)}
)
probe_frames = st.fixed_dictionaries(
    {
        "header": st.fixed_dictionaries({"stamp": stamp, "frame_id": text}),
        "probe_id": text,
        "sample_rate_hz": any_float,
        "radius_m": any_float,
        "angle_rad": any_float,
        "samples_m": st.lists(any_float, max_size=50),
    }
)
speeds = st.fixed_dictionaries(
    {
        "header": st.fixed_dictionaries({"stamp": stamp | bad_stamp, "frame_id": text}),
        "saw_id": text,
        "speed_rpm": any_float,
    }
)


def _same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return a == b


@settings(PROPERTY, max_examples=200)
@given(
    st.lists(
        st.one_of(probe_frames.map(lambda m: (PROBES, m)), speeds.map(lambda m: (SPEED, m))),
        min_size=1,
        max_size=6,
    )
)
def test_random_messages_round_trip_or_are_refused(workdir, messages):
    path = workdir / f"rt{next(_counter)}.mcap"
    written = []
    with BagWriter(path) as w, warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # float32 overflow: inf, on purpose
        for k, (topic, m) in enumerate(messages):
            type_name = PROBE_TYPE if topic == PROBES else SPEED_TYPE
            try:
                w.write(topic, type_name, m, k + 1)
            except SerializationError as exc:
                sec = m["header"]["stamp"]["sec"]
                assert not -(2**31) <= sec < 2**31, exc  # the only value refused here
                continue
            written.append((topic, m))
    got = list(read_messages(path))
    assert len(got) == len(written)
    for (topic, m), (t2, _type, _t, msg) in zip(written, got, strict=True):
        assert t2 == topic
        assert msg.header.stamp.sec == m["header"]["stamp"]["sec"]
        assert msg.header.stamp.nanosec == m["header"]["stamp"]["nanosec"]
        assert msg.header.frame_id == m["header"]["frame_id"]
        if topic == PROBES:
            assert msg.probe_id == m["probe_id"]
            for f in ("sample_rate_hz", "radius_m", "angle_rad"):
                assert _same(getattr(msg, f), m[f]), f
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                want = np.asarray(m["samples_m"], dtype=np.float64).astype(np.float32)
            np.testing.assert_array_equal(np.asarray(msg.samples_m), want)
        else:
            assert msg.saw_id == m["saw_id"] and _same(msg.speed_rpm, m["speed_rpm"])
    path.unlink()


# -- 4. adversarial probe data through a bag and the replay ------------------------------------
CFG = MonitorConfig(min_dwell_s=0.0, fault_hold_s=0.0, max_probes=2)
FS, N, TICK_NS, RPM = 400.0, 40, 100_000_000, 1200.0  # 0.1 s frames, far from the toy zone
T0 = 1_700_000_000 * NS
WARM, RECOVER = 25, 45

FRAME_KINDS = [
    "good", "nan", "inf", "saturated", "empty", "rate0", "rate_neg", "rate_nan", "rate_huge",
    "overflow", "duplicate", "old", "bad_stamp", "new_probe", "odd_id",
]  # fmt: skip
SPEED_KINDS = ["good", "nan", "inf", "negative", "huge", "old", "duplicate", "bad_stamp"]

ops = st.lists(
    st.one_of(
        st.tuples(st.just("frame"), st.sampled_from(["p0", "p1"]), st.sampled_from(FRAME_KINDS)),
        st.tuples(st.just("speed"), st.just(""), st.sampled_from(SPEED_KINDS)),
        st.tuples(st.just("odd_text"), text, st.just("odd_id")),
    ),
    min_size=1,
    max_size=20,
)


def _st(ns: int) -> dict:
    sec, nsec = divmod(ns, NS)
    return {"sec": sec, "nanosec": nsec}


@settings(PROPERTY, max_examples=80)
@given(ops)
def test_invalid_probe_data_in_a_bag_never_replays_as_ok(workdir, sequence):
    rng = np.random.default_rng(3)
    path = workdir / f"adv{next(_counter)}.mcap"
    bad_ticks: list[tuple[int, tuple]] = []
    last_frame = {"p0": None, "p1": None}
    last_speed = None

    def frame(w, pid, t, rate=FS, x=None, stamp=None):
        x = 1e-6 * rng.standard_normal(N) if x is None else x
        msg = {
            "header": {"stamp": _st(t) if stamp is None else stamp},
            "probe_id": pid,
            "sample_rate_hz": rate,
            "samples_m": x,
        }
        w.write(PROBES, PROBE_TYPE, msg, t)

    def speed(w, t, rpm=RPM, stamp=None):
        msg = {"header": {"stamp": _st(t) if stamp is None else stamp}, "speed_rpm": rpm}
        w.write(SPEED, SPEED_TYPE, msg, t)

    with BagWriter(path) as w, warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ticks = [None] * WARM + list(sequence) + [None] * RECOVER
        for k, op in enumerate(ticks):
            t = T0 + k * TICK_NS
            kind = op[2] if op is not None else "good"
            target = op[1] if op is not None and op[0] == "frame" else None
            is_speed = op is not None and op[0] == "speed"
            # the speed sample of this tick
            if is_speed and kind != "good":
                prev = last_speed if last_speed is not None else t
                value = {"nan": math.nan, "inf": math.inf, "negative": -5.0, "huge": 1e9}
                if kind in value:
                    speed(w, t, value[kind])
                elif kind == "old":
                    speed(w, t, stamp=_st(prev - 300_000_000))
                elif kind == "duplicate":
                    speed(w, t, stamp=_st(prev))
                else:  # bad_stamp
                    speed(w, t, stamp={"sec": -3, "nanosec": 0})
            else:
                speed(w, t)
                last_speed = t
            # the probe frames of this tick
            for pid in ("p0", "p1"):
                if pid != target or kind == "good":
                    frame(w, pid, t)
                    last_frame[pid] = t
                    continue
                x = 1e-6 * rng.standard_normal(N)
                prev = last_frame[pid] if last_frame[pid] is not None else t
                if kind == "nan":
                    x[3] = math.nan
                elif kind == "inf":
                    x[5] = -math.inf
                elif kind == "saturated":
                    x[7] = CFG.saturation_m * 1.5
                elif kind == "overflow":
                    x[9] = 1e39  # inf once stored as float32
                rates = {"rate0": 0.0, "rate_neg": -FS, "rate_nan": math.nan, "rate_huge": 1e12}
                if kind == "empty":
                    frame(w, pid, t, x=np.zeros(0))
                elif kind in rates:
                    frame(w, pid, t, rate=rates[kind], x=x)
                elif kind == "duplicate":
                    frame(w, pid, t, stamp=_st(prev))
                elif kind == "old":
                    frame(w, pid, t, stamp=_st(prev - 500_000_000))
                elif kind == "bad_stamp":
                    frame(w, pid, t, stamp={"sec": -3, "nanosec": 5})
                elif kind in ("new_probe", "odd_id"):
                    frame(w, pid, t)  # the probe itself stays healthy
                    frame(w, "p9" if kind == "new_probe" else "\x00é\n<b>", t)
                else:
                    frame(w, pid, t, x=x)
                if kind not in ("duplicate", "old", "bad_stamp"):
                    last_frame[pid] = t
            if op is not None and op[0] == "odd_text":
                # any id: beyond max_probes = 2, or p0 / p1 again at the same stamp
                frame(w, op[1], t)
            if op is not None and kind != "good":
                bad_ticks.append((t, op))
    result = replay([path], toy_map(), CFG)
    tl = result.timeline
    stamps = [T0 + round(s * NS) for s in tl.t_s]
    assert result.message_counts[PROBES]["analysed"] == result.message_counts[PROBES]["present"]
    warm_end = T0 + WARM * TICK_NS
    at_warm = next(i for i, s in enumerate(stamps) if s >= warm_end)
    assert tl.state[at_warm] == "OK", tl.state[: at_warm + 1]  # the healthy baseline
    for t, op in bad_ticks:
        i = next(i for i, s in enumerate(stamps) if s > t)
        assert tl.state[i] != "OK", (op, (t - T0) / NS, result.events)
    assert tl.state[-1] == "OK", (sequence, result.events[-3:])  # recovered by itself
    path.unlink()
