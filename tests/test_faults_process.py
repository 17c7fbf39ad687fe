"""Process faults over real DDS: publishers dying and coming back, the node killed and
restarted, bad map files and parameters at start-up.

- The probe publisher, then the speed publisher, is killed with SIGKILL: the node goes
  STALE naming the silent stream within the timeout, stays up, and is OK again once a new
  publisher process sends good data.
- The node is killed with SIGKILL and started again: it reloads the map, publishes STALE
  first (no data is never OK), then OK; a subscriber that joins later gets the latched
  status at once.
- Missing, corrupt, truncated, other-schema-version, tampered and other-disk map files, and
  a parameter of the wrong type: the node exits with code 2 and one clear line on stderr,
  without a traceback, instead of running on a map it cannot trust.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from test_faults_support import (
    NS,
    PUBLISHER,
    STATUS_TOPIC,
    kill_group,
    listener_for,
    node_args,
    statuses,
    timeline,
    wait_for_state,
    wait_for_status,
)

from rosproc import REPO, Listener, processes, ros_env

#: ROS 2 processes on timelines: run alone, in make test's serial pass.
pytestmark = pytest.mark.serial


DOMAIN_PUBLISHERS = 97
DOMAIN_RESTART = 98
DOMAIN_START = 99


@pytest.fixture(scope="module")
def map_file(default_map, tmp_path_factory):
    path = tmp_path_factory.mktemp("process_faults") / "map.json"
    default_map.save(path)
    return path


def _now_ns(listener: Listener) -> int:
    return listener.node.get_clock().now().nanoseconds


def test_probe_and_speed_publishers_die_and_come_back(map_file, tmp_path):
    env = ros_env(DOMAIN_PUBLISHERS, tmp_path / "log")
    listener = listener_for(DOMAIN_PUBLISHERS)
    probes_only = [PUBLISHER, NS, "--no-speed"]
    speed_only = [PUBLISHER, NS, "--no-probes"]
    try:
        with processes() as start:
            node_log = tmp_path / "node.log"
            node = start(node_args(map_file), env, node_log)
            wait_for_status(listener, 30.0, node_log)
            probes = start(probes_only, env, tmp_path / "probes1.log")
            speed = start(speed_only, env, tmp_path / "speed1.log")
            assert wait_for_state(listener, "OK", 15.0), timeline(statuses(listener), 0)
            for victim, words, restart_args in (
                ("probes", "probe p", probes_only),
                ("speed", "speed: no data", speed_only),
            ):
                proc = probes if victim == "probes" else speed
                kill_group(proc)
                t_kill = _now_ns(listener)
                # STALE within the 1 s timeout + one update + transport, naming the stream.
                assert wait_for_state(listener, "STALE", 3.0, t_kill), timeline(
                    statuses(listener), t_kill
                )
                stale = next(
                    s for s in statuses(listener) if s.stamp_ns > t_kill and s.state == "STALE"
                )
                assert (stale.stamp_ns - t_kill) / 1e9 < 2.0, stale
                assert words in stale.message, stale
                listener.spin_until(lambda: False, 1.0)  # stays not-OK while it is gone
                gone = [s for s in statuses(listener) if s.stamp_ns > stale.stamp_ns]
                assert gone and all(s.state != "OK" for s in gone), gone
                assert node.poll() is None, node_log.read_text()
                again = start(restart_args, env, tmp_path / f"{victim}2.log")
                t_back = _now_ns(listener)
                if victim == "probes":
                    probes = again
                else:
                    speed = again
                assert wait_for_state(listener, "OK", 10.0, t_back), timeline(
                    statuses(listener), t_back
                )
            assert node.poll() is None
        assert node.returncode == 0, node_log.read_text()
    finally:
        listener.close()


def test_node_killed_and_restarted_reloads_the_map_and_relatches(map_file, default_map, tmp_path):
    from disk_flutter_msgs.msg import FlutterStatus

    from disk_flutter_ros.ros import qos

    env = ros_env(DOMAIN_RESTART, tmp_path / "log")
    listener = listener_for(DOMAIN_RESTART)
    try:
        with processes() as start:
            log1 = tmp_path / "node1.log"
            node = start(node_args(map_file), env, log1)
            wait_for_status(listener, 30.0, log1)
            start([PUBLISHER, NS], env, tmp_path / "pub.log")
            # generous: on a loaded machine the publisher's start-up alone takes seconds
            assert wait_for_state(listener, "OK", 60.0), (
                timeline(statuses(listener), 0) + "\n" + (tmp_path / "pub.log").read_text()
            )
            kill_group(node)  # SIGKILL: no clean shutdown
            assert node.returncode == -signal.SIGKILL
            t_kill = _now_ns(listener)
            listener.spin_until(lambda: False, 1.0)
            assert not [s for s in statuses(listener) if s.stamp_ns > t_kill + 200_000_000]

            log2 = tmp_path / "node2.log"
            node2 = start(node_args(map_file), env, log2)
            assert wait_for_state(listener, "OK", 60.0, t_kill), (
                timeline(statuses(listener), t_kill) + "\n" + log2.read_text()
            )
            # A subscriber that joins now gets the restarted node's latched status at once.
            late = Listener(DOMAIN_RESTART, "late_listener")
            try:
                late.subscribe(FlutterStatus, STATUS_TOPIC, qos.LATCHED)
                got = late.received[STATUS_TOPIC]
                assert late.spin_until(lambda: len(got) > 0, 10.0)
                assert got[0][1].state == "OK" and got[0][1].saw_id == "saw1"
            finally:
                late.close()
            assert node2.poll() is None, log2.read_text()
        assert node2.returncode == 0, log2.read_text()
        # The map was loaded again, and the first state was NO DATA (never OK without data).
        # The node logs every change of state (read once it has exited: the log is
        # buffered); the listener, rediscovering the node, may get only the newest of its
        # latched statuses.
        text = log2.read_text()
        zones = f"{len(default_map.zones)} zones"
        assert f"monitoring {default_map.model.name!r}: {zones}" in text, text
        states = [ln for ln in text.splitlines() if "flutter_monitor]: " in ln][1:]
        assert states and "NO DATA" in states[0], text
        assert any("OK at" in ln for ln in states), text
    finally:
        listener.close()


def _start_node(env, *params: str) -> subprocess.CompletedProcess[str]:
    args = [sys.executable, "-m", "disk_flutter_ros.cli", "monitor", "--ros-args"]
    for p in params:
        args += ["-p", p]
    proc = subprocess.Popen(
        args,
        env=env,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        raise AssertionError(f"the node did not exit on a bad start-up: {err}") from None
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


def test_bad_map_files_and_parameters_refuse_to_start(default_map, tmp_path):
    env = ros_env(DOMAIN_START, tmp_path / "log")
    good = tmp_path / "map.json"
    default_map.save(good)
    text = good.read_text()
    d = json.loads(text)
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text("{not json")
    truncated = tmp_path / "truncated.json"
    truncated.write_text(text[: len(text) // 2])
    v99 = tmp_path / "v99.json"
    v99.write_text(json.dumps({**d, "schema_version": 99}))
    tampered = tmp_path / "tampered.json"
    d2 = json.loads(text)
    d2["disk"]["geometry"]["thickness_m"] *= 1.1
    tampered.write_text(json.dumps(d2))
    not_a_map = tmp_path / "list.json"
    not_a_map.write_text("[1, 2, 3]")
    other_disk = REPO / "examples" / "disk_3_guides.toml"
    cases = [
        ([f"map_file:={tmp_path / 'missing.json'}"], ["missing.json", "cannot read map file"]),
        ([f"map_file:={corrupt}"], [str(corrupt), "not valid JSON"]),
        ([f"map_file:={truncated}"], [str(truncated), "not valid JSON"]),
        ([f"map_file:={v99}"], [str(v99), "schema_version = 99"]),
        ([f"map_file:={tampered}"], [str(tampered), "model_sha256 does not match"]),
        ([f"map_file:={not_a_map}"], [str(not_a_map), "not a JSON object"]),
        (
            [f"map_file:={good}", f"disk_file:={other_disk}"],
            ["made for another disk", "refusing to run"],
        ),
        (["update_rate_hz:=10"], ["parameter", "update_rate_hz", "INTEGER"]),
        (["update_rate_hz:=1000.0"], ["parameter", "update_rate_hz", "out of range"]),
        # out of the declared range (rclpy refuses it), and in it but invalid (MonitorConfig)
        ([f"map_file:={good}", "monitor.window_s:=-1.0"], ["monitor.window_s", "out of range"]),
        ([f"map_file:={good}", "monitor.window_s:=0.0"], ["window_s = 0.0", "(0, 60]"]),
    ]
    for params, words in cases:
        t0 = time.monotonic()
        r = _start_node(env, *params)
        assert r.returncode == 2, (params, r.returncode, r.stderr)
        assert "Traceback" not in r.stderr, (params, r.stderr)
        err = [ln for ln in r.stderr.splitlines() if ln.startswith("disk-flutter monitor:")]
        assert len(err) == 1, (params, r.stderr)
        for w in words:
            assert w in err[0], (params, w, err[0])
        assert time.monotonic() - t0 < 20.0, params  # refused at once, not after a map build
