"""The simulated saw live on ROS (`disk-flutter sim --ros`) with the monitoring node."""

from __future__ import annotations

from rosproc import Listener, monitor_args, processes, ros_env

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
