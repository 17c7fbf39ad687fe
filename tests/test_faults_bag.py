"""Damaged bags through the replay (the analysis path; tests/test_bag_damage.py covers the
reader itself): cut at many byte offsets, a corrupt chunk, a CRC error, an unknown schema,
missing topics, a damaged chunk compression name.

The replay must analyse every complete message before the damage (after it too, where the
file's framing allows), count them against the messages present, and report the damage
with the file and the byte offset. The number of complete messages before a cut is
counted independently with the ``mcap`` package's own stream reader.

The recorded bag has three 1 MiB chunks; a copy with 48 KiB chunks (the same messages and
metadata) gives cuts inside and between many chunks.
"""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap.writer import Writer

from disk_flutter_ros.bag import (
    PROJECT_METADATA,
    ROSBAG2_METADATA,
    BagWriter,
    read_metadata,
    read_raw_messages,
)
from disk_flutter_ros.monitor import MonitorConfig
from disk_flutter_ros.replay import replay

from rosproc import REPO

BAG = REPO / "bags" / "runup-through-zone.mcap"
PROBES, SPEED = "/saw1/probes", "/saw1/spindle_speed"
#: The counts do not depend on the analysis settings: fewer spectra keep the cuts quick.
CFG = MonitorConfig(spectrum_rate_hz=0.5)


@pytest.fixture(scope="module")
def bag_map():
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.model import DiskModel

    record = read_metadata(BAG)[PROJECT_METADATA]
    return compute_map(DiskModel.from_dict(json.loads(record["disk_model"])))


def copy_bag(src: Path, dst: Path, chunk_size: int, compression: str = "zstd", keep=None) -> None:
    """The messages (raw, in order) and the project metadata of ``src`` in a new bag."""
    meta = {k: v for k, v in read_metadata(src).items() if k != ROSBAG2_METADATA}
    with BagWriter(dst, meta, chunk_size=chunk_size, compression=compression) as w:
        for r in read_raw_messages(src):
            if keep is None or r.topic in keep:
                w.write_raw(r.topic, r.type_name, r.data, r.log_time_ns, r.publish_time_ns)


@pytest.fixture(scope="module")
def rechunked(tmp_path_factory):
    path = tmp_path_factory.mktemp("rechunk") / "runup_48k.mcap"
    copy_bag(BAG, path, 48 * 1024)
    return path


def mcap_counts(data: bytes) -> dict[str, int]:
    """Messages per topic that the mcap package reads from ``data`` before it stops."""
    topics: dict[int, str] = {}
    counts: dict[str, int] = {}
    try:
        for r in StreamReader(io.BytesIO(data), validate_crcs=True).records:
            if isinstance(r, Channel):
                topics[r.id] = r.topic
            elif isinstance(r, Message):
                t = topics[r.channel_id]
                counts[t] = counts.get(t, 0) + 1
    except Exception:  # the end of what it can read: a cut, a bad chunk
        pass
    return counts


def layout(path: Path) -> tuple[list[tuple[int, int]], int]:
    """(start, end) of every chunk record, and the offset where the summary starts."""
    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    assert s is not None
    chunks = sorted(
        (c.chunk_start_offset, c.chunk_start_offset + c.chunk_length) for c in s.chunk_indexes
    )
    data = path.read_bytes()
    # the footer's summary_start: 8 bytes magic before the end, 8 + 8 + 4 footer body
    summary_start = int.from_bytes(data[-8 - 20 : -8 - 12], "little")
    return chunks, summary_start


def cuts_of(path: Path, picks: list[int]) -> list[int]:
    chunks, summary_start = layout(path)
    size = path.stat().st_size
    cuts = {0, 5, 8, 30, 200, summary_start - 1, summary_start, summary_start + 10, size - 1}
    for i in picks:
        start, end = chunks[i]
        cuts |= {start, start + 1, (start + end) // 2, end - 1, end, end + 7}
    cuts |= set(range(0, size, size // 12))
    return sorted(c for c in cuts if 0 <= c < size)


def analysed(result) -> dict[str, int]:
    return {t: c["analysed"] for t, c in result.message_counts.items() if c["analysed"]}


def _byte(err: str) -> int:
    m = re.search(r" at byte (\d+): ", err)
    assert m, err
    return int(m.group(1))


@pytest.mark.parametrize("which", ["recorded", "rechunked"])
def test_replay_of_a_bag_cut_at_many_offsets(which, bag_map, rechunked, tmp_path):
    src = BAG if which == "recorded" else rechunked
    data = src.read_bytes()
    chunks, summary_start = layout(src)
    picks = [0, 1, len(chunks) // 2, len(chunks) - 2, len(chunks) - 1]
    cuts = cuts_of(src, sorted(set(picks)))
    assert len(cuts) >= 20
    full = mcap_counts(data)
    assert full == {SPEED: 1382, PROBES: 554}  # the recorded bag (make bags)
    seen_partial = False
    for cut in cuts:
        path = tmp_path / f"cut_{cut}.mcap"
        path.write_bytes(data[:cut])
        want = mcap_counts(data[:cut])
        result = replay([path], bag_map, CFG)
        assert analysed(result) == want, (cut, result.message_counts, result.errors)
        for topic, c in result.message_counts.items():
            assert c["present"] >= c["analysed"], (cut, topic, c)
        damage = [e for e in result.errors if " at byte " in e]
        # a topic with no message left is named too ("topic /saw1/probes is missing")
        missing = sorted(e.split("topic ")[1].split()[0] for e in result.errors if "missing" in e)
        assert len(damage) + len(missing) == len(result.errors), result.errors
        assert missing == sorted({PROBES, SPEED} - set(want)), (cut, result.errors)
        if cut < summary_start:  # the data section (up to its data-end record) is cut
            assert len(damage) == 1, (cut, result.errors)
            err = damage[0]
            assert str(path) in err and _byte(err) <= cut, (cut, err)
            assert "ends" in err, err
        else:  # only the summary is cut: every message is there, no error
            assert not result.errors and want == full, (cut, result.errors)
        if want and want != full:
            seen_partial = True
            assert result.events and result.duration_s > 0  # what was read is analysed
        path.unlink()
    assert seen_partial


def test_replay_skips_a_corrupt_chunk_and_reads_on(bag_map, rechunked, tmp_path):
    data = rechunked.read_bytes()
    chunks, _ = layout(rechunked)
    k = len(chunks) // 2
    start, end = chunks[k]
    bad = bytearray(data)
    bad[(start + end) // 2] ^= 0xFF
    path = tmp_path / "corrupt.mcap"
    path.write_bytes(bytes(bad))
    lost = {}
    for topic, n in mcap_counts(data[:end]).items():
        lost[topic] = n - mcap_counts(data[:start]).get(topic, 0)
    result = replay([path], bag_map, CFG)
    assert len(result.errors) == 1, result.errors
    err = result.errors[0]
    assert str(path) in err and _byte(err) == start and "chunk" in err, err
    total = mcap_counts(data)
    for topic, n in total.items():
        c = result.message_counts[topic]
        assert c["present"] == n  # the footer's statistics
        assert c["analysed"] == n - lost.get(topic, 0), (topic, c, lost)
    assert sum(lost.values()) > 0


def test_replay_names_a_crc_error(bag_map, tmp_path):
    plain = tmp_path / "plain.mcap"
    copy_bag(BAG, plain, 48 * 1024, compression="none")
    data = plain.read_bytes()
    chunks, _ = layout(plain)
    start, end = chunks[3]
    bad = bytearray(data)
    bad[end - 100] ^= 0x01  # a sample inside a probe frame: only the CRC can tell
    path = tmp_path / "crc.mcap"
    path.write_bytes(bytes(bad))
    result = replay([path], bag_map, CFG)
    assert len(result.errors) == 1, result.errors
    assert "CRC mismatch" in result.errors[0] and str(path) in result.errors[0]
    assert _byte(result.errors[0]) == start
    total = sum(mcap_counts(data).values())
    assert 0 < sum(analysed(result).values()) < total


def test_replay_of_an_unknown_schema_reports_the_topic(bag_map, tmp_path):
    """The probe topic's schema is ros2idl (not readable here): the speed is still analysed,
    the probes are counted as present but not analysed, the error names topic and file,
    and the state is never OK (no probe data)."""
    path = tmp_path / "idl.mcap"
    with open(BAG, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        with open(path, "wb") as out:
            w = Writer(out)
            w.start(profile="ros2")
            ids: dict[int, int] = {}
            for cid, ch in summary.channels.items():
                sch = summary.schemas[ch.schema_id]
                if ch.topic == PROBES:
                    sid = w.register_schema(sch.name, "ros2idl", b"module disk_flutter_msgs {};")
                else:
                    sid = w.register_schema(sch.name, sch.encoding, sch.data)
                ids[cid] = w.register_channel(ch.topic, ch.message_encoding, sid, ch.metadata)
            for _sch, ch, msg in reader.iter_messages():
                w.add_message(ids[ch.id], msg.log_time, msg.data, msg.publish_time)
            w.finish()
    result = replay([path], bag_map, CFG)
    assert result.message_counts[SPEED] == {"present": 1382, "analysed": 1382}
    assert result.message_counts[PROBES] == {"present": 554, "analysed": 0}
    assert any(PROBES in e and str(path) in e and "ros2idl" in e for e in result.errors), (
        result.errors
    )
    assert "OK" not in result.state_sequence()


@pytest.mark.parametrize("missing", [PROBES, SPEED])
def test_replay_of_a_bag_missing_a_topic(missing, bag_map, tmp_path):
    path = tmp_path / "partial.mcap"
    copy_bag(BAG, path, 1024 * 1024, keep={PROBES, SPEED} - {missing})
    result = replay([path], bag_map, CFG)
    assert set(result.state_sequence()) == {"STALE"}  # never OK without that stream
    words = "no probe data" if missing == PROBES else "no speed received"
    assert all(words in e.message for e in result.events), result.events
    present = {t for t, c in result.message_counts.items() if c["present"]}
    assert missing not in present
    assert result.errors == [
        e for e in result.errors if missing in e and str(path) in e and "missing" in e
    ]
    assert len(result.errors) == 1, result.errors


def test_replay_of_a_chunk_with_a_damaged_compression_name(bag_map, rechunked, tmp_path):
    """One byte of a chunk's compression name is damaged ("zstd" -> "zstx"): the chunk is
    damage like any other (the record framing is intact), so the replay lists it, skips it
    and analyses the chunks after it. The messages of that chunk are counted on the intact
    copy with the mcap package's reader."""
    data = rechunked.read_bytes()
    chunks, _ = layout(rechunked)
    k = len(chunks) // 2
    start, end = chunks[k]
    at = start + 9 + 28 + 4  # record head, chunk head (start, end, size, crc), name length
    assert data[at : at + 4] == b"zstd"
    bad = bytearray(data)
    bad[at + 3] = ord("x")
    path = tmp_path / "zstx.mcap"
    path.write_bytes(bytes(bad))
    result = replay([path], bag_map, CFG)
    assert len(result.errors) == 1, result.errors
    err = result.errors[0]
    assert str(path) in err and _byte(err) == start and "'zstx'" in err, err
    assert "unknown chunk compression" in err, err
    before, upto = mcap_counts(data[:start]), mcap_counts(data[:end])
    total = mcap_counts(data)
    lost = {t: n - before.get(t, 0) for t, n in upto.items()}
    after = {t: n - upto.get(t, 0) for t, n in total.items()}
    assert sum(lost.values()) > 0  # the damaged chunk holds messages
    assert set(after) == {PROBES, SPEED} and all(after.values())  # and more come after it
    for topic, n in total.items():
        c = result.message_counts[topic]
        assert c["present"] == n  # the footer's statistics
        # = before + after: the chunks after the damaged one are analysed
        assert c["analysed"] == n - lost.get(topic, 0), (topic, c, lost)
