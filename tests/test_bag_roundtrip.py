"""Bags written by BagWriter, read back by three independent readers: ``rosbags`` (bare
.mcap and rosbag2 bag directory), mcap-ros2-support's decoder, and ours; metadata, QoS,
topic filter and time window, writer errors."""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault(
    "ROS_LOG_DIR", os.path.join(tempfile.gettempdir(), "disk_flutter_ros-test-roslog")
)

from disk_flutter_ros.bag import (
    PROJECT_METADATA,
    BagClosedError,
    BagError,
    BagExistsError,
    BagReader,
    BagWriter,
    SerializationError,
    UnknownSchemaError,
    qos,
    read_messages,
    read_metadata,
    read_raw_messages,
    schemas,
    summary,
)

NS = 1_000_000_000
T0 = 1_700_000_000 * NS
SAW = "/saw3"
DISK_JSON = json.dumps({"name": "test disk", "outer_radius_m": 0.3, "guides": [[0.28, 0.0]]})
TRUTH_JSON = json.dumps({"zones": [{"start_rpm": 3000.5, "end_rpm": 3100.25}]})


def stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // NS, "nanosec": ns % NS}


def sample_messages() -> list[tuple[str, str, object, int, int]]:
    """(topic, type, message (rclpy object or dict), log time, publish time) of every type the
    project records, with varied content."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from disk_flutter_msgs.msg import ProbeFrame
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    rng = np.random.default_rng(3)
    out: list[tuple[str, str, object, int, int]] = []
    for k in range(40):
        t = T0 + k * 25_000_000
        out.append(
            (
                f"{SAW}/spindle_speed",
                "disk_flutter_msgs/msg/SpindleSpeed",
                {
                    "header": {"stamp": stamp(t), "frame_id": "saw3"},
                    "saw_id": "saw3",
                    "speed_rpm": 2900.0 + 7.25 * k,
                },
                t + 1000,
                t,
            )
        )
        pf = ProbeFrame(
            probe_id=f"p{k % 4}", sample_rate_hz=20_000.0, radius_m=0.27, angle_rad=0.5 * (k % 4)
        )
        pf.header.stamp.sec, pf.header.stamp.nanosec = t // NS, t % NS
        pf.samples_m = (1e-5 * rng.standard_normal(1000)).astype(np.float32)
        out.append((f"{SAW}/probes", "disk_flutter_msgs/msg/ProbeFrame", pf, t + 2000, t))
        out.append(
            (
                f"{SAW}/spindle_speed_rpm",
                "std_msgs/msg/Float64",
                Float64(data=2900.0 + k),
                t + 3000,
                t + 3000,
            )
        )
        if k % 10 == 0:
            out.append(
                (
                    f"{SAW}/flutter_status",
                    "disk_flutter_msgs/msg/FlutterStatus",
                    {
                        "header": {"stamp": stamp(t)},
                        "saw_id": "saw3",
                        "level": k // 10 % 4,
                        "state": ["OK", "APPROACHING", "FLUTTER", "STALE"][k // 10 % 4],
                        "speed_rpm": 2900.0 + k,
                        "zone": "BW(2,0)+RW(3,0)",
                        "zone_start_rpm": 3000.5,
                        "zone_end_rpm": 3100.25,
                        "distance_to_zone_rpm": float(k),
                        "dominant_freq_hz": 45.5,
                        "matched_line": "BW(2,0)",
                        "matched_line_freq_hz": 45.25,
                        "growth_rate_1_s": -0.5 + k,
                        "amplitude_m": 1e-4,
                        "locked_in": k == 30,
                        "message": f"Grüße {k} ✓",
                    },
                    t + 4000,
                    t,
                )
            )
            out.append(
                (
                    f"{SAW}/safe_speed",
                    "disk_flutter_msgs/msg/SafeSpeed",
                    {
                        "header": {"stamp": stamp(t)},
                        "saw_id": "saw3",
                        "recommended_rpm": 2800.0,
                        "window_start_rpm": 0.0,
                        "window_end_rpm": 2950.0,
                        "margin_rpm": 150.0,
                        "direction": -1,
                        "stop_recommended": False,
                        "reason": "below the zone",
                    },
                    t + 5000,
                    t,
                )
            )
            out.append(
                (
                    f"{SAW}/spectrum",
                    "disk_flutter_msgs/msg/Spectrum",
                    {
                        "header": {"stamp": stamp(t)},
                        "probe_id": "p0",
                        "speed_rpm": 2900.0,
                        "freq_resolution_hz": 0.5,
                        "freq_hz": np.arange(64, dtype=np.float32) * 0.5,
                        "amplitude_m": rng.random(64).astype(np.float32) * 1e-5,
                    },
                    t + 6000,
                    t,
                )
            )
            arr = DiagnosticArray()
            arr.header.stamp.sec = t // NS
            arr.status = [
                DiagnosticStatus(
                    level=bytes([k // 10 % 4]),
                    name="/saw3/flutter_monitor: flutter",
                    message="ok",
                    hardware_id="saw3",
                    values=[
                        KeyValue(key="state", value="OK"),
                        KeyValue(key="speed_rpm", value=str(2900 + k)),
                    ],
                ),
                DiagnosticStatus(level=b"\x00", name="other"),
            ]
            out.append(("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", arr, t + 7000, t))
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = t // NS, t % NS
            out.append(("/clock", "rosgraph_msgs/msg/Clock", clock, t + 8000, t))
    return out


def plain(v):
    """rclpy object / dict / decoded message -> comparable plain data."""
    if hasattr(v, "get_fields_and_field_types"):
        return {k: plain(getattr(v, k)) for k in v.get_fields_and_field_types()}
    if dataclasses.is_dataclass(v):  # rosbags messages: ours, and rosbags' own reader's
        names = [name for name, _desc in schemas.parsed(v.__msgtype__).types[v.__msgtype__][1]]
        assert {f.name for f in dataclasses.fields(v)} >= set(names)
        return {name: plain(getattr(v, name)) for name in names}
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    if isinstance(v, bytes) and len(v) == 1:
        return v[0]
    if isinstance(v, np.ndarray) or hasattr(v, "typecode"):
        return [float(x) if isinstance(x, float | np.floating) else int(x) for x in v]
    if isinstance(v, list | tuple):
        return [plain(x) for x in v]
    if isinstance(v, np.floating):
        return float(v)
    if isinstance(v, np.integer | bool):
        return int(v) if not isinstance(v, bool) else v
    return v


def full(type_name: str, v) -> dict:
    """A message in plain form with every field (dicts may leave fields at their default)."""
    codec = schemas.codec(type_name)
    return plain(codec.decode(codec.encode(v)))


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    base = tmp_path_factory.mktemp("bags")
    msgs = sample_messages()
    paths = {"file": base / "run.mcap", "dir": base / "run_dir"}
    for p in paths.values():
        with BagWriter(
            p,
            {PROJECT_METADATA: {"disk_model": DISK_JSON, "scenario": TRUTH_JSON}},
            chunk_size=16 * 1024,
            custom_data={"saw": "saw3"},
        ) as w:
            for topic, typ, m, log_t, pub_t in msgs:
                w.write(topic, typ, m, log_t, pub_t)
            assert w.message_count == len(msgs)
    return paths, msgs


@pytest.mark.parametrize("layout", ["file", "dir"])
def test_rosbags_reads_our_bag_field_by_field(written, layout):
    from rosbags.highlevel import AnyReader

    paths, msgs = written
    with AnyReader([paths[layout]]) as r:
        conns = {c.topic: c for c in r.connections}
        assert set(conns) == {m[0] for m in msgs}
        for topic, typ, *_ in msgs:
            assert conns[topic].msgtype == typ
            assert conns[topic].msgcount == sum(1 for m in msgs if m[0] == topic)
        got = [(c.topic, t, plain(r.deserialize(raw, c.msgtype))) for c, t, raw in r.messages()]
        # QoS profiles and (bag directory) type hashes recorded as rosbag2 does
        probes = conns[f"{SAW}/probes"].ext.offered_qos_profiles
        assert probes[0].depth == 50 and probes[0].reliability.name == "RELIABLE"
        status = conns[f"{SAW}/flutter_status"].ext.offered_qos_profiles
        assert status[0].durability.name == "TRANSIENT_LOCAL"
        if layout == "dir":
            for topic, c in conns.items():
                assert c.digest == schemas.type_hash(c.msgtype), topic
                assert r.typestore.hash_rihs01(c.msgtype) == c.digest
    want = [(topic, log_t, full(typ, m)) for topic, typ, m, log_t, _ in msgs]
    assert sorted(got, key=lambda x: x[1]) == sorted(want, key=lambda x: x[1])


def test_rosbags_sees_the_rosbag2_metadata(written):
    from rosbags.rosbag2 import Reader

    paths, msgs = written
    with Reader(paths["dir"]) as r:
        assert r.message_count == len(msgs)
        assert r.start_time == min(m[3] for m in msgs)
        assert r.end_time == max(m[3] for m in msgs) + 1  # rosbags: end is exclusive
        assert r.ros_distro == "jazzy"
        assert not r.compression_mode and not r.compression_format
    meta_yaml = (paths["dir"] / "metadata.yaml").read_text()
    assert "version: 9" in meta_yaml and "run_dir_0.mcap" in meta_yaml


def test_mcap_ros2_decoder_reads_our_bag(written):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    paths, msgs = written
    with open(paths["file"], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2"
        got = []
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert schema.data.decode() == schemas.definition(schema.name)
            assert "offered_qos_profiles" in channel.metadata
            assert channel.metadata["topic_type_hash"] == schemas.type_hash(schema.name)
            got.append((channel.topic, message.log_time, message.publish_time, decoded))
        stats = reader.get_summary().statistics
        assert stats.message_count == len(msgs)
        metas = {m.name: m.metadata for m in reader.iter_metadata()}
    assert [(t, lt, pt) for t, lt, pt, _ in got] == [(m[0], m[3], m[4]) for m in msgs]
    for (topic, _, _, dec), (_, typ, m, _, _) in zip(got, msgs, strict=True):
        want = full(typ, m)
        have = plain_mcap(dec)
        assert have == want, topic
    assert metas[PROJECT_METADATA] == {"disk_model": DISK_JSON, "scenario": TRUTH_JSON}
    assert metas["rosbag2"]["serialized_metadata"].startswith("version: 9\n")


def plain_mcap(v):
    if hasattr(v, "__slots__") and hasattr(v, "_type"):
        return {k: plain_mcap(getattr(v, k)) for k in v.__slots__}
    if isinstance(v, list):
        return [plain_mcap(x) for x in v]
    if isinstance(v, bytes):
        return list(v)
    return v


@pytest.mark.parametrize("layout", ["file", "dir"])
def test_our_reader_round_trips_everything(written, layout):
    paths, msgs = written
    got = list(read_messages(paths[layout]))
    assert [(g.topic, g.type_name, g.log_time_ns) for g in got] == [
        (m[0], m[1], m[3]) for m in msgs
    ]
    for g, (_, typ, m, _, _) in zip(got, msgs, strict=True):
        assert plain(g.message) == full(typ, m)
    # attribute access and numpy arrays
    probe = next(g.message for g in got if g.topic == f"{SAW}/probes")
    assert probe.samples_m.dtype == np.float32 and probe.samples_m.shape == (1000,)
    np.testing.assert_array_equal(probe.samples_m, np.asarray(msgs[1][2].samples_m))
    diag = next(g.message for g in got if g.topic == "/diagnostics")
    assert diag.status[0].values[1].key == "speed_rpm" and diag.status[0].level == 0
    raws = list(read_raw_messages(paths[layout]))
    assert [r.publish_time_ns for r in raws] == [m[4] for m in msgs]


def test_raw_bytes_round_trip_exactly(tmp_path):
    from rclpy.serialization import serialize_message

    msgs = sample_messages()
    path = tmp_path / "raw.mcap"
    datas = [
        serialize_message(m)
        if hasattr(m, "get_fields_and_field_types")
        else schemas.codec(typ).encode(m)
        for _, typ, m, _, _ in msgs
    ]
    with BagWriter(path) as w:
        for (topic, typ, _, log_t, pub_t), data in zip(msgs, datas, strict=True):
            w.write_raw(topic, typ, data, log_t, pub_t)
    got = list(read_raw_messages(path))
    assert len(got) == len(msgs)
    for r, (topic, typ, _, log_t, pub_t), data in zip(got, msgs, datas, strict=True):
        assert (r.topic, r.type_name, r.log_time_ns, r.publish_time_ns) == (
            topic,
            typ,
            log_t,
            pub_t,
        )
        assert r.data == data
    # and they decode to the same messages as our encoder's output
    for g, (_, typ, m, _, _) in zip(read_messages(path), msgs, strict=True):
        assert plain(g.message) == full(typ, m)


def test_metadata_round_trip(written):
    paths, _ = written
    for p in paths.values():
        meta = read_metadata(p)
        assert meta[PROJECT_METADATA] == {"disk_model": DISK_JSON, "scenario": TRUTH_JSON}
        assert json.loads(meta[PROJECT_METADATA]["disk_model"])["guides"] == [[0.28, 0.0]]
        ser = meta["rosbag2"]["serialized_metadata"]
        assert "version: 9" in ser and "storage_identifier: mcap" in ser
        assert "custom_data:\n  saw: saw3" in ser
        assert f"name: {SAW}/probes" in ser


def test_summary_counts_and_time_range(written):
    paths, msgs = written
    for p in paths.values():
        for scan in (False, True):
            s = summary(p, scan=scan)
            assert s.complete and not s.damages
            assert s.message_count == len(msgs)
            want = {}
            for m in msgs:
                want[m[0]] = want.get(m[0], 0) + 1
            assert s.counts == want
            assert s.start_ns == min(m[3] for m in msgs)
            assert s.end_ns == max(m[3] for m in msgs)
            assert s.topics[f"{SAW}/probes"].type_name == "disk_flutter_msgs/msg/ProbeFrame"
            assert "depth: 50" in s.topics[f"{SAW}/probes"].offered_qos_profiles
            assert PROJECT_METADATA in s.metadata_names and "rosbag2" in s.metadata_names
            assert s.profile == "ros2" and "disk_flutter_ros" in s.library
            assert f"{SAW}/probes" in str(s)


def test_topic_filter_and_time_window(written):
    paths, msgs = written
    p = paths["file"]
    probes = f"{SAW}/probes"
    got = [(g.topic, g.log_time_ns) for g in read_messages(p, topics=[probes])]
    assert got == [(m[0], m[3]) for m in msgs if m[0] == probes]
    lo, hi = T0 + 250_000_000, T0 + 600_000_000
    got = [(g.topic, g.log_time_ns) for g in read_messages(p, start_ns=lo, end_ns=hi)]
    want = [(m[0], m[3]) for m in msgs if lo <= m[3] < hi]
    assert got == want and 0 < len(want) < len(msgs)
    got = [g.log_time_ns for g in read_messages(p, [probes, "/clock"], lo, hi)]
    assert got == [m[3] for m in msgs if m[0] in (probes, "/clock") and lo <= m[3] < hi]
    assert list(read_messages(p, start_ns=T0 * 2)) == []
    assert list(read_messages(p, topics=["/nope"])) == []
    # counts of what a reader delivered ("analysed") vs the summary ("present")
    r = BagReader(p)
    n = sum(1 for _ in r.messages([probes], lo, hi))
    assert r.counts == {probes: n}
    assert summary(p).counts[probes] == 40


def test_window_skips_chunks_without_decompressing(written, monkeypatch):
    from disk_flutter_ros.bag import _mcap

    paths, msgs = written
    calls = []
    orig = _mcap.Decompressor.chunk_records

    def spy(self, *a, **k):
        calls.append(a[1])
        return orig(self, *a, **k)

    monkeypatch.setattr(_mcap.Decompressor, "chunk_records", spy)
    list(read_messages(paths["file"]))
    n_all = len(calls)
    calls.clear()
    last = max(m[3] for m in msgs)
    list(read_messages(paths["file"], start_ns=last))
    assert n_all > 3 and len(calls) == 1


def test_default_qos_per_topic():
    assert qos.for_topic("/saw9/probes")["depth"] == 50
    assert qos.for_topic("/saw9/flutter_status")["durability"] == "transient_local"
    # drivers offer reliable (REP 2003); the node subscribes best effort
    assert qos.for_topic("/saw9/spindle_speed")["reliability"] == "reliable"
    assert qos.for_topic("/saw9/probes")["reliability"] == "reliable"
    assert (
        qos.profile(*qos.TABLE[qos.subscribed_name("/saw9/spindle_speed")])["reliability"]
        == "best_effort"
    )
    assert (
        qos.profile(*qos.TABLE[qos.subscribed_name("/saw9/probes")])["reliability"] == "best_effort"
    )
    assert qos.for_topic("/diagnostics")["reliability"] == "reliable"
    assert qos.for_topic("/clock")["depth"] == 1
    assert qos.for_topic("/other")["reliability"] == "reliable"
    text = qos.to_yaml([qos.LATCHED])
    assert text.splitlines()[:4] == [
        "- history: keep_last",
        "  depth: 1",
        "  reliability: reliable",
        "  durability: transient_local",
    ]
    assert qos.to_yaml([]) == ""


def test_explicit_topic_qos(tmp_path):
    from rosbags.highlevel import AnyReader

    p = tmp_path / "q.mcap"
    custom = qos.profile("reliable", "volatile", 7)
    with BagWriter(p) as w:
        w.add_topic("/x/probes", "disk_flutter_msgs/msg/ProbeFrame", [custom, qos.PROBES])
        w.write("/x/probes", "disk_flutter_msgs/ProbeFrame", {"probe_id": "a"}, 5)
    with AnyReader([p]) as r:
        (c,) = r.connections
        assert [q.depth for q in c.ext.offered_qos_profiles] == [7, 50]


def test_writer_errors(tmp_path):
    p = tmp_path / "e.mcap"
    w = BagWriter(p)
    w.write("/a/spindle_speed", "disk_flutter_msgs/msg/SpindleSpeed", {"speed_rpm": 1.0}, 1)
    with pytest.raises(BagError, match="has type disk_flutter_msgs/msg/SpindleSpeed"):
        w.write("/a/spindle_speed", "std_msgs/msg/Float64", {"data": 1.0}, 2)
    with pytest.raises(BagError, match="absolute"):
        w.write("relative", "std_msgs/msg/Float64", {"data": 1.0}, 2)
    with pytest.raises(UnknownSchemaError, match="NoSuch"):
        w.write("/a/x", "disk_flutter_msgs/msg/NoSuch", {}, 2)
    with pytest.raises(SerializationError, match="log_time_ns"):
        w.write("/a/spindle_speed", "disk_flutter_msgs/msg/SpindleSpeed", {}, -1)
    with pytest.raises(SerializationError, match="log_time_ns"):
        w.write("/a/spindle_speed", "disk_flutter_msgs/msg/SpindleSpeed", {}, 1.5)
    with pytest.raises(SerializationError, match="CDR"):
        w.write_raw("/a/spindle_speed", "disk_flutter_msgs/msg/SpindleSpeed", b"xx", 3)
    with pytest.raises(SerializationError, match="must be str"):
        w.add_metadata("m", {"k": 1})  # type: ignore[dict-item]
    with pytest.raises(BagError, match="rosbag2"):
        w.add_metadata("rosbag2", {"k": "v"})
    w.finish()
    w.finish()  # idempotent
    w.close()
    with pytest.raises(BagClosedError):
        w.write("/a/spindle_speed", "disk_flutter_msgs/msg/SpindleSpeed", {}, 5)
    assert summary(p).counts == {"/a/spindle_speed": 1}
    with pytest.raises(BagExistsError):
        BagWriter(p)
    BagWriter(p, overwrite=True).finish()
    assert summary(p).message_count == 0 and summary(p).complete
    d = tmp_path / "d"
    d.mkdir()
    (d / "x").write_text("")
    with pytest.raises(BagExistsError, match="not empty"):
        BagWriter(d)


def test_context_manager_finishes_on_exception(tmp_path):
    p = tmp_path / "x.mcap"
    with pytest.raises(RuntimeError), BagWriter(p) as w:
        w.write("/a/spindle_speed_rpm", "std_msgs/msg/Float64", {"data": 2.0}, 10)
        raise RuntimeError("boom")
    assert w.finished
    s = summary(p)
    assert s.complete and s.counts == {"/a/spindle_speed_rpm": 1}


def test_bag_written_without_ros_share(tmp_path, monkeypatch):
    """A laptop without ROS: the standard types come from the fallback copies, and the bag
    is the same."""
    import sys

    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    msg = {"header": {"stamp": stamp(T0)}, "probe_id": "p0", "samples_m": [1.0, 2.0]}
    with BagWriter(a) as w:
        w.write("/s/probes", "disk_flutter_msgs/msg/ProbeFrame", msg, T0)
    monkeypatch.setattr(sys, "prefix", str(tmp_path))
    schemas._clear_caches()
    try:
        with BagWriter(b) as w:
            w.write("/s/probes", "disk_flutter_msgs/msg/ProbeFrame", msg, T0)
    finally:
        monkeypatch.undo()
        schemas._clear_caches()
    (ra,) = read_raw_messages(a)
    (rb,) = read_raw_messages(b)
    assert ra == rb
    assert summary(a).topics == summary(b).topics


def test_reader_accepts_path_like_and_rejects_bad_mode(written):
    paths, _ = written
    assert sum(1 for _ in read_messages(str(paths["file"]), topics=f"{SAW}/probes")) == 40
    with pytest.raises(BagError, match="on_damage"):
        BagReader(paths["file"], on_damage="ignore")
    assert isinstance(Path(summary(paths["dir"]).files[0]), Path)
