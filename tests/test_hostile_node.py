"""Hostile live input (issue 18, items 8-12): the monitoring node as its own process,
publishers as their own processes (tests/hostile_publisher.py), over real DDS on
loopback, one ROS_DOMAIN_ID in 42-46 per test. Each test is bounded (the processes are
killed at the end, the waits have timeouts); none may leave a traceback in the node's log.
"""

from __future__ import annotations

import sys
import time

import pytest
from hostile_support import CLI, assert_clean, run_bounded

from rosproc import REPO, Listener, monitor_args, processes, ros_env

#: ROS 2 processes on timelines: run alone, in make test's serial pass.
pytestmark = pytest.mark.serial

PUBLISHER = str(REPO / "tests" / "hostile_publisher.py")
QUICK = {
    "monitor.min_dwell_s": "0.5",
    "monitor.fault_hold_s": "0.5",
    "monitor.window_s": "1.0",
    "monitor.segment_s": "0.5",
}


@pytest.fixture(scope="module")
def map_file(default_map, tmp_path_factory):
    path = tmp_path_factory.mktemp("map") / "map.json"
    default_map.save(path)
    return path


def _status_listener(domain: int):
    from disk_flutter_msgs.msg import FlutterStatus

    from disk_flutter_ros.ros import qos

    listener = Listener(domain)
    listener.subscribe(FlutterStatus, "/saw1/flutter_status", qos.LATCHED)
    return listener


def _no_traceback(log) -> None:
    text = log.read_text()
    assert "Traceback" not in text, text[-3000:]


def test_a_probe_seen_once_does_not_blind_the_node(map_file, tmp_path):
    """Item 8. Before: one frame of a new id p1x, then 21 s of good p0/p1 data, and the
    node read STALE ("probe p1x: no data for 21.9 s") for good."""
    domain = 42
    env = ros_env(domain, tmp_path / "log")
    listener = _status_listener(domain)
    try:
        with processes() as start:
            params = {**QUICK, "map_file": map_file, "monitor.probe_timeout_s": "0.5"}
            start(monitor_args(params), env, tmp_path / "node.log")
            listener.wait_for_first("/saw1/flutter_status", 30.0, tmp_path / "node.log")
            pub = start(
                [PUBLISHER, "stray_probe", "/saw1", "--duration", "14"], env, tmp_path / "p.log"
            )
            box = listener.received["/saw1/flutter_status"]
            assert listener.spin_until(lambda: pub.poll() is not None, 40.0)
            msgs = [m for _t, m in box]
            said = [m.message for m in msgs if "p1x" in m.message]
            assert any("forgotten" in s for s in said), said[-3:]
            # after the forgetting: OK again while the good data runs
            i = max(k for k, m in enumerate(msgs) if "forgotten" in m.message)
            assert "OK" in [m.state for m in msgs[i:]], [(m.state, m.message) for m in msgs[-5:]]
        _no_traceback(tmp_path / "node.log")
    finally:
        listener.close()


def test_contradictory_speed_sources_are_a_named_fault(map_file, tmp_path):
    """Item 9. Before: a second speed publisher at 2440 rpm interleaved with 1055 rpm gave
    no fault, and "INSIDE flutter zone ... lower the speed to 2339 rpm"."""
    domain = 43
    env = ros_env(domain, tmp_path / "log")
    listener = _status_listener(domain)
    try:
        with processes() as start:
            start(monitor_args({**QUICK, "map_file": map_file}), env, tmp_path / "node.log")
            listener.wait_for_first("/saw1/flutter_status", 30.0, tmp_path / "node.log")
            saw = start([PUBLISHER, "saw", "/saw1", "--duration", "12"], env, tmp_path / "a.log")
            box = listener.received["/saw1/flutter_status"]
            assert listener.spin_until(lambda: box[-1][1].state == "OK", 15.0), box[-1][1]
            n0 = len(box)
            other = start(
                [PUBLISHER, "speed_only", "/saw1", "--duration", "5", "--rpm", "2440"],
                env,
                tmp_path / "b.log",
            )
            assert listener.spin_until(lambda: other.poll() is not None, 30.0)
            after = [m for _t, m in box[n0:]]
            named = [k for k, m in enumerate(after) if "contradictory speed sources" in m.message]
            assert named, [(m.state, m.message) for m in after[-5:]]
            # from the first time it is named to the end of the second source: never OK,
            # never a zone verdict of the wrong speed
            during = after[named[0] :]
            assert {m.state for m in during[:-3]} == {"SENSOR_FAULT"}, {m.state for m in during}
            assert not any("INSIDE" in m.message for m in after), after[-1].message
            listener.spin_until(lambda: saw.poll() is not None, 30.0)
        _no_traceback(tmp_path / "node.log")
    finally:
        listener.close()


def test_speed_dithering_at_a_zone_edge_keeps_the_status_rate(map_file, zone, tmp_path):
    """Item 11. Before: 2417.26 +- 0.3 rpm at 1 kHz gave about 440 statuses/s on the
    reliable latched topic. Now at most update_rate_hz (10) + 1 per second."""
    domain = 44
    env = ros_env(domain, tmp_path / "log")
    listener = _status_listener(domain)
    try:
        with processes() as start:
            start(monitor_args({"map_file": map_file}), env, tmp_path / "node.log")
            listener.wait_for_first("/saw1/flutter_status", 30.0, tmp_path / "node.log")
            rpm = f"{zone.start_rpm:.4f}"
            pub = start(
                [PUBLISHER, "dither", "/saw1", "--duration", "8", "--rpm", rpm],
                env,
                tmp_path / "p.log",
            )
            box = listener.received["/saw1/flutter_status"]
            # count in a 5 s window once the publisher runs
            assert listener.spin_until(lambda: box[-1][1].speed_rpm > 0, 20.0)
            listener.spin_until(lambda: False, 1.0)
            n0, t0 = len(box), time.monotonic()
            listener.spin_until(lambda: False, 5.0)
            rate = (len(box) - n0) / (time.monotonic() - t0)
            pub.wait(timeout=30)
            assert rate <= 10 + 1 + 1.5, rate  # update_rate_hz + 1 early update, + jitter
            assert rate >= 5, rate  # the regular updates still come
        _no_traceback(tmp_path / "node.log")
    finally:
        listener.close()
    sys.stdout.write(f"statuses per second under 1 kHz dithering: {rate:.1f}\n")


def test_a_second_monitor_in_the_namespace_is_said_in_diagnostics(map_file, tmp_path):
    """Item 10. Before: two monitors in /saw1 with different settings, no warning, and
    the latched flutter_status flipped OK/APPROACHING 202 times in 10 s."""
    from diagnostic_msgs.msg import DiagnosticArray

    from disk_flutter_ros.ros import qos

    domain = 45
    env = ros_env(domain, tmp_path / "log")
    listener = Listener(domain)
    listener.subscribe(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
    try:
        with processes() as start:
            start(monitor_args({"map_file": map_file}), env, tmp_path / "n1.log")
            start(
                monitor_args({"map_file": map_file, "monitor.approach_margin_rpm": "55.0"}),
                env,
                tmp_path / "n2.log",
            )
            box = listener.received["/diagnostics"]

            def said() -> list[str]:
                return [
                    st.message
                    for _t, arr in box
                    for st in arr.status
                    if "Another publisher of /saw1/flutter_status" in st.message
                ]

            assert listener.spin_until(lambda: len(said()) >= 2, 40.0), [
                st.message for _t, a in box[-3:] for st in a.status
            ]
            assert "2 publishers (/saw1/flutter_monitor, /saw1/flutter_monitor)" in said()[-1]
            levels = [
                st.level
                for _t, arr in box[-4:]
                for st in arr.status
                if "Another publisher" in st.message
            ]
            assert all(lv[0] >= 1 for lv in levels), levels  # at least WARN
        for log in ("n1.log", "n2.log"):
            _no_traceback(tmp_path / log)
    finally:
        listener.close()


@pytest.mark.parametrize(
    "param",
    [
        "monitor.window_s:=1e6",
        "monitor.window_s:=1e300",
        "monitor.max_sample_rate_hz:=1e12",
        "monitor.max_sample_rate_hz:=5e-324",
        "monitor.probe_timeout_s:=1e300",
    ],
)
def test_absurd_parameters_are_refused_at_start(param, map_file, tmp_path):
    """Item 12 at start-up. Before: accepted, then "internal error (MemoryError: Unable to
    allocate 149 GiB ...)" at every frame, or a ZeroDivisionError."""
    env = ros_env(46, tmp_path / "log")
    env["PYTHONPATH"] = str(REPO)
    run = run_bounded(
        [*CLI, "monitor", "--ros-args", "-p", f"map_file:={map_file}", "-p", param],
        env=env,
        timeout_s=60,
    )
    assert_clean(run)
    assert run.code == 2, run.text[-2000:]
    name = param.split(":=")[0].removeprefix("monitor.")
    lines = [ln for ln in run.err.splitlines() if ln.startswith("disk-flutter monitor: error:")]
    assert len(lines) == 1 and name in lines[0], run.err[-2000:]


def test_absurd_parameters_are_refused_at_run_time(map_file, tmp_path):
    """Item 12 on set: refused with the reason (successful=False), the old value stays."""
    from test_ros_node import _get_params, _set_param

    domain = 46
    env = ros_env(domain, tmp_path / "log")
    listener = _status_listener(domain)
    try:
        with processes() as start:
            start(monitor_args({"map_file": map_file}), env, tmp_path / "node.log")
            listener.wait_for_first("/saw1/flutter_status", 30.0, tmp_path / "node.log")
            node = "/saw1/flutter_monitor"
            for name, value in (
                ("monitor.window_s", 1e6),
                ("monitor.window_s", 1e300),
                ("monitor.max_sample_rate_hz", 1e12),
                ("monitor.max_sample_rate_hz", 5e-324),
                ("monitor.fault_hold_s", 1e300),
            ):
                r = _set_param(listener, node, name, value)
                assert not r.successful, (name, value)
                assert name.removeprefix("monitor.") in r.reason, r.reason
            (w,) = _get_params(listener, node, ["monitor.window_s"])
            assert w.double_value == 2.0
            ok = _set_param(listener, node, "monitor.window_s", 4.0)
            assert ok.successful, ok.reason
        _no_traceback(tmp_path / "node.log")
    finally:
        listener.close()


def test_the_recorder_never_writes_log_time_0_on_sim_time(map_file, tmp_path):
    """Item 2, the recorder's part. Before: `record --ros-args -p use_sim_time:=true`
    logged the latched status (received before the first /clock) at log time 0, and the
    replay of that bag walked 50 years of empty time at 100 % CPU (RSS 156 -> 596 MB)."""
    from builtin_interfaces.msg import Time
    from disk_flutter_msgs.msg import FlutterStatus
    from rosgraph_msgs.msg import Clock

    from disk_flutter_ros.bag import BagReader
    from disk_flutter_ros.ros import qos

    domain = 47
    env = ros_env(domain, tmp_path / "log")
    bag = tmp_path / "sim_time.mcap"
    t0 = 1_700_000_000 * 1_000_000_000
    talker = Listener(domain, "hostile_talker")
    pub_status = talker.node.create_publisher(FlutterStatus, "/saw1/flutter_status", qos.LATCHED)
    pub_clock = talker.node.create_publisher(Clock, "/clock", qos.CLOCK)
    try:
        early = FlutterStatus()
        early.state, early.message = "STALE", "a node on sim time before the first /clock"
        pub_status.publish(early)  # stamp 0, latched: the recorder gets it at once
        with processes() as start:
            rec = start(
                [
                    "-m",
                    "disk_flutter_ros.ros.recorder",
                    "--out",
                    str(bag),
                    "--duration",
                    "6",
                    "--ros-args",
                    "-p",
                    "use_sim_time:=true",
                ],
                env,
                tmp_path / "rec.log",
            )
            talker.spin_until(lambda: pub_status.get_subscription_count() > 0, 20.0)
            talker.spin_until(lambda: False, 1.0)  # the latched status is received at clock 0
            k = 0
            deadline = time.monotonic() + 3.0
            while time.monotonic() < deadline:
                sec, nsec = divmod(t0 + k * 10_000_000, 1_000_000_000)
                pub_clock.publish(Clock(clock=Time(sec=sec, nanosec=nsec)))
                k += 1
                talker.spin_until(lambda: False, 0.01)
            assert talker.spin_until(lambda: rec.poll() is not None, 20.0)
        assert rec.returncode == 0, (tmp_path / "rec.log").read_text()
        msgs = list(BagReader(bag).raw_messages())
        status = [m for m in msgs if m.topic == "/saw1/flutter_status"]
        assert status, [m.topic for m in msgs]
        assert min(m.log_time_ns for m in msgs) > 0
        assert all(m.log_time_ns >= t0 for m in status), [m.log_time_ns for m in status]
        # and the replay of that bag ends at once
        run = run_bounded(
            [*CLI, "replay", str(bag), "--map", str(map_file), "--json"], timeout_s=60
        )
        assert_clean(run)
        assert run.wall_s < 30 and run.max_rss_mb < 600, (run.wall_s, run.max_rss_mb)
    finally:
        talker.close()


def test_recording_into_a_full_disk_stops_cleanly_and_keeps_the_bag(tmp_path):
    """Item 15. Before: two chained OSError tracebacks. The recorder runs with a file size
    limit (RLIMIT_FSIZE, SIGXFSZ ignored: the writes fail with EFBIG, as a full disk fails
    them with ENOSPC, through the same path); it must stop by itself with one line, exit 2,
    and leave a bag that reads without damage and holds what it says."""
    import os
    import resource
    import signal
    import subprocess

    from disk_flutter_ros.bag import BagReader

    domain = 48
    env = ros_env(domain, tmp_path / "log")
    env["PYTHONPATH"] = str(REPO)
    bag = tmp_path / "full.mcap"
    limit = 300_000

    def small_disk() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    with processes() as start:
        pub = start([PUBLISHER, "saw", "/saw1", "--duration", "25"], env, tmp_path / "p.log")
        rec = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "disk_flutter_ros.ros.recorder",
                "--out",
                str(bag),
                "--duration",
                "20",
                "--flush-interval",
                "0.5",
                "--json",
            ],
            env=env,
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=small_disk,
            start_new_session=True,
        )
        try:
            out, err = rec.communicate(timeout=40)
        finally:
            if rec.poll() is None:
                os.killpg(rec.pid, signal.SIGKILL)
        pub.terminate()
    assert "Traceback" not in err, err
    assert rec.returncode == 2, (rec.returncode, err)
    lines = [ln for ln in err.splitlines() if "error" in ln]
    assert len(lines) == 1 and "file size limit reached" in lines[0], err
    assert "recording stopped" in lines[0] and "readable up to byte" in lines[0], lines[0]
    assert bag.stat().st_size <= limit
    reader = BagReader(bag, on_damage="report")
    msgs = list(reader.raw_messages())
    assert reader.damages == [], [str(d) for d in reader.damages]  # ended with data end
    assert len(msgs) > 50
    import json

    printed = json.loads(out.strip().splitlines()[-1])
    assert printed["message_count"] == len(msgs), (printed, len(msgs))


def test_one_sample_frames_are_not_reported_as_thousands_of_lost_frames():
    """Item 17 (pure, no DDS: ros/input_health.py). Before: 1-sample frames 50 ms apart
    at 10 kHz read "4990 probe frames missing (lost on the way)"."""
    from disk_flutter_ros.ros.input_health import InputHealth

    ns, t0 = 1_000_000_000, 1_700_000_000 * 1_000_000_000
    h = InputHealth(ns // 10)
    one = ns // 10_000  # one sample at 10 kHz
    for k in range(10):
        t = t0 + k * 50_000_000
        h.frame("p0", t, one, t + one, 1_000_000)
    status = h.values()["input_status"]
    assert "stamps do not fit the data" in status and "lost on the way" not in status, status
    assert "0.449 s of probe data missing between 10 frames" in status, status
    # a sporadic loss (one gap of 3 frames among 20) is still "dropping data"
    h = InputHealth(ns // 10)
    frame = 50_000_000
    for k in [*range(10), *range(13, 23)]:
        t = t0 + k * frame
        h.frame("p0", t, frame, t + frame, 1_000_000)
    status = h.values()["input_status"]
    assert status.startswith("dropping data: 3 probe frames missing"), status
