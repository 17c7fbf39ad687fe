"""The monitoring node over real DDS, across processes (no mocks of rclpy).

A publisher process sends speed and probe frames through the first flutter zone; this
test process, a separate subscriber, must see WARN then ERROR on /diagnostics and on the
status topic, a safe speed outside the zone, the latched status for a late subscriber,
and STALE within the timeout once the publisher stops.
"""

from __future__ import annotations

import time

import pytest

from rosproc import REPO, Listener, processes, ros_env

DOMAIN = 64
NS = "/saw7"


@pytest.fixture(scope="module")
def map_file(default_map, tmp_path_factory):
    path = tmp_path_factory.mktemp("node") / "map.json"
    default_map.save(path)
    return path


def levels(msgs):
    return [m.status[0].level[0] if isinstance(m.status[0].level, bytes) else m.status[0].level
            for _, m in msgs]


def test_node_warns_then_errors_then_goes_stale(map_file, default_map, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from disk_flutter_msgs.msg import FlutterStatus, SafeSpeed

    from disk_flutter_ros.ros import qos

    env = ros_env(DOMAIN, tmp_path / "log")
    listener = Listener(DOMAIN)
    listener.subscribe(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
    listener.subscribe(FlutterStatus, f"{NS}/flutter_status", qos.LATCHED)
    listener.subscribe(SafeSpeed, f"{NS}/safe_speed", qos.LATCHED)
    zone = next(z for z in default_map.flutter_zones if not z.open_start and not z.open_end)
    try:
        with processes() as start:
            node = start(
                ["-m", "disk_flutter_ros.cli", "monitor", "--ros-args", "-r", f"__ns:={NS}",
                 "-p", f"map_file:={map_file}", "-p", "saw_id:=saw7"],
                env, tmp_path / "node.log",
            )
            status = listener.received[f"{NS}/flutter_status"]
            # The node publishes STALE (no data) at start-up: wait until it is up.
            assert listener.spin_until(lambda: len(status) > 0, 30.0), (
                (tmp_path / "node.log").read_text()
            )
            assert status[0][1].state == "STALE" and status[0][1].level == 3
            pub = start(
                [str(REPO / "tests" / "ros_scenario_publisher.py"), str(map_file), NS],
                env, tmp_path / "pub.log",
            )
            states = lambda: [m.state for _, m in status]  # noqa: E731
            diag = listener.received["/diagnostics"]
            assert listener.spin_until(
                lambda: "FLUTTER" in states() and 2 in levels(diag), 30.0
            ), states()
            t_error = time.monotonic()
            seen = states()
            first_warn = seen.index("APPROACHING")
            first_error = seen.index("FLUTTER")
            assert first_warn < first_error
            assert "OK" in seen[:first_warn]
            lv = levels(diag)
            assert 1 in lv and 2 in lv and lv.index(1) < lv.index(2)
            # The /diagnostics status carries the safe speed, outside the zone.
            err = next(m for _, m in diag if m.status[0].level == b"\x02")
            kv = {v.key: v.value for v in err.status[0].values}
            safe = float(kv["safe_speed_rpm"])
            assert not zone.start_rpm <= safe <= zone.end_rpm
            flutter_msg = next(m for _, m in status if m.state == "FLUTTER")
            assert flutter_msg.saw_id == "saw7"
            assert abs(flutter_msg.dominant_freq_hz - zone.frequency_hz) < 1.0, flutter_msg
            assert flutter_msg.growth_rate_1_s > 0
            safe_msgs = listener.received[f"{NS}/safe_speed"]
            assert safe_msgs, "no safe-speed recommendation"
            last = safe_msgs[-1][1]
            assert not zone.start_rpm <= last.recommended_rpm <= zone.end_rpm
            assert last.reason

            # A late subscriber gets the latched status at once.
            late = Listener(DOMAIN, "late_listener")
            try:
                late.subscribe(FlutterStatus, f"{NS}/flutter_status", qos.LATCHED)
                got = late.received[f"{NS}/flutter_status"]
                assert late.spin_until(lambda: len(got) > 0, 10.0)
                assert got[0][1].state in ("FLUTTER", "LOCKED_IN")
            finally:
                late.close()

            # The publisher stops after its run: STALE within the probe/speed timeout.
            pub.wait(timeout=60)
            t_stop = time.monotonic()
            assert listener.spin_until(lambda: states()[-1] == "STALE", 10.0), states()[-5:]
            t_stale = next(t for t, m in status if m.state == "STALE" and t > t_error)
            assert t_stale - t_stop < 1.0 + 1.0  # timeout 1 s + one update + transport
            assert node.poll() is None, "the node must keep running"
        assert node.returncode == 0, (tmp_path / "node.log").read_text()
    finally:
        listener.close()
