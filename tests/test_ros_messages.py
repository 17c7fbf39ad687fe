"""disk_flutter_msgs: built, importable, serializable, and carried over real DDS.

Needs the venv set up by ``scripts/setup_ros.sh VENV`` (``make install`` runs it). Nothing here
is skipped: a venv without the messages fails loudly.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

try:
    from disk_flutter_msgs.msg import FlutterStatus, ProbeFrame, SafeSpeed, Spectrum, SpindleSpeed
except ImportError as exc:  # pragma: no cover - the message says how to fix it
    raise ImportError(
        "disk_flutter_msgs is not installed in this Python "
        f"({sys.executable}); run: scripts/setup_ros.sh {sys.prefix}"
    ) from exc

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions

#: ROS 2 processes on timelines: run alone, in make test's serial pass.
pytestmark = pytest.mark.serial


REPO = Path(__file__).resolve().parents[1]
MSG_DIR = REPO / "msg_schemas" / "msg"
MSG_NAMES = ("SpindleSpeed", "ProbeFrame", "FlutterStatus", "SafeSpeed", "Spectrum")
DOMAIN_ID = 61
TOPIC = "/test_ros_messages/probe"
N_SAMPLES = 25_600  # one second at 25.6 kHz: ~100 kB, so DDS has to fragment it


def _samples(n: int) -> list[float]:
    # Exactly representable in float32, so the far side can compare with ==.
    return [((i % 2048) - 1024) * 2.0**-20 for i in range(n)]


def _stamp(msg, sec: int, nanosec: int, frame_id: str) -> None:
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = nanosec
    msg.header.frame_id = frame_id


def _examples() -> list:
    speed = SpindleSpeed(saw_id="saw1", speed_rpm=3456.5)
    _stamp(speed, 10, 1, "saw1")

    frame = ProbeFrame(
        probe_id="p0",
        sample_rate_hz=25_600.0,
        radius_m=0.245,
        angle_rad=1.25,
        samples_m=_samples(512),
    )
    _stamp(frame, 11, 2, "probe_p0")

    status = FlutterStatus(
        saw_id="saw1",
        level=FlutterStatus.ERROR,
        state=FlutterStatus.STATE_LOCKED_IN,
        speed_rpm=3456.5,
        zone="BW(2,0)xRW(3,0)",
        zone_start_rpm=3400.0,
        zone_end_rpm=3520.0,
        distance_to_zone_rpm=0.0,
        dominant_freq_hz=87.5,
        matched_line="BW(2,0)",
        matched_line_freq_hz=86.9,
        growth_rate_1_s=0.75,
        amplitude_m=3.5e-4,
        locked_in=True,
        message="locked-in flutter at 87.5 Hz",
    )
    _stamp(status, 12, 3, "saw1")

    safe = SafeSpeed(
        saw_id="saw1",
        recommended_rpm=3300.0,
        window_start_rpm=2900.0,
        window_end_rpm=3380.0,
        margin_rpm=80.0,
        direction=SafeSpeed.BELOW,
        stop_recommended=False,
        reason="leave zone BW(2,0)xRW(3,0) downwards",
    )
    _stamp(safe, 13, 4, "saw1")

    spectrum = Spectrum(
        probe_id="p0",
        speed_rpm=3456.5,
        freq_resolution_hz=0.5,
        freq_hz=[0.5 * i for i in range(64)],
        amplitude_m=_samples(64),
    )
    _stamp(spectrum, 14, 5, "probe_p0")
    return [speed, frame, status, safe, spectrum]


@pytest.mark.parametrize("msg", _examples(), ids=lambda m: type(m).__name__)
def test_serialization_round_trip(msg) -> None:
    data = serialize_message(msg)
    assert isinstance(data, bytes)
    assert len(data) > 0
    back = deserialize_message(data, type(msg))
    assert back == msg


def test_constants() -> None:
    assert (FlutterStatus.OK, FlutterStatus.WARN, FlutterStatus.ERROR, FlutterStatus.STALE) == (
        0,
        1,
        2,
        3,
    )
    states = {
        FlutterStatus.STATE_OK,
        FlutterStatus.STATE_APPROACHING,
        FlutterStatus.STATE_FLUTTER,
        FlutterStatus.STATE_LOCKED_IN,
        FlutterStatus.STATE_RESONANCE,
        FlutterStatus.STATE_STALE,
        FlutterStatus.STATE_SENSOR_FAULT,
    }
    assert states == {
        "OK",
        "APPROACHING",
        "FLUTTER",
        "LOCKED_IN",
        "RESONANCE",
        "STALE",
        "SENSOR_FAULT",
    }
    assert (SafeSpeed.BELOW, SafeSpeed.STAY, SafeSpeed.ABOVE) == (-1, 0, 1)


def test_lookup_by_type_name() -> None:
    # What rosidl_runtime_py.utilities.get_message does (that package has no wheel).
    for name in MSG_NAMES:
        pkg, kind, cls = f"disk_flutter_msgs/msg/{name}".split("/")
        msg_type = getattr(importlib.import_module(f"{pkg}.{kind}"), cls)
        assert msg_type.__name__ == name
        assert deserialize_message(serialize_message(msg_type()), msg_type) == msg_type()


def test_installed_definitions_match_repo() -> None:
    # A stale build (msg_schemas/ edited, setup not rerun) shows up here.
    installed = Path(sys.prefix) / "share" / "disk_flutter_msgs" / "msg"
    repo_msgs = sorted(p.name for p in MSG_DIR.glob("*.msg"))
    assert repo_msgs == sorted(f"{n}.msg" for n in MSG_NAMES)
    for name in repo_msgs:
        assert (installed / name).read_text() == (MSG_DIR / name).read_text(), name


SUBSCRIBER = textwrap.dedent(
    """
    import json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from disk_flutter_msgs.msg import ProbeFrame

    rclpy.init()
    node = rclpy.create_node("test_ros_messages_sub")
    got = []
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(ProbeFrame, sys.argv[1], got.append, qos)
    deadline = time.monotonic() + float(sys.argv[2])
    while not got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    if got:
        m = got[0]
        out = open(sys.argv[3], "w")
        json.dump({
            "sec": m.header.stamp.sec, "nanosec": m.header.stamp.nanosec,
            "frame_id": m.header.frame_id, "probe_id": m.probe_id,
            "sample_rate_hz": m.sample_rate_hz, "radius_m": m.radius_m,
            "angle_rad": m.angle_rad, "samples_m": list(m.samples_m),
        }, out)
        out.close()
    node.destroy_node()
    rclpy.shutdown()
    sys.exit(0 if got else 3)
    """
)


def _ros_env(tmp_path: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(DOMAIN_ID)
    env["ROS_LOG_DIR"] = str(tmp_path / "ros_log")
    env.pop("ROS_STATIC_PEERS", None)
    if env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        env.pop("RMW_IMPLEMENTATION")
    return env


def test_probe_frame_pub_sub_across_processes(tmp_path: Path, monkeypatch) -> None:
    env = _ros_env(tmp_path)
    for key in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "ROS_LOG_DIR"):
        monkeypatch.setenv(key, env[key])
    if "RMW_IMPLEMENTATION" not in env:
        monkeypatch.delenv("RMW_IMPLEMENTATION", raising=False)

    sent = ProbeFrame(
        probe_id="p3",
        sample_rate_hz=25_600.0,
        radius_m=0.3,
        angle_rad=-0.5,
        samples_m=_samples(N_SAMPLES),
    )
    _stamp(sent, 1_700_000_000, 123_456_789, "probe_p3")

    timeout_s = 30.0
    result_path = tmp_path / "received.json"
    log_path = tmp_path / "subscriber.log"
    with log_path.open("w") as log:
        sub = subprocess.Popen(
            [sys.executable, "-c", SUBSCRIBER, TOPIC, str(timeout_s), str(result_path)],
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
        )
    context = Context()
    node = None
    executor = None
    try:
        rclpy.init(
            context=context,
            domain_id=DOMAIN_ID,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        node = rclpy.create_node("test_ros_messages_pub", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher(ProbeFrame, TOPIC, qos)

        # Keep publishing until the subscriber has one frame and exits (or time runs out):
        # no race with discovery.
        deadline = time.monotonic() + timeout_s + 5.0
        while sub.poll() is None and time.monotonic() < deadline:
            pub.publish(sent)
            executor.spin_once(timeout_sec=0.1)
        sub.wait(timeout=10.0)
    finally:
        if sub.poll() is None:
            sub.terminate()
            try:
                sub.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                sub.kill()
                sub.wait(timeout=5.0)
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        context.try_shutdown()

    assert sub.returncode == 0, (
        f"subscriber rc={sub.returncode}, output:\n{log_path.read_text()[-4000:]}"
    )
    got = json.loads(result_path.read_text())
    assert got == {
        "sec": 1_700_000_000,
        "nanosec": 123_456_789,
        "frame_id": "probe_p3",
        "probe_id": "p3",
        "sample_rate_hz": 25_600.0,
        "radius_m": 0.3,
        "angle_rad": -0.5,
        "samples_m": _samples(N_SAMPLES),
    }
