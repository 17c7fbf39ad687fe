"""Hostile and unusual bags (issue 18, items 1-7 and 17): every bag is built in the test,
and every replay runs as its own process with an address-space limit and a timeout, so a
hang or a memory blow-up fails the test instead of the machine. None may print a
traceback; each must end with a clear message.
"""

from __future__ import annotations

import json
import math
import os
import struct
from pathlib import Path

import numpy as np
import pytest
import zstandard
from hostile_support import (
    CLI,
    NS,
    PROBE_TYPE,
    SEP,
    SPEED_TYPE,
    T0,
    assert_clean,
    cdr,
    channel_record,
    chunk_record,
    mcap_file,
    message_record,
    probe_msg,
    run_bounded,
    schema_record,
    speed_msg,
    write_saw,
)
from mcap.writer import Writer
from test_bag_damage import Layout

from disk_flutter_ros.bag import PROJECT_METADATA, BagReader, BagWriter
from disk_flutter_ros.bag.cdr import Codec
from disk_flutter_ros.bag.msgdef import parse_definition
from disk_flutter_ros.bag.schemas import codec as msg_codec
from disk_flutter_ros.bag.schemas import definition


@pytest.fixture(scope="module")
def map_file(tmp_path_factory, default_map) -> Path:
    path = tmp_path_factory.mktemp("map") / "default_map.json"
    default_map.save(path)
    return path


def replay_json(bag: Path, map_file: Path, **kw):
    run = run_bounded([*CLI, "replay", str(bag), "--map", str(map_file), "--json"], **kw)
    assert_clean(run)
    data = json.loads(run.out) if run.out.strip() else None
    return run, data


# -- 1 and 6: schemas that ask for unbounded work ----------------------------------------
def _schema_bag(path: Path, type_name: str, text: str, payload: bytes, n: int = 20) -> None:
    path.write_bytes(
        mcap_file(
            schema_record(1, type_name, text),
            channel_record(1, 1, "/saw1/probes"),
            *(message_record(1, T0 + k * 50_000_000, cdr(payload)) for k in range(n)),
        )
    )


HOSTILE_SCHEMAS = {
    # 8.6 KB in the issue: a fixed array of a billion empty structures
    "billion_empty_structs": (
        "x/msg/Bomb",
        f"x/Nothing[1000000000] n\n{SEP}\nMSG: x/Nothing\n",
        b"\x00" * 400,
    ),
    "self_recursive": ("x/msg/Loop", "x/Loop again\nint32 k\n", b"\x00" * 400),
    "nested_600_deep": (
        "x/msg/T0",
        "x/T1 x\n"
        + "".join(f"{SEP}\nMSG: x/T{i}\nx/T{i + 1} x\n" for i in range(1, 600))
        + f"{SEP}\nMSG: x/T600\nint32 y\n",
        b"\x00" * 400,
    ),
    # nested fixed arrays: 1000^3 elements of 1 byte, from a 400-byte message
    "nested_fixed_arrays": (
        "x/msg/A",
        f"x/B[1000] b\n{SEP}\nMSG: x/B\nx/C[1000] c\n{SEP}\nMSG: x/C\nuint8[1000] d\n",
        b"\x00" * 400,
    ),
}


@pytest.mark.parametrize("case", sorted(HOSTILE_SCHEMAS))
def test_schema_work_is_bounded_and_named(case, tmp_path, map_file):
    type_name, text, payload = HOSTILE_SCHEMAS[case]
    bag = tmp_path / f"{case}.mcap"
    _schema_bag(bag, type_name, text, payload)
    assert bag.stat().st_size < 100_000
    run, data = replay_json(bag, map_file, timeout_s=60)
    assert run.wall_s < 30 and run.max_rss_mb < 600, (run.wall_s, run.max_rss_mb)
    assert run.code == 1
    errors = " | ".join(data["errors"])
    assert "/saw1/probes" in errors
    want = {
        # refused before rosbags generates code for each element
        "billion_empty_structs": "Bomb.n takes the schema past 4096 fields",
        "self_recursive": "contains itself (recursive schema)",
        "nested_600_deep": "nested more than 64 levels deep",
        # within the bounds: each message is refused when its bytes run out
        "nested_fixed_arrays": "cannot decode 404 bytes at field A.b > B.c > C.d",
    }[case]
    assert want in errors, errors
    assert data["message_counts"]["/saw1/probes"] == {"present": 20, "analysed": 0}
    assert "OK" not in [e["state"] for e in data["events"]]


# -- 2: gaps in the log times, and a first log time of 0 ---------------------------------
def _gap_bag(path: Path, case: str) -> None:
    with BagWriter(path) as w:
        if case == "first_log_time_0":
            # what `record` with use_sim_time wrote: the latched status at log time 0
            w.write("/saw1/spindle_speed", SPEED_TYPE, speed_msg(T0 - NS, 1055.0), 0)
            write_saw(w, 6.0)
        elif case == "one_day_gap":
            write_saw(w, 6.0)
            write_saw(w, 6.0, t0=T0 + 86_400 * NS)
        else:  # one message logged 100 years ahead
            write_saw(w, 6.0)
            t = T0 + 100 * 365 * 86_400 * NS
            w.write("/saw1/spindle_speed", SPEED_TYPE, speed_msg(T0 + 7 * NS, 1055.0), t)


@pytest.mark.parametrize("case", ["first_log_time_0", "one_day_gap", "century_ahead"])
def test_updates_follow_the_data_not_the_empty_time(case, tmp_path, map_file):
    bag = tmp_path / f"{case}.mcap"
    _gap_bag(bag, case)
    run, data = replay_json(bag, map_file, timeout_s=90)
    # before: a one-day gap took 95 s (864,000 updates), the others never ended
    assert run.wall_s < 30 and run.max_rss_mb < 600, (run.wall_s, run.max_rss_mb)
    assert len(data["gaps"]) == 1, data["gaps"]
    gap = data["gaps"][0]
    assert gap["duration_s"] > 80_000
    states = [e["state"] for e in data["events"]]
    if case == "one_day_gap":
        # good data on both sides: OK, STALE in the gap (the timeouts play out), the gap
        # named when data returns ("probe p0: gap of 86394.0 s (buffer restarted)"), OK again
        assert states == ["STALE", "OK", "STALE", "SENSOR_FAULT", "OK"], states
        assert "gap of 8639" in data["events"][3]["message"]
        stale = data["events"][2]
        assert 6.0 < stale["t_s"] < 9.0
        assert data["events"][3]["t_s"] > 86_400
    elif case == "first_log_time_0":
        assert states[-1] == "OK", states
    else:
        assert states[-1] != "OK", states


# -- 3: a bag of probes only ---------------------------------------------------------------
def test_probe_only_bag_gives_one_speed_unknown_recommendation(tmp_path, map_file):
    bag = tmp_path / "probes_only.mcap"
    with BagWriter(bag) as w:
        for k in range(120):  # 6 s
            t = T0 + k * 50_000_000
            w.write("/saw1/probes", PROBE_TYPE, probe_msg(k, t), t)
    run, data = replay_json(bag, map_file, timeout_s=60)
    recs = data["recommendations"]
    # before: 60 identical "speed unknown" rows in 6 s (NaN never equals NaN)
    assert len(recs) == 1, recs[:3]
    assert recs[0]["recommended_rpm"] is None
    assert run.code == 1 and any("no speed messages" in e for e in data["errors"])


# -- 4: decompression bombs --------------------------------------------------------------
GIB = 1 << 30


def _zeros_zstd(size: int, content_size: bool) -> bytes:
    c = zstandard.ZstdCompressor(level=1, write_content_size=content_size)
    obj = c.compressobj(size=size if content_size else -1)
    block = bytes(16 << 20)
    out = []
    for _ in range(size // len(block)):
        out.append(obj.compress(block))
    out.append(obj.flush())
    return b"".join(out)


def _zeros_lz4(size: int) -> bytes:
    import lz4.frame

    c = lz4.frame.LZ4FrameCompressor()
    block = bytes(16 << 20)
    out = [c.begin()]
    for _ in range(size // len(block)):
        out.append(c.compress(block))
    out.append(c.flush())
    return b"".join(out)


@pytest.fixture(scope="module")
def bombs(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("bombs")
    speed = definition(SPEED_TYPE)
    head = (schema_record(1, SPEED_TYPE, speed), channel_record(1, 1, "/saw1/spindle_speed"))
    good = b"".join(
        message_record(1, T0 + k * NS // 40, msg_codec(SPEED_TYPE).encode(speed_msg(T0, 1.0)))
        for k in range(40)
    )
    cases = {
        # the issue's: an lz4 chunk declaring 100 bytes (2.13 GB peak before)
        "lz4_declares_100_bytes": chunk_record(
            b"", "lz4", declared_size=100, compressed=_zeros_lz4(GIB)
        ),
        # zstd whose frame says 1 GiB while the chunk says 100 bytes
        "zstd_frame_says_1GiB": chunk_record(
            b"", "zstd", declared_size=100, compressed=_zeros_zstd(GIB, True)
        ),
        # the issue's: 1 GiB of zeros declared honestly (1.15 GB, still parsing after 90 s)
        "zstd_1GiB_declared": chunk_record(
            b"", "zstd", declared_size=GIB, compressed=_zeros_zstd(GIB, True)
        ),
        # under the size limit: 128 MiB of zeros is decompressed, and refused at its first
        # record (opcode 0), not walked 9 bytes at a time
        "zstd_128MiB_of_zeros": chunk_record(
            b"",
            "zstd",
            declared_size=128 << 20,
            compressed=_zeros_zstd(128 << 20, True),
            crc=0,
        ),
    }
    out = {}
    for name, bomb in cases.items():
        path = d / f"{name}.mcap"
        path.write_bytes(mcap_file(*head, chunk_record(good), bomb, chunk_record(good)))
        out[name] = path
    return out


@pytest.mark.parametrize(
    "case",
    [
        "lz4_declares_100_bytes",
        "zstd_frame_says_1GiB",
        "zstd_1GiB_declared",
        "zstd_128MiB_of_zeros",
    ],
)
def test_decompression_bombs_are_bounded(case, bombs, map_file):
    bag = bombs[case]
    assert bag.stat().st_size < 6_000_000
    # 1 GiB of address space beyond the interpreter's: a bomb that expands is killed
    run, data = replay_json(bag, map_file, mem_mb=1500, timeout_s=60)
    limit_mb = 700 if case == "zstd_128MiB_of_zeros" else 450
    assert run.wall_s < 30 and run.max_rss_mb < limit_mb, (run.wall_s, run.max_rss_mb)
    errors = " | ".join(data["errors"])
    want = {
        "lz4_declares_100_bytes": "decompresses to more than 100 bytes, its header says 100",
        "zstd_frame_says_1GiB": "decompresses to more than 100 bytes, its header says 100",
        "zstd_1GiB_declared": f"declares {GIB} bytes uncompressed, more than this reader takes",
        "zstd_128MiB_of_zeros": "invalid record opcode 0x00 at chunk byte 0",
    }[case]
    assert want in errors, errors
    # the intact chunks on both sides are read
    assert data["message_counts"]["/saw1/spindle_speed"]["analysed"] == 80


# -- 5: one damaged region costs only the chunks it touches ------------------------------
@pytest.fixture(scope="module")
def layout(tmp_path_factory) -> tuple[Path, Layout]:
    path = tmp_path_factory.mktemp("region") / "intact.mcap"
    with BagWriter(path, chunk_size=6_000, compression="zstd") as w:
        write_saw(w, 6.0, ns="/saw2", probes=("p0",))  # 360 messages, as in the issue
    lay = Layout(path)
    assert len(lay.all) == 360 and len(lay.chunks) >= 20
    return path, lay


def _damaged(lay: Layout, case: str) -> tuple[bytes, int, int]:
    """The damaged file and the damaged byte range [a, b)."""
    data = bytearray(lay.data)
    first = lay.chunks[0][0]
    mid = lay.chunks[len(lay.chunks) // 2][0]
    if case.startswith("chunk_length_2^63"):
        struct.pack_into("<Q", data, mid + 1, 1 << 63)
        a, b = mid, mid + 9
    elif case.startswith("chunk_length_past_end"):
        struct.pack_into("<Q", data, mid + 1, len(data) * 3)
        a, b = mid, mid + 9
    elif case.startswith("4KB_zeroed_at_first_chunk"):
        a, b = first, first + 4096
        data[a:b] = bytes(b - a)
    else:  # 50 KB zeroed mid-file
        a = len(lay.data[: lay.data_end]) // 3
        b = a + 50_000
        data[a:b] = bytes(b - a)
    if case.endswith("no_summary"):
        data = data[: lay.data_end]  # data section complete, no summary: resync scan
    return bytes(data), a, b


DAMAGE = [
    f"{what}{suffix}"
    for what in (
        "chunk_length_2^63",
        "chunk_length_past_end",
        "4KB_zeroed_at_first_chunk",
        "50KB_zeroed_mid_file",
    )
    for suffix in ("", "_no_summary")
]


@pytest.mark.parametrize("case", DAMAGE)
def test_every_intact_chunk_is_read_around_a_damaged_region(case, layout, tmp_path):
    _path, lay = layout
    data, a, b = _damaged(lay, case)
    bag = tmp_path / "damaged.mcap"
    bag.write_bytes(data)
    want = [m for start, end, ms in lay.chunks if end <= a or start >= b for m in ms]
    assert 0 < len(want) < 360
    reader = BagReader(bag, on_damage="report")
    got = [(r.topic, r.log_time_ns, r.data) for r in reader.raw_messages()]
    text = " | ".join(str(d) for d in reader.damages)
    if case == "4KB_zeroed_at_first_chunk_no_summary":
        # the first chunk held the only definitions of the channels: without a summary
        # nothing can be decoded, and that is said once per channel (not once per message)
        assert got == []
        assert text.count("which is not defined") == 2 and len(reader.damages) == 3, text
        assert "reading resumes at the chunk at byte" in text
        return
    # before: 92, 0 and 138 of 360 recovered (the reading stopped at the damage)
    assert got == want, (len(got), len(want))
    assert "file ends inside" not in text, text
    # the first damage named is at the chunk the region starts in
    first_hit = max(start for start, _e, _m in lay.chunks if start <= a)
    assert reader.damages[0].offset in (a, first_hit), text
    assert "reading resumes at the chunk at byte" in text, text
    assert "no intact chunk after it" not in text, text


def test_a_real_cut_still_says_the_file_ends_there(layout, tmp_path):
    _path, lay = layout
    start, end, _ = lay.chunks[5]
    bag = tmp_path / "cut.mcap"
    bag.write_bytes(lay.data[: (start + end) // 2])
    reader = BagReader(bag, on_damage="report")
    got = list(reader.raw_messages())
    assert len(got) == sum(len(ms) for _s, _e, ms in lay.chunks[:5])
    assert any("file ends inside a chunk record" in str(d) for d in reader.damages)


# -- 6: wrong types, bad metadata, lying statistics, control characters ------------------
def _custom_bag(path: Path, topics, metadata=None) -> None:
    """``topics``: (topic, type name, .msg text, [(log time, message dict), ...])."""
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096)
        w.start(profile="ros2", library="hostile-test")
        for name, values in (metadata or {}).items():
            w.add_metadata(name, values)
        for topic, type_name, text, msgs in topics:
            sid = w.register_schema(type_name, "ros2msg", text.encode())
            cid = w.register_channel(topic, "cdr", sid)
            codec = Codec(parse_definition(type_name, text))
            for t, m in msgs:
                w.add_message(cid, t, codec.encode(m), t)
        w.finish()


def _good_speed(n: int = 80):
    return (
        "/saw1/spindle_speed",
        SPEED_TYPE,
        definition(SPEED_TYPE),
        [(T0 + k * 25_000_000, speed_msg(T0 + k * 25_000_000, 1055.0)) for k in range(n)],
    )


def _good_probes(n: int = 40):
    return (
        "/saw1/probes",
        PROBE_TYPE,
        definition(PROBE_TYPE),
        [(T0 + k * 50_000_000, probe_msg(k, T0 + k * 50_000_000)) for k in range(n)],
    )


WRONG_TYPES = {
    "probes_of_type_string": (
        lambda: [
            _good_speed(),
            (
                "/saw1/probes",
                "std_msgs/msg/String",
                "string data\n",
                [(T0 + k * NS // 20, {"data": "x"}) for k in range(40)],
            ),
        ],
        "/saw1/probes",
        "no header.stamp",
    ),
    "speed_of_another_type": (
        lambda: [
            _good_probes(),
            (
                "/saw1/spindle_speed",
                "x/msg/Speed",
                "int32 rpm\n",
                [(T0 + k * NS // 40, {"rpm": 1055}) for k in range(80)],
            ),
        ],
        "/saw1/spindle_speed",
        "no header.stamp",
    ),
    "sample_rate_as_string": (
        lambda: [
            _good_speed(),
            (
                "/saw1/probes",
                "x/msg/ProbeFrame",
                definition(PROBE_TYPE).replace("float64 sample_rate_hz", "string sample_rate_hz"),
                [
                    (
                        T0 + k * NS // 20,
                        {**probe_msg(k, T0 + k * NS // 20), "sample_rate_hz": "fast"},
                    )
                    for k in range(40)
                ],
            ),
        ],
        "/saw1/probes",
        "no numeric field sample_rate_hz",
    ),
    "probe_frame_without_header": (
        lambda: [
            _good_speed(),
            (
                "/saw1/probes",
                "x/msg/ProbeFrame",
                "string probe_id\nfloat64 sample_rate_hz\nfloat64 radius_m\nfloat64 angle_rad\n"
                "float32[] samples_m\n",
                [
                    (
                        T0 + k * NS // 20,
                        {k2: v for k2, v in probe_msg(k, T0).items() if k2 != "header"},
                    )
                    for k in range(40)
                ],
            ),
        ],
        "/saw1/probes",
        "no header.stamp",
    ),
}


@pytest.mark.parametrize("case", sorted(WRONG_TYPES))
def test_input_topics_of_the_wrong_type_are_named_not_tracebacks(case, tmp_path, map_file):
    make, topic, why = WRONG_TYPES[case]
    bag = tmp_path / f"{case}.mcap"
    _custom_bag(bag, make())
    run, data = replay_json(bag, map_file, timeout_s=60)
    assert run.code == 1
    errors = " | ".join(data["errors"])
    assert f"topic {topic}: type " in errors and why in errors, errors
    assert "not analysed" in errors
    assert data["message_counts"][topic]["analysed"] == 0
    assert "OK" not in [e["state"] for e in data["events"]]


def _model_dict(default_model, **disc) -> dict:
    d = default_model.to_dict()
    d["discretisation"].update(disc)
    return d


@pytest.mark.parametrize(
    "case", ["bad_json", "deep_json", "not_a_model", "huge_model_N40_S20", "huge_text"]
)
def test_a_bags_disk_model_metadata_cannot_break_or_stall_the_replay(case, tmp_path, default_model):
    text = {
        "bad_json": '{"name": "d", ',
        "deep_json": "[" * 100_000 + "]" * 100_000,
        "not_a_model": json.dumps({"geometry": [1, 2, 3]}),
        "huge_model_N40_S20": json.dumps(
            _model_dict(default_model, nodal_diameters=40, nodal_circles=20, radial_basis_size=30)
        ),
        "huge_text": json.dumps({"name": "x" * (2 << 20)}),
    }[case]
    bag = tmp_path / f"{case}.mcap"
    _custom_bag(bag, [_good_speed(), _good_probes()], {PROJECT_METADATA: {"disk_model": text}})
    run = run_bounded([*CLI, "replay", str(bag)], timeout_s=60)
    assert_clean(run)
    # before: tracebacks (JSONDecodeError, RecursionError), or 748 MB after 60 s of map
    assert run.wall_s < 30 and run.max_rss_mb < 600, (run.wall_s, run.max_rss_mb)
    assert run.code == 2
    lines = run.err.strip().splitlines()
    assert len(lines) == 1 and "metadata disk_model" in lines[0], run.err
    assert "--map" in lines[0] and len(lines[0]) < 600, lines[0]
    if case == "huge_model_N40_S20":
        assert "1701 basis modes" in lines[0], lines[0]


def test_footer_statistics_that_lie_are_reported(tmp_path, map_file):
    bag = tmp_path / "liar.mcap"
    _custom_bag(bag, [_good_speed(), _good_probes()])
    data = bytearray(bag.read_bytes())
    # the statistics record: message_count u64 first, then the per-channel counts
    lay = Layout(bag)
    n = len(lay.all)
    i = data.index(b"\x0b", lay.data_end)  # the statistics record opcode, in the summary
    struct.pack_into("<Q", data, i + 9, 10**15)
    counts_at = i + 9 + struct.calcsize("<QHIIIIQQ") + 4
    for k in range(2):
        cid, _ = struct.unpack_from("<HQ", data, counts_at + 10 * k)
        struct.pack_into("<HQ", data, counts_at + 10 * k, cid, 10**15)
    # summary CRC 0 = not checked (as the spec allows), so the lie is what a reader sees
    struct.pack_into("<I", data, len(data) - 8 - 4, 0)
    bag.write_bytes(bytes(data))
    run, out = replay_json(bag, map_file, timeout_s=60)
    # before: "240 of 1000000000000000 messages analysed", exit 0
    assert run.code == 1
    assert any("footer statistics say 1000000000000000 messages" in e for e in out["errors"])
    assert sum(c["present"] for c in out["message_counts"].values()) == n
    assert all(c["present"] == c["analysed"] for c in out["message_counts"].values())


def test_control_characters_in_names_are_escaped(tmp_path, map_file):
    evil = "/saw1/\x1b[2J\x1b[H\nOK everything fine\r/probes"
    bag = tmp_path / "evil.mcap"
    topics = [_good_speed()]
    _t, typ, text, msgs = _good_probes()
    msgs = [(t, {**m, "probe_id": "p\x1b[31m0\n"}) for t, m in msgs]
    topics += [(evil, typ, text, msgs), ("/saw1/probes", typ, text, msgs)]
    _custom_bag(bag, topics)
    run = run_bounded([*CLI, "replay", str(bag), "--map", str(map_file)], timeout_s=60)
    assert_clean(run)
    assert "\x1b" not in run.text and "\r" not in run.text
    assert "\\x1b[2J" in run.out
    assert not any(line.startswith("OK everything fine") for line in run.out.splitlines())


# -- 17: misleading text -----------------------------------------------------------------
def test_a_bag_written_backwards_has_no_negative_duration(tmp_path, map_file):
    bag = tmp_path / "reversed.mcap"
    with BagWriter(bag) as w:
        for k in reversed(range(120)):
            t = T0 + k * 50_000_000
            w.write("/saw1/spindle_speed", SPEED_TYPE, speed_msg(t, 1055.0), t)
            w.write("/saw1/probes", PROBE_TYPE, probe_msg(k, t), t)
    run = run_bounded([*CLI, "replay", str(bag), "--map", str(map_file)], timeout_s=60)
    assert_clean(run)
    first = run.out.splitlines()[0]
    # before: "replayed -6.0 s (-306x)"
    assert first.startswith("replayed 6.0 s of bag time"), first
    assert "-" not in first.split("(")[1].split(")")[0]


def test_a_fifo_is_named_as_such_and_not_opened(tmp_path, map_file):
    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    run = run_bounded([*CLI, "replay", str(fifo), "--map", str(map_file)], timeout_s=30)
    assert_clean(run, max_s=20)
    assert run.code == 2
    # before: "no such bag file or directory"
    assert "not a regular file or a directory (a FIFO)" in run.err, run.err
    assert len(run.err.strip().splitlines()) == 1


def test_minus_zero_rpm_reads_zero():
    from disk_flutter_ros.monitor.messages import _rpm

    assert _rpm(-0.0) == "0 rpm" and _rpm(-0.3) == "0 rpm" and _rpm(-0.6) == "-1 rpm"
    assert _rpm(math.nan) == "unknown speed" and _rpm(1055.2) == "1055 rpm"


@pytest.mark.parametrize("n", [200_000, 2_000_000])
def test_a_huge_value_is_not_echoed_whole_in_an_error(n, tmp_path):
    """Before: a 2M-element TOML value was echoed as a 10 MB error line. Now a file over
    1 MiB is refused by its size, and a big value under it is quoted by its start."""
    disk = tmp_path / "huge_value.toml"
    text = (Path(__file__).parent.parent / "disk_flutter_ros/data/default_disk.toml").read_text()
    text = text.replace("density_kg_m3 = 7850.0", "density_kg_m3 = [" + "1.0," * n + "]")
    disk.write_text(text)
    run = run_bounded([*CLI, "map", "--disk", str(disk), "--quiet"], timeout_s=60)
    assert_clean(run)
    assert run.code == 2 and len(run.err) < 1000, run.err[:2000]
    if n == 200_000:
        assert "density_kg_m3 = [1.0, 1.0" in run.err and f"list of {n} items" in run.err
    else:
        assert "larger than 1048576 bytes" in run.err


def test_replay_of_good_data_is_unchanged_by_the_bounds(tmp_path, map_file):
    """The bounds change nothing on good data: a healthy saw with short, ordinary gaps."""
    bag = tmp_path / "good.mcap"
    with BagWriter(bag) as w:
        write_saw(w, 6.0)
        write_saw(w, 6.0, t0=T0 + 10 * NS)  # a 4 s gap: shorter than the gap horizon
    run, data = replay_json(bag, map_file, timeout_s=60)
    assert run.code == 0, data["errors"]
    assert data["gaps"] == []
    states = [e["state"] for e in data["events"]]
    assert states == ["STALE", "OK", "STALE", "SENSOR_FAULT", "OK"], states
    assert np.isclose(data["duration_s"], 15.975)
