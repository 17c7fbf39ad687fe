"""The simulated saw live on ROS (`disk-flutter sim --ros`) with the monitoring node."""

from __future__ import annotations

import time

import pytest

from rosproc import Listener, monitor_args, processes, ros_env

#: ROS 2 processes on timelines: run alone, in make test's serial pass.
pytestmark = pytest.mark.serial

DOMAIN = 66


def _states(listener, topic):
    return [m.state for _, m in listener.received[topic]]


def test_monitor_and_sim_work_together_with_no_arguments(tmp_path):
    """Same default topics and the same embedded default disk: nothing to configure."""
    from disk_flutter_msgs.msg import FlutterStatus

    from disk_flutter_ros.ros import qos

    env = ros_env(DOMAIN, tmp_path / "log")
    listener = Listener(DOMAIN)
    topic = "/saw1/flutter_status"
    listener.subscribe(FlutterStatus, topic, qos.LATCHED)
    try:
        with processes() as start:
            node = start(["-m", "disk_flutter_ros.cli", "monitor"], env, tmp_path / "node.log")
            assert listener.spin_until(lambda: bool(_states(listener, topic)), 60.0)
            sim = start(
                ["-m", "disk_flutter_ros.cli", "sim", "--ros", "--scenario", "steady-stable"],
                env,
                tmp_path / "sim.log",
            )
            assert listener.spin_until(lambda: "OK" in _states(listener, topic), 40.0), (
                _states(listener, topic)[-3:],
                (tmp_path / "sim.log").read_text()[-2000:],
            )
            ok = next(m for _, m in listener.received[topic] if m.state == "OK")
            assert ok.level == 0 and ok.saw_id == "saw1" and ok.speed_rpm > 0
            sim.wait(timeout=60)
            assert sim.returncode == 0, (tmp_path / "sim.log").read_text()
            assert listener.spin_until(lambda: _states(listener, topic)[-1] == "STALE", 10.0)
            assert node.poll() is None
    finally:
        listener.close()


def test_sim_faster_than_real_time_with_clock_and_use_sim_time(tmp_path):
    """--speedup 3 publishes /clock; the node on use_sim_time sees the run-up's flutter."""
    from disk_flutter_msgs.msg import FlutterStatus

    from disk_flutter_ros.ros import qos

    env = ros_env(DOMAIN + 1, tmp_path / "log")
    listener = Listener(DOMAIN + 1)
    topic = "/saw2/flutter_status"
    listener.subscribe(FlutterStatus, topic, qos.LATCHED)
    try:
        with processes() as start:
            start(
                monitor_args({"use_sim_time": "true"}, "/saw2"),
                env,
                tmp_path / "node.log",
            )
            assert listener.spin_until(lambda: bool(_states(listener, topic)), 60.0)
            start(
                [
                    "-m",
                    "disk_flutter_ros.cli",
                    "sim",
                    "--ros",
                    "--speedup",
                    "3",
                    "--namespace",
                    "/saw2",
                    "--scenario",
                    "runup-through-zone",
                    "--wait-for-subscribers",
                    "1",
                ],
                env,
                tmp_path / "sim.log",
            )
            assert listener.spin_until(lambda: "FLUTTER" in _states(listener, topic), 40.0), (
                _states(listener, topic)[-3:]
            )
            seen = _states(listener, topic)
            story = [(m.state, m.message[:120]) for _, m in listener.received[topic]]
            assert "APPROACHING" in seen, story
            assert seen.index("APPROACHING") < seen.index("FLUTTER"), story
    finally:
        listener.close()


def test_default_and_sensor_qos_subscribers_both_receive_the_simulated_saw(tmp_path):
    """REP 2003: the simulated saw is a sensor driver and publishes reliable, so a plain
    subscriber with rclpy's default (reliable) QoS and one with sensor-data QoS (best
    effort) both get its speed and probe frames."""
    from disk_flutter_msgs.msg import ProbeFrame, SpindleSpeed
    from rclpy.qos import QoSProfile, qos_profile_sensor_data

    domain = DOMAIN + 2
    env = ros_env(domain, tmp_path / "log")
    plain, sensor = Listener(domain, "plain_listener"), Listener(domain, "sensor_listener")
    topics = {"/saw3/spindle_speed": SpindleSpeed, "/saw3/probes": ProbeFrame}
    for topic, typ in topics.items():
        plain.subscribe(typ, topic, QoSProfile(depth=10))
        sensor.subscribe(typ, topic, qos_profile_sensor_data)
    try:
        with processes() as start:
            sim = start(
                [
                    *("-m", "disk_flutter_ros.cli", "sim", "--ros", "--namespace", "/saw3"),
                    *("--profile", "hold 1000 3s", "--probes", "1", "--speedup", "2"),
                    *("--wait-for-subscribers", "2"),
                ],
                env,
                tmp_path / "sim.log",
            )
            deadline = time.monotonic() + 60
            while sim.poll() is None and time.monotonic() < deadline:
                plain.spin_until(lambda: False, 0.05)
                sensor.spin_until(lambda: False, 0.05)
            assert sim.returncode == 0, (tmp_path / "sim.log").read_text()[-2000:]
            for listener in (plain, sensor):
                listener.spin_until(lambda: False, 0.5)
        for listener in (plain, sensor):
            got = {t: len(listener.received.get(t, [])) for t in topics}
            assert got["/saw3/spindle_speed"] > 20 and got["/saw3/probes"] > 5, got
    finally:
        plain.close()
        sensor.close()
