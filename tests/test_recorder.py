"""The bag recorder over real DDS, across processes.

A publisher process (this file run as a script) publishes a latched FlutterStatus, then,
once the recorder's subscriptions have matched, N SpindleSpeed and M ProbeFrame messages of
known content on reliable QoS; the recorder (a separate process) records them. After
SIGINT the bag must hold exactly the counts the recorder reported, which must be all that
was published; a recorder killed with SIGKILL must leave a bag whose complete chunks read.

    python tests/test_recorder.py NAMESPACE N_SPEED N_PROBE [--rate HZ] [--samples K]
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest

#: ROS 2 processes on timelines: run alone, in make test's serial pass.
pytestmark = pytest.mark.serial

DOMAIN_EXACT = 73
DOMAIN_KILL = 74
DOMAIN_CLI = 75
NS = 1_000_000_000
T0 = 1_700_000_000 * NS


def _probe_samples(i: int, k: int) -> np.ndarray:
    return (np.arange(k, dtype=np.float32) + np.float32(i)) * np.float32(1e-6)


# -- the publisher process -----------------------------------------------------------------
def publisher_main(argv: list[str]) -> int:
    import argparse

    import rclpy
    from disk_flutter_msgs.msg import FlutterStatus, ProbeFrame, SpindleSpeed
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from disk_flutter_ros.ros import convert, qos

    ap = argparse.ArgumentParser()
    ap.add_argument("namespace")
    ap.add_argument("n_speed", type=int)
    ap.add_argument("n_probe", type=int)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--samples", type=int, default=100)
    a = ap.parse_args(argv)
    reliable = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
    rclpy.init()
    node = rclpy.create_node("test_publisher", namespace=a.namespace)
    pub_status = node.create_publisher(FlutterStatus, "flutter_status", qos.LATCHED)
    pub_speed = node.create_publisher(SpindleSpeed, "spindle_speed", reliable)
    pub_probe = node.create_publisher(ProbeFrame, "probes", reliable)
    status = FlutterStatus(saw_id="saw-test", state="OK", message="latched before recording")
    status.header.stamp = convert.to_time(T0 - 5 * NS)
    pub_status.publish(status)
    print("status published", flush=True)
    deadline = time.monotonic() + 60
    while pub_speed.get_subscription_count() < 1 or pub_probe.get_subscription_count() < 1:
        rclpy.spin_once(node, timeout_sec=0.05)
        if time.monotonic() > deadline:
            print("no subscriber", flush=True)
            return 1
    print("matched", flush=True)
    period = 1.0 / a.rate
    i_speed = i_probe = 0
    start = time.monotonic()
    k = 0
    while i_speed < a.n_speed or i_probe < a.n_probe:
        stamp = T0 + k * 10_000_000
        if i_speed < a.n_speed:
            pub_speed.publish(convert.speed_msg(stamp, "saw-test", float(i_speed)))
            i_speed += 1
        if i_probe < a.n_probe:
            pub_probe.publish(
                convert.probe_msg(
                    stamp, f"p{i_probe}", 20_000.0, 0.27, 1.5, _probe_samples(i_probe, a.samples)
                )
            )
            i_probe += 1
        k += 1
        while time.monotonic() - start < k * period:
            time.sleep(0.0005)
        if k % 20 == 0:
            print(f"published {i_speed} {i_probe}", flush=True)
    acked = pub_speed.wait_for_all_acked(Duration(seconds=10)) and pub_probe.wait_for_all_acked(
        Duration(seconds=10)
    )
    print(f"done {i_speed} {i_probe} acked={acked}", flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


# -- tests ---------------------------------------------------------------------------------
def _env(domain: int, tmp_path: Path) -> dict[str, str]:
    from rosproc import ros_env

    return ros_env(domain, tmp_path / "ros_log")


def _wait_for(pred, timeout: float, what: str, log: Path | None = None) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.05)
    extra = f"\n--- {log}:\n{log.read_text()}" if log is not None and log.exists() else ""
    raise AssertionError(f"timed out waiting for {what}{extra}")


def _recorder_args(bag: Path, ns: str, flush: float) -> list[str]:
    return [
        "-m",
        "disk_flutter_ros.ros.recorder",
        "--out",
        str(bag),
        "--namespace",
        ns,
        "--json",
        "--flush-interval",
        str(flush),
    ]


def test_recorder_records_exactly_what_was_published(tmp_path):
    from disk_flutter_ros.bag import BagReader, read_raw_messages, schemas, summary

    from cdr_support import padding_mask
    from rosproc import REPO, processes

    ns, n_speed, n_probe = "/saw_rec", 120, 160
    env = _env(DOMAIN_EXACT, tmp_path)
    bag = tmp_path / "rec.mcap"
    pub_log, rec_log = tmp_path / "pub.log", tmp_path / "rec.log"
    with processes() as start:
        pub = start(
            [str(REPO / "tests" / "test_recorder.py"), ns, str(n_speed), str(n_probe)],
            env,
            pub_log,
        )
        _wait_for(lambda: "status published" in pub_log.read_text(), 30, "the publisher", pub_log)
        rec = start(_recorder_args(bag, ns, 0.5), env, rec_log)
        _wait_for(lambda: pub.poll() is not None, 90, "the publisher to finish", pub_log)
        assert pub.returncode == 0, pub_log.read_text()
        done = pub_log.read_text().splitlines()[-1]
        assert done == f"done {n_speed} {n_probe} acked=True", pub_log.read_text()
        time.sleep(1.0)  # acked = in the recorder's reader cache; let it take them
        assert rec.poll() is None, rec_log.read_text()
        os.killpg(rec.pid, signal.SIGINT)
        rec.wait(timeout=30)
    log = rec_log.read_text()
    assert rec.returncode == 0, log
    report = json.loads(next(line for line in log.splitlines() if line.startswith("{")))
    counts = report["counts"]
    speed_t, probe_t, status_t = f"{ns}/spindle_speed", f"{ns}/probes", f"{ns}/flutter_status"
    # every message published after the match, and the latched status from before it
    assert counts[speed_t] == n_speed, log
    assert counts[probe_t] == n_probe, log
    assert counts[status_t] == 1, log
    assert report["message_count"] == sum(counts.values())

    # the bag holds exactly the reported counts
    s = summary(bag)
    assert s.complete, s
    assert s.counts == counts
    reader = BagReader(bag)
    speeds = [m for topic, _, _, m in reader.messages([speed_t])]
    probes = [m for topic, _, _, m in reader.messages([probe_t])]
    assert reader.counts == {speed_t: n_speed, probe_t: n_probe}
    assert [m.speed_rpm for m in speeds] == [float(i) for i in range(n_speed)]
    assert [m.probe_id for m in probes] == [f"p{i}" for i in range(n_probe)]
    for i, m in enumerate(probes):
        np.testing.assert_array_equal(m.samples_m, _probe_samples(i, 100))
        assert m.sample_rate_hz == 20_000.0
    (status,) = [m for _, _, _, m in BagReader(bag).messages([status_t])]
    assert status.message == "latched before recording" and status.saw_id == "saw-test"
    # publish time = header stamp, log time = receive time (after the stamps, ordered)
    raws = list(read_raw_messages(bag, [speed_t]))
    assert [r.publish_time_ns for r in raws] == [T0 + k * 10_000_000 for k in range(n_speed)]
    logs = [r.log_time_ns for r in read_raw_messages(bag)]
    assert logs == sorted(logs)
    # the recorded bytes are what the publisher sent: our encoder gives the same bytes
    # (length included: the wire form has no size-estimate tail; padding aside)
    for r in read_raw_messages(bag, [speed_t, probe_t]):
        codec = schemas.codec(r.type_name)
        ours = codec.encode(codec.decode(r.data))
        mask = padding_mask(codec, codec.decode(r.data))
        assert len(ours) == len(r.data)
        assert all(a == b for a, b, keep in zip(ours, r.data, mask, strict=True) if keep)
    # the offered QoS of the publishers is recorded
    assert "reliability: reliable" in s.topics[speed_t].offered_qos_profiles
    assert "durability: transient_local" in s.topics[status_t].offered_qos_profiles
    assert s.topics[probe_t].type_hash.startswith("RIHS01_")


def test_recorder_killed_leaves_readable_chunks(tmp_path):
    from disk_flutter_ros.bag import BagReader, TruncatedBagError, summary

    from rosproc import REPO, processes

    ns = "/saw_kill"
    env = _env(DOMAIN_KILL, tmp_path)
    bag = tmp_path / "killed"  # a bag directory: metadata.yaml is never written
    pub_log, rec_log = tmp_path / "pub.log", tmp_path / "rec.log"
    with processes() as start:
        pub = start(
            [
                str(REPO / "tests" / "test_recorder.py"),
                ns,
                "0",
                "100000",
                "--rate",
                "100",
                "--samples",
                "1000",
            ],
            env,
            pub_log,
        )
        _wait_for(lambda: "status published" in pub_log.read_text(), 30, "the publisher", pub_log)
        rec = start(_recorder_args(bag, ns, 0.2), env, rec_log)
        _wait_for(lambda: "published 0 300" in pub_log.read_text(), 60, "300 frames", pub_log)
        os.killpg(rec.pid, signal.SIGKILL)
        rec.wait(timeout=10)
        assert pub.poll() is None  # still publishing: the kill was mid-recording
    assert rec.returncode == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()
    mcap = bag / "killed_0.mcap"
    assert mcap.stat().st_size > 1000

    reader = BagReader(bag)
    got = []
    with pytest.raises(TruncatedBagError) as info:
        for _topic, _, _, m in reader.messages([f"{ns}/probes"]):
            got.append(m)
    assert str(mcap) in str(info.value) and info.value.offset is not None
    assert info.value.offset <= mcap.stat().st_size
    # frames flushed every 0.2 s: all but the last fraction of a second are there, in order
    assert len(got) >= 150
    assert [m.probe_id for m in got] == [f"p{i}" for i in range(len(got))]
    for i, m in enumerate(got):
        np.testing.assert_array_equal(m.samples_m, _probe_samples(i, 1000))
    # report mode: the same messages, the cut listed instead of raised
    rep = BagReader(bag, on_damage="report")
    again = [m.probe_id for _, _, _, m in rep.messages([f"{ns}/probes"])]
    assert again == [m.probe_id for m in got]
    assert len(rep.damages) == 1 and isinstance(rep.damages[0], TruncatedBagError)
    s = summary(bag)
    assert not s.complete and s.counts[f"{ns}/probes"] == len(got)


def test_recorder_run_from_cli_namespace_stops_after_duration(tmp_path):
    """run(argparse.Namespace) as the CLI calls it; --duration ends it cleanly."""
    from disk_flutter_ros.bag import read_metadata, summary

    from rosproc import processes

    bag = tmp_path / "short.mcap"
    code = (
        "import argparse, sys\n"
        "from disk_flutter_ros.ros.recorder import run\n"
        f"sys.exit(run(argparse.Namespace(out={str(bag)!r}, namespace='/saw_dur', duration=1.0,"
        " flush_interval=1.0, json=True, ros_args=['--ros-args', '--log-level', 'warn'])))\n"
    )
    log = tmp_path / "rec.log"
    t0 = time.monotonic()
    with processes() as start:
        p = start(["-c", code], _env(DOMAIN_CLI, tmp_path), log)
        p.wait(timeout=60)
    assert p.returncode == 0, log.read_text()
    assert time.monotonic() - t0 >= 1.0
    report = json.loads(next(x for x in log.read_text().splitlines() if x.startswith("{")))
    assert report == {"bag": str(bag), "counts": {}, "message_count": 0}
    s = summary(bag)
    assert s.complete and s.message_count == 0
    meta = read_metadata(bag)["disk_flutter_ros"]
    assert meta["namespace"] == "/saw_dur" and meta["recorder"].startswith("disk_flutter_ros")


def test_recorder_sigterm_finishes_the_bag(tmp_path):
    from disk_flutter_ros.bag import summary

    from rosproc import processes

    bag = tmp_path / "term"
    log = tmp_path / "rec.log"
    with processes() as start:
        rec = start(_recorder_args(bag, "/saw_term", 1.0), _env(DOMAIN_CLI, tmp_path), log)
        _wait_for(lambda: (bag / "term_0.mcap").exists(), 30, "the bag file", log)
        time.sleep(1.0)
        os.killpg(rec.pid, signal.SIGTERM)
        rec.wait(timeout=30)
    assert rec.returncode == 0, log.read_text()
    assert (bag / "metadata.yaml").exists()
    assert summary(bag).complete


def test_recorder_qos_helpers():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from disk_flutter_ros.bag import qos as bag_qos
    from disk_flutter_ros.ros import qos
    from disk_flutter_ros.ros.recorder import adapted_qos, qos_dict, stamp_offset

    # the bag's (rclpy-free) profiles are the project's publisher profiles
    for name in ("SENSOR", "PROBES", "LATCHED", "DIAGNOSTICS", "CLOCK"):
        ours, theirs = getattr(bag_qos, name), qos_dict(getattr(qos, name))
        for key in ("history", "depth", "reliability", "durability"):
            assert ours[key] == theirs[key], (name, key)
    rel = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
    be = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    assert adapted_qos([rel, rel], qos.SENSOR).reliability == ReliabilityPolicy.RELIABLE
    assert adapted_qos([rel, be], qos.SENSOR).reliability == ReliabilityPolicy.BEST_EFFORT
    assert adapted_qos([qos.LATCHED], qos.LATCHED).durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert adapted_qos([qos.LATCHED, rel], qos.LATCHED).durability == DurabilityPolicy.VOLATILE
    assert adapted_qos([rel], qos.PROBES).depth >= 100
    assert stamp_offset("disk_flutter_msgs/msg/ProbeFrame")
    assert stamp_offset("diagnostic_msgs/msg/DiagnosticArray")
    assert stamp_offset("rosgraph_msgs/msg/Clock")
    assert not stamp_offset("std_msgs/msg/Float64")


if __name__ == "__main__":
    sys.exit(publisher_main(sys.argv[1:]))
