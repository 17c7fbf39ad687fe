"""The monitoring node over real DDS, across processes (no mocks of rclpy).

A publisher process sends speed and probe frames through the first flutter zone; this
test process, a separate subscriber, must see WARN then ERROR on /diagnostics and on the
status topic, a safe speed outside the zone, the latched status for a late subscriber,
and STALE within the timeout once the publisher stops.

Also: run-time parameter validation (domain 65), and the QoS profiles the node uses come
from the one table in bag/qos.py (an in-process node, domain 63).
"""

from __future__ import annotations

import time

import pytest

from rosproc import REPO, Listener, monitor_args, processes, ros_env

#: ROS 2 processes on timelines: run alone, in make test's serial pass.
pytestmark = pytest.mark.serial

DOMAIN = 64
NS = "/saw7"


@pytest.fixture(scope="module")
def map_file(default_map, tmp_path_factory):
    path = tmp_path_factory.mktemp("node") / "map.json"
    default_map.save(path)
    return path


def logs(seen, *paths):
    """The states seen and the tail of each child's log, for a failure message."""
    tails = [f"--- {p.name}\n" + "\n".join(p.read_text().splitlines()[-30:]) for p in paths]
    return "\n".join([f"states: {seen[-10:]}", *tails])


def levels(msgs):
    return [
        m.status[0].level[0] if isinstance(m.status[0].level, bytes) else m.status[0].level
        for _, m in msgs
    ]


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
                monitor_args({"map_file": map_file, "saw_id": "saw7"}, NS),
                env,
                tmp_path / "node.log",
            )
            status_topic = f"{NS}/flutter_status"
            status = listener.received[status_topic]
            # The node publishes STALE (no data) at start-up: wait until it is up.
            first = listener.wait_for_first(status_topic, 30.0, tmp_path / "node.log")
            assert first.state == "STALE" and first.level == 3
            pub = start(
                [str(REPO / "tests" / "ros_scenario_publisher.py"), str(map_file), NS],
                env,
                tmp_path / "pub.log",
            )
            states = lambda: [s for _, s in listener.states(status_topic)]  # noqa: E731
            diag = listener.received["/diagnostics"]
            flutter_seen = listener.spin_until(
                lambda: "FLUTTER" in states() and 2 in levels(diag), 90.0
            )
            assert flutter_seen, logs(states(), tmp_path / "pub.log", tmp_path / "node.log")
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
            # The identity of the node's map, in /diagnostics and in the status.
            expected_id = default_map.model_sha256[:16]
            assert kv["map_id"] == expected_id
            flutter_msg = next(m for _, m in status if m.state == "FLUTTER")
            assert flutter_msg.saw_id == "saw7"
            assert abs(flutter_msg.dominant_freq_hz - zone.frequency_hz) < 1.0, flutter_msg
            assert flutter_msg.growth_rate_1_s > 0
            assert flutter_msg.map_id == expected_id
            safe_msgs = listener.received[f"{NS}/safe_speed"]
            assert safe_msgs, "no safe-speed recommendation"
            last = safe_msgs[-1][1]
            assert not zone.start_rpm <= last.recommended_rpm <= zone.end_rpm
            assert last.reason

            # A late subscriber gets the latched status at once.
            late = Listener(DOMAIN, "late_listener")
            try:
                late.subscribe(FlutterStatus, status_topic, qos.LATCHED)
                assert late.wait_for_first(status_topic, 10.0).state in ("FLUTTER", "LOCKED_IN")
            finally:
                late.close()

            # The publisher stops after its run: STALE within the probe/speed timeout.
            pub.wait(timeout=60)
            t_stop = time.monotonic()
            assert listener.spin_until(lambda: states()[-1] == "STALE", 10.0), states()[-5:]
            seen_at = listener.states(status_topic)
            t_stale = next(t for t, s in seen_at if s == "STALE" and t > t_error)
            assert t_stale - t_stop < 1.0 + 1.0  # timeout 1 s + one update + transport
            assert node.poll() is None, "the node must keep running"
        assert node.returncode == 0, (tmp_path / "node.log").read_text()
        # State changes are logged at their level: FLUTTER at ERROR, APPROACHING at WARN.
        log = (tmp_path / "node.log").read_text()
        assert any(ln.startswith("[ERROR]") and "FLUTTER" in ln for ln in log.splitlines()), log
        assert any(ln.startswith("[WARN]") and "APPROACHING" in ln for ln in log.splitlines()), log
    finally:
        listener.close()


def _get_params(listener, node_name, names):
    from rcl_interfaces.srv import GetParameters

    cli = listener.node.create_client(GetParameters, f"{node_name}/get_parameters")
    return _call(listener, cli, GetParameters.Request(names=names)).values


def _set_param(listener, node_name, name, value):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter

    cli = listener.node.create_client(SetParameters, f"{node_name}/set_parameters")
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return _call(listener, cli, req).results[0]


def _call(listener, cli, req):
    """A service call; retried, since a request right after discovery can be lost."""
    assert listener.spin_until(lambda: cli.service_is_ready(), 30.0)
    for _ in range(10):
        fut = cli.call_async(req)
        if listener.spin_until(fut.done, 2.0):
            return fut.result()
        cli.remove_pending_request(fut)
    raise AssertionError(f"no reply from {cli.srv_name}")


def test_params_file_and_run_time_parameter_validation(map_file, tmp_path):
    """--params-file is read; a bad run-time value is rejected with a reason, the old value
    stays; a good one is taken."""
    params = tmp_path / "params.yaml"
    text = (REPO / "examples" / "monitor_params.yaml").read_text()
    text = text.replace('map_file: ""', f'map_file: "{map_file}"')
    text = text.replace("approach_margin_rpm: 50.0", "approach_margin_rpm: 55.0")
    params.write_text(text)
    env = ros_env(DOMAIN + 1, tmp_path / "log")
    listener = Listener(DOMAIN + 1)
    try:
        with processes() as start:
            start(
                [
                    "-m",
                    "disk_flutter_ros.cli",
                    "monitor",
                    "--ros-args",
                    "--params-file",
                    str(params),
                    "-r",
                    "__ns:=/saw3",
                ],
                env,
                tmp_path / "node.log",
            )
            node = "/saw3/flutter_monitor"
            (v,) = _get_params(listener, node, ["monitor.approach_margin_rpm"])
            assert v.double_value == 55.0
            bad = _set_param(listener, node, "monitor.window_s", -1.0)
            assert not bad.successful and "window_s" in bad.reason
            (v,) = _get_params(listener, node, ["monitor.window_s"])
            assert v.double_value == 2.0
            ro = _set_param(listener, node, "map_file", "/elsewhere.json")
            assert not ro.successful
            good = _set_param(listener, node, "monitor.approach_margin_rpm", 52.0)
            assert good.successful
            (v,) = _get_params(listener, node, ["monitor.approach_margin_rpm"])
            assert v.double_value == 52.0
    finally:
        listener.close()


def test_qos_profiles_come_from_the_one_table(default_map):
    """ros/qos.py's rclpy profiles are built from bag/qos.py's table (what bags record as
    offered_qos_profiles): every profile, every policy the table sets; the sensor profile
    is rclpy's own; and the node subscribes to the probe frames with the deeper input
    queue (0.5 s of the 10x burst at least, bounded)."""
    import rclpy
    from rclpy.qos import QoSProfile, qos_profile_sensor_data

    from disk_flutter_ros.bag import qos as table
    from disk_flutter_ros.ros import qos
    from disk_flutter_ros.ros.node import MonitorNode
    from disk_flutter_ros.ros.recorder import RECORDED_TOPICS, qos_dict
    from disk_flutter_ros.vocabulary import PROBE_TOPIC

    built = {n: v for n, v in vars(qos).items() if isinstance(v, QoSProfile)}
    assert set(built) == set(table.TABLE)  # no profile written beside the table
    for name, p in built.items():
        got, want = qos_dict(p), getattr(table, name)
        assert {k: got[k] for k in table.POLICIES} == {k: want[k] for k in table.POLICIES}, name
        assert want == table.profile(*table.TABLE[name]), name
    assert qos_profile_sensor_data == qos.SENSOR
    assert table.for_topic("/saw9/probes") == table.PROBES  # bags record the offer
    assert qos.offered("/saw9/probes") == qos.PROBES
    assert qos.subscribed("probes") == qos.PROBE_INPUT
    assert qos.subscribed("/diagnostics") == qos.DIAGNOSTICS
    assert qos.subscribed("/saw9/flutter_status") == qos.LATCHED
    recorded = {t: p for t, _, p in RECORDED_TOPICS}
    assert recorded[PROBE_TOPIC] == qos.PROBE_INPUT
    assert 0.5 * table.BURST_FRAMES_PER_S <= qos.PROBE_INPUT.depth <= 1000

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN - 1)
    try:
        node = MonitorNode(default_map, context=context)
        try:
            subs = {s.topic_name: s.qos_profile for s in node.subscriptions}
            assert subs[f"/saw1/{PROBE_TOPIC}"] == qos.PROBE_INPUT, subs
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_monitor_parameters_declare_the_config_ranges_and_descriptions():
    """The node's monitor.* parameters carry MonitorConfig's own ranges (from its field
    metadata) and descriptions (from its docstring): rclpy refuses an out-of-range value
    before the node sees it; in range, MonitorConfig's check still applies (domain 62)."""
    import rclpy
    from rclpy.parameter import Parameter

    from disk_flutter_ros.monitor.config import descriptions, ranges
    from disk_flutter_ros.ros import params

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=62)
    try:
        node = rclpy.create_node("param_check", context=context)
        params.declare(node)
        desc = node.describe_parameter("monitor.window_s")
        assert desc.description == descriptions()["window_s"] and "Welch" in desc.description
        (fp,) = desc.floating_point_range
        assert (fp.from_value, fp.to_value) == (0.0, 60.0) == (ranges()["window_s"].lo, 60.0)
        assert "(0, 60]" in desc.additional_constraints
        (ir,) = node.describe_parameter("monitor.max_peaks").integer_range
        assert (ir.from_value, ir.to_value) == (1, 1000)
        # no finite upper bound: no range descriptor (inf is allowed)
        assert not node.describe_parameter("monitor.operating_max_rpm").floating_point_range
        (res,) = node.set_parameters([Parameter("monitor.window_s", value=100.0)])
        assert not res.successful and "window_s" in res.reason
        assert node.get_parameter("monitor.window_s").value == 2.0
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
