"""Damaged bags: truncated at many byte offsets, corrupt chunks, bad records, bad schemas.

The expected messages of a cut are computed independently of our reader, with the ``mcap``
package: the messages of every chunk that ends at or before the cut (from the chunk index
of the intact file).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, Footer, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from disk_flutter_ros.bag import (
    PROJECT_METADATA,
    BagFormatError,
    BagNotFoundError,
    BagReader,
    BagWriter,
    CorruptChunkError,
    SerializationError,
    TruncatedBagError,
    UnknownSchemaError,
    UnsupportedCompressionError,
    read_messages,
    read_metadata,
    read_raw_messages,
    summary,
)

NS = 1_000_000_000
T0 = 1_650_000_000 * NS
SPEED = ("/saw2/spindle_speed", "disk_flutter_msgs/msg/SpindleSpeed")
PROBE = ("/saw2/probes", "disk_flutter_msgs/msg/ProbeFrame")


def write_bag(path: Path, compression: str = "zstd", n: int = 150) -> None:
    rng = np.random.default_rng(5)
    with BagWriter(
        path,
        {PROJECT_METADATA: {"disk_model": '{"name": "d"}'}},
        chunk_size=3000,
        compression=compression,
    ) as w:
        for k in range(n):
            t = T0 + k * 20_000_000
            st = {"sec": t // NS, "nanosec": t % NS}
            w.write(*SPEED, {"header": {"stamp": st}, "speed_rpm": float(k)}, t)
            samples = rng.standard_normal(60).astype(np.float32)
            w.write(
                *PROBE, {"header": {"stamp": st}, "probe_id": f"f{k}", "samples_m": samples}, t + 1
            )


class Layout:
    """The intact file as the mcap package sees it: chunks (offset, end, messages) and the
    end of the data section."""

    def __init__(self, path: Path) -> None:
        self.data = path.read_bytes()
        with open(path, "rb") as f:
            reader = make_reader(f)
            s = reader.get_summary()
            self.topics = {cid: ch.topic for cid, ch in s.channels.items()}
        self.chunks = []
        for ci in sorted(s.chunk_indexes, key=lambda c: c.chunk_start_offset):
            start, end = ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length
            chunk = next(
                iter(
                    StreamReader(
                        io.BytesIO(self.data[start:end]), skip_magic=True, emit_chunks=True
                    ).records
                )
            )
            assert isinstance(chunk, Chunk)
            msgs = [
                (self.topics[r.channel_id], r.log_time, bytes(r.data))
                for r in breakup_chunk(chunk)
                if isinstance(r, Message)
            ]
            self.chunks.append((start, end, msgs))
        (footer,) = [
            r for r in StreamReader(io.BytesIO(self.data)).records if isinstance(r, Footer)
        ]
        self.data_end = footer.summary_start  # the data-end record ends here
        self.all = [m for _, _, ms in self.chunks for m in ms]

    def expected(self, cut: int) -> list[tuple[str, int, bytes]]:
        return [m for _s, end, ms in self.chunks if end <= cut for m in ms]


@pytest.fixture(scope="module", params=["zstd", "none"])
def bag(request, tmp_path_factory):
    path = tmp_path_factory.mktemp("damage") / f"intact_{request.param}.mcap"
    write_bag(path, request.param)
    layout = Layout(path)
    assert len(layout.chunks) >= 20
    return path, layout


def cuts_of(layout: Layout) -> list[int]:
    cuts = {0, 3, 8, 12, 40, len(layout.data) - 1, len(layout.data) - 30}
    for start, end, _ in layout.chunks[:3] + layout.chunks[10:11] + layout.chunks[-2:]:
        cuts |= {start, start + 1, start + 20, (start + end) // 2, end - 1, end, end + 5}
    cuts |= {layout.data_end - 13, layout.data_end - 1, layout.data_end, layout.data_end + 40}
    cuts |= set(range(0, len(layout.data), 1777))
    return sorted(c for c in cuts if 0 <= c < len(layout.data))


def read_all(path: Path, on_damage: str = "raise"):
    reader = BagReader(path, on_damage=on_damage)
    got: list[tuple[str, int, bytes]] = []
    error = None
    try:
        for r in reader.raw_messages():
            got.append((r.topic, r.log_time_ns, r.data))
    except TruncatedBagError as exc:
        error = exc
    return got, error, reader


def test_truncated_at_many_offsets(bag, tmp_path):
    _, layout = bag
    cuts = cuts_of(layout)
    assert len(cuts) > 40
    for cut in cuts:
        cut_path = tmp_path / f"cut_{cut}.mcap"
        cut_path.write_bytes(layout.data[:cut])
        want = layout.expected(cut)
        got, error, _ = read_all(cut_path)
        assert got == want, cut
        if cut < layout.data_end:  # the data section is incomplete: a clear error after them
            assert error is not None, cut
            assert str(cut_path) in str(error) and f"byte {error.offset}" in str(error)
            assert error.offset is not None and error.offset <= cut
            assert error.path == str(cut_path)
        else:  # only the summary is cut: every message is there, no error
            assert error is None and got == layout.all, cut
        # report mode: the same messages, the cut listed, nothing raised
        got2, error2, reader = read_all(cut_path, "report")
        assert error2 is None and got2 == want
        assert [type(d) for d in reader.damages] == (
            [TruncatedBagError] if cut < layout.data_end else []
        )
        # the summary of a cut file counts what can be read
        s = summary(cut_path)
        assert not s.complete
        assert s.message_count == len(want), cut
        cut_path.unlink()


def test_decoded_messages_before_the_cut(bag, tmp_path):
    _, layout = bag
    start, end, _ = layout.chunks[7]
    cut_path = tmp_path / "cut.mcap"
    cut_path.write_bytes(layout.data[: (start + end) // 2])
    got = []
    with pytest.raises(TruncatedBagError, match="ends inside a chunk record") as info:
        for _topic, _, _, m in read_messages(cut_path, topics=[PROBE[0]]):
            got.append(m.probe_id)
    assert info.value.offset == start  # the chunk that is cut
    n = sum(1 for t, _, _ in layout.expected(start) if t == PROBE[0])
    assert got == [f"f{k}" for k in range(n)] and n > 10
    # a time window: only the messages in it, then the same error
    lo = T0 + 20 * 20_000_000
    got = []
    with pytest.raises(TruncatedBagError):
        for _, _, t, _m in read_messages(cut_path, start_ns=lo):
            got.append(t)
    assert got == [t for _, t, _ in layout.expected(start) if t >= lo]


def test_metadata_of_a_truncated_bag(bag, tmp_path):
    path, layout = bag
    cut_path = tmp_path / "cut.mcap"
    cut_path.write_bytes(layout.data[: layout.chunks[3][1] + 3])
    with pytest.raises(TruncatedBagError):
        read_metadata(cut_path)
    meta = read_metadata(cut_path, on_damage="report")
    assert meta == {PROJECT_METADATA: {"disk_model": '{"name": "d"}'}}  # no rosbag2 record yet
    assert read_metadata(path)["rosbag2"]["serialized_metadata"].startswith("version: 9")


def flip(data: bytes, at: int) -> bytes:
    b = bytearray(data)
    b[at] ^= 0xFF
    return bytes(b)


@pytest.mark.parametrize("validate_crc", [True, False])
def test_corrupt_chunk(bag, tmp_path, validate_crc):
    _, layout = bag
    k = 5
    start, end, msgs = layout.chunks[k]
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(flip(layout.data, end - 30))  # inside the chunk's records
    compressed = b"zstd" in layout.data[start : start + 60]
    reader = BagReader(bad, validate_crc=validate_crc)
    got = []
    if not compressed and not validate_crc:
        # an uncompressed chunk without the CRC check: the flipped byte goes unnoticed
        got = [(r.topic, r.log_time_ns) for r in reader.raw_messages()]
        assert got == [(t, lt) for t, lt, _ in layout.all]
        return
    with pytest.raises(CorruptChunkError) as info:
        for r in reader.raw_messages():
            got.append((r.topic, r.log_time_ns, r.data))
    assert info.value.offset == start and str(bad) in str(info.value)
    if not compressed:
        assert "CRC mismatch" in str(info.value)
    assert got == [m for _, _, ms in layout.chunks[:k] for m in ms]
    # report mode: skip that chunk, read on
    rep = BagReader(bad, on_damage="report", validate_crc=validate_crc)
    got = [(r.topic, r.log_time_ns, r.data) for r in rep.raw_messages()]
    assert got == [m for i, (_, _, ms) in enumerate(layout.chunks) if i != k for m in ms]
    assert len(rep.damages) == 1 and isinstance(rep.damages[0], CorruptChunkError)
    # the footer is intact: the fast summary trusts the statistics, a scan finds the damage
    assert summary(bad).complete
    s = summary(bad, scan=True)
    assert not s.complete and len(s.damages) == 1
    assert s.message_count == len(layout.all) - len(msgs)


def test_corrupt_record_inside_a_chunk(tmp_path):
    path = tmp_path / "plain.mcap"
    write_bag(path, "none", n=40)
    layout = Layout(path)
    start = layout.chunks[2][0]
    # first record inside the chunk: chunk header is 9 + 8*3 + 4 + 4 + len("") + 8 bytes
    at = start + 9 + 8 * 3 + 4 + 4 + 8
    b = bytearray(layout.data)
    b[at + 1 : at + 9] = (2**40).to_bytes(8, "little")  # its length
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(b))
    with pytest.raises(CorruptChunkError, match="CRC"):
        list(read_raw_messages(bad))
    reader = BagReader(bad, validate_crc=False)
    with pytest.raises(CorruptChunkError, match="overruns the chunk") as info:
        list(reader.raw_messages())
    assert info.value.offset == start


def test_unknown_chunk_compression(tmp_path):
    """A chunk's compression name damaged ("zstd" -> "zstx"): raise mode stops there with
    an UnsupportedCompressionError naming the file, the chunk's offset and the name; report
    mode lists it, skips that chunk and reads on (the record framing is intact)."""
    path = tmp_path / "intact.mcap"
    write_bag(path, "zstd", n=40)
    layout = Layout(path)
    k = 2
    start, _end, msgs = layout.chunks[k]
    at = start + 9 + 8 * 3 + 4 + 4  # record head, chunk head, the name's length
    assert layout.data[at : at + 4] == b"zstd" and msgs
    b = bytearray(layout.data)
    b[at + 3] = ord("x")
    bad = tmp_path / "zstx.mcap"
    bad.write_bytes(bytes(b))
    got = []
    with pytest.raises(UnsupportedCompressionError) as info:
        for r in read_raw_messages(bad):
            got.append((r.topic, r.log_time_ns, r.data))
    assert info.value.offset == start and str(bad) in str(info.value)
    assert "'zstx'" in str(info.value)
    assert got == [m for _, _, ms in layout.chunks[:k] for m in ms]
    rep = BagReader(bad, on_damage="report")
    got = [(r.topic, r.log_time_ns, r.data) for r in rep.raw_messages()]
    assert got == [m for i, (_, _, ms) in enumerate(layout.chunks) if i != k for m in ms]
    assert [type(d) for d in rep.damages] == [UnsupportedCompressionError]
    assert rep.damages[0].offset == start and "'zstx'" in str(rep.damages[0])
    s = summary(bad, scan=True)
    assert not s.complete and len(s.damages) == 1
    assert s.message_count == len(layout.all) - len(msgs)


def test_not_a_bag(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an mcap file at all" * 10)
    for mode in ("raise", "report"):
        with pytest.raises(BagFormatError, match="not an MCAP file") as info:
            list(BagReader(junk, on_damage=mode).messages())
        assert info.value.offset == 0 and str(junk) in str(info.value)
    with pytest.raises(BagNotFoundError) as nf:
        list(read_messages(tmp_path / "missing.mcap"))
    assert isinstance(nf.value, FileNotFoundError) and "missing.mcap" in str(nf.value)
    (tmp_path / "empty_dir").mkdir()
    with pytest.raises(BagNotFoundError, match=r"no \.mcap"):
        summary(tmp_path / "empty_dir")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(TruncatedBagError, match="0 bytes"):
        list(read_messages(empty))


def test_undecodable_message_is_reported_with_its_place(tmp_path):
    path = tmp_path / "u.mcap"
    with BagWriter(path) as w:
        w.write(*SPEED, {"speed_rpm": 1.0}, 10)
        w.write_raw(*PROBE, b"\x00\x01\x00\x00\xff\xff\xff\xff", 20)  # a bogus string length
        w.write(*SPEED, {"speed_rpm": 2.0}, 30)
    got = []
    with pytest.raises(SerializationError) as info:
        for _, _, _, m in read_messages(path):
            got.append(m.speed_rpm)
    assert got == [1.0]
    assert PROBE[0] in str(info.value) and str(path) in str(info.value)
    assert info.value.offset is not None
    rep = BagReader(path, on_damage="report")
    assert [m.speed_rpm for _, _, _, m in rep.messages()] == [1.0, 2.0]
    assert rep.undecodable == {PROBE[0]: 1} and rep.counts == {SPEED[0]: 2}
    assert len(rep.damages) == 1


def test_unknown_schema_encoding(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "idl.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        sid = w.register_schema("pkg/msg/Thing", "ros2idl", b"module pkg { };")
        cid = w.register_channel("/thing", "cdr", sid)
        w.add_message(cid, 5, b"\x00\x01\x00\x00\x01\x00\x00\x00", 5)
        sid2 = w.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data\n")
        cid2 = w.register_channel("/f", "cdr", sid2)
        w.add_message(cid2, 6, b"\x00\x01\x00\x00" + np.float64(2.5).tobytes(), 6)
        w.finish()
    with pytest.raises(UnknownSchemaError, match="ros2idl") as info:
        list(read_messages(path))
    assert "/thing" in str(info.value) and str(path) in str(info.value)
    rep = BagReader(path, on_damage="report")
    assert [(t, m.data) for t, _, _, m in rep.messages()] == [("/f", 2.5)]
    assert rep.undecodable == {"/thing": 1}
    # raw access does not need the schema
    assert [r.topic for r in read_raw_messages(path)] == ["/thing", "/f"]
    assert summary(path).counts == {"/thing": 1, "/f": 1}


def test_summary_then_messages_reports_each_damage_once(bag, tmp_path):
    _, layout = bag
    cut = layout.chunks[4][1] + 2
    cut_path = tmp_path / "cut.mcap"
    cut_path.write_bytes(layout.data[:cut])
    reader = BagReader(cut_path, on_damage="report")
    s = reader.summary()
    assert len(s.damages) == 1 and reader.damages == []
    n = sum(1 for _ in reader.messages())
    assert len(reader.damages) == 1
    assert n == s.message_count == len(layout.expected(cut))
