"""Load over real DDS: a 10x burst of probe frames, a stalled node, a slow subscriber.

The node runs at the reference load (4 probes at 20 kHz in 1000-sample frames: 80
frames/s, speed with every frame, updates at 10 Hz, spectrum published), with a slow
subscriber process (this file run as a script) that sleeps 0.5 s in every callback on
the status, safe speed, spectrum and /diagnostics. tests/fault_publisher.py publishes:

1. 5 s at the reference load: the node is never behind by more than one update period
   (``input_max_queue_delay_s`` <= 0.1 s, ``input_status`` without "behind");
2. 10 s at 10x the frame rate (800 frames/s, 200 kHz in 1000-sample frames): the node
   keeps publishing at its rate, its memory is flat during the burst (ring buffers and
   bounded queues), and it accounts for every frame: frames published = frames taken in +
   frames it reports missing (and says "dropping data" if any);
3. the reference load again; the node is stopped (SIGSTOP) for 1 s and let go: it says it
   was behind and dropped data (/diagnostics at least WARN), the status names the gap,
   and it is OK again afterwards.

The node's bookkeeping of late, missing and lost frames is also checked on its own
(``InputHealth``, no processes).

    python tests/test_faults_load.py slow NAMESPACE OUT_JSON [--delay S]
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path

import pytest

DOMAIN = 100
SLOW_DELAY_S = 0.5


# -- the slow subscriber process ---------------------------------------------------------
def slow_subscriber_main(argv: list[str]) -> int:
    import argparse

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from disk_flutter_msgs.msg import FlutterStatus, SafeSpeed, Spectrum
    from rclpy.executors import ExternalShutdownException

    from disk_flutter_ros.ros import qos

    ap = argparse.ArgumentParser()
    ap.add_argument("namespace")
    ap.add_argument("out", type=Path)
    ap.add_argument("--delay", type=float, default=SLOW_DELAY_S)
    a = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("slow_subscriber", namespace=a.namespace)
    counts = {"flutter_status": 0, "safe_speed": 0, "spectrum": 0, "/diagnostics": 0}

    def slow(topic: str):
        def cb(_msg: object) -> None:
            counts[topic] += 1
            time.sleep(a.delay)

        return cb

    node.create_subscription(FlutterStatus, "flutter_status", slow("flutter_status"), qos.LATCHED)
    node.create_subscription(SafeSpeed, "safe_speed", slow("safe_speed"), qos.LATCHED)
    node.create_subscription(Spectrum, "spectrum", slow("spectrum"), qos.SENSOR)
    node.create_subscription(DiagnosticArray, "/diagnostics", slow("/diagnostics"), qos.DIAGNOSTICS)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        a.out.write_text(json.dumps(counts))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# -- the test ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def map_file(default_map, tmp_path_factory):
    path = tmp_path_factory.mktemp("load") / "map.json"
    default_map.save(path)
    return path


def _schedule(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


@pytest.mark.xfail(
    strict=False,
    reason="timing-sensitive: on a loaded 2-core machine the reference-load queue delay can "
    "exceed one update period (0.1 s) before the burst (seen once in CI); known flaky",
)
def test_burst_stall_and_slow_subscriber(map_file, tmp_path):
    from test_faults_support import (
        NS,
        PUBLISHER,
        diagnostics,
        listener_for,
        node_args,
        rss_kb,
        statuses,
        timeline,
        wait_for_status,
    )

    from rosproc import REPO, processes, ros_env

    env = ros_env(DOMAIN, tmp_path / "log")
    listener = listener_for(DOMAIN)
    sched_path = tmp_path / "schedule.json"
    slow_out = tmp_path / "slow.json"
    now = lambda: listener.node.get_clock().now().nanoseconds  # noqa: E731
    period_s = 0.1
    try:
        with processes() as start:
            node_log = tmp_path / "node.log"
            extra = {"publish_spectrum": "true", "monitor.expected_probes": "[p0,p1,p2,p3]"}
            node = start(node_args(map_file, extra), env, node_log)
            wait_for_status(listener, 30.0, node_log)
            slow = start(
                [str(REPO / "tests" / "test_faults_load.py"), "slow", NS, str(slow_out)],
                env,
                tmp_path / "slow.log",
            )
            pub = start(
                [
                    PUBLISHER,
                    NS,
                    "--probes",
                    "p0,p1,p2,p3",
                    "--rate-hz",
                    "20000",
                    "--frame",
                    "1000",
                    "--faults",
                    "burst10x",
                    "--warmup-s",
                    "5",
                    "--bad-s",
                    "10",
                    "--good-s",
                    "7",
                    "--schedule",
                    str(sched_path),
                ],
                env,
                tmp_path / "pub.log",
            )
            rss: dict[str, dict[str, int]] = {}
            t_stop = t_cont = None
            deadline = time.monotonic() + 60.0
            while pub.poll() is None and time.monotonic() < deadline:
                listener.spin_until(lambda: False, 0.2)
                sched = _schedule(sched_path)
                if not sched or not sched["faults"]:
                    rss["before"] = rss_kb(node.pid)
                    continue
                burst = sched["faults"][0]
                t = (now() - burst["start_ns"]) / 1e9
                if "burst_3s" not in rss and t >= 3.0:
                    rss["burst_3s"] = rss_kb(node.pid)
                if "burst_9s" not in rss and t >= 9.5:
                    rss["burst_9s"] = rss_kb(node.pid)
                ended = (burst["end_ns"] - burst["start_ns"]) / 1e9 > 9.5
                t_end = (now() - burst["end_ns"]) / 1e9
                if t_stop is None and ended and t_end >= 3.0:
                    os.killpg(node.pid, signal.SIGSTOP)  # the node stalls for 1 s
                    t_stop = now()
                    time.sleep(1.0)
                    os.killpg(node.pid, signal.SIGCONT)
                    t_cont = now()
            assert pub.wait(timeout=10) == 0, (tmp_path / "pub.log").read_text()
            listener.spin_until(lambda: False, 1.5)  # the last /diagnostics (2 Hz)
            rss["end"] = rss_kb(node.pid)
            assert node.poll() is None, node_log.read_text()
            assert slow.poll() is None, (tmp_path / "slow.log").read_text()
        assert node.returncode == 0, node_log.read_text()
        assert slow.returncode == 0, (tmp_path / "slow.log").read_text()
    finally:
        listener.close()

    sched = _schedule(sched_path)
    assert sched is not None and sched["end_ns"] is not None
    burst = sched["faults"][0]
    b0, b1 = burst["start_ns"], burst["end_ns"]
    assert (b1 - b0) / 1e9 > 9.5
    assert t_stop is not None and t_cont is not None
    sts = statuses(listener)
    diags = diagnostics(listener)
    info = f"rss {rss}\n{timeline(sts, b0)}"

    # 1. Reference load: never behind by more than one update period.
    reference = [
        d for d in diags if b0 - 3_000_000_000 <= d[0] < b0 or b1 + 2_000_000_000 <= d[0] < t_stop
    ]
    assert len(reference) >= 6, info
    for stamp, _lvl, _msg, kv in reference:
        assert float(kv["input_max_queue_delay_s"]) <= period_s, (stamp - b0, kv)
        assert "behind" not in kv["input_status"], (stamp - b0, kv)

    # 2. The burst: the node keeps its update rate, and its memory is flat.
    during = [s for s in sts if b0 <= s.stamp_ns <= b1]
    assert len(during) >= 8 * (b1 - b0) / 1e9, (len(during), info)
    # Flat: the peak (VmHWM) no longer rises after the first 3 s of the burst.
    assert rss["burst_9s"]["VmHWM"] - rss["burst_3s"]["VmHWM"] < 25_000, info
    assert rss["end"]["VmHWM"] - rss["before"]["VmRSS"] < 300_000, info
    assert rss["end"]["VmRSS"] < rss["burst_9s"]["VmRSS"] + 30_000, info
    assert any(s.state == "OK" and b1 < s.stamp_ns < t_stop for s in sts), info

    # Every frame is accounted for: taken in, or reported missing.
    last = diags[-1][3]
    taken, missing = int(last["input_frames"]), int(last["input_missing_frames"])
    published = sched["published"]["probe"]
    assert taken + missing == published, (taken, missing, published, last)
    if missing:
        assert any("dropping data" in d[3]["input_status"] for d in diags), info

    # 3. The stall: behind and dropping data said in /diagnostics, the gap in the status,
    # then OK again.
    after = [d for d in diags if t_cont <= d[0] <= t_cont + 3_000_000_000]
    said = [d for d in after if "behind" in d[3]["input_status"]]
    assert said, [d[3]["input_status"] for d in after]
    assert said[0][1] >= 1 and "Node input: behind" in said[0][2], said[0]
    assert any("dropping data" in d[3]["input_status"] for d in after), after
    assert any(
        s.state != "OK" and "gap" in s.message
        for s in sts
        if t_cont <= s.stamp_ns <= t_cont + 2_000_000_000
    ), timeline(sts, t_cont)
    assert any(s.state == "OK" and s.stamp_ns > t_cont for s in sts), timeline(sts, t_cont)

    # The slow subscriber got messages and held nothing up.
    counts = json.loads(slow_out.read_text())
    assert sum(counts.values()) >= 10, counts
    print(
        f"\nload: frames published {published}, taken {taken}, reported missing {missing}; "
        f"statuses during the burst {len(during)}; RSS kB {rss}; slow subscriber {counts}"
    )


def test_input_health_counts_late_missing_and_lost_frames():
    """The node's input bookkeeping (pure; the DDS test above shows it end to end)."""
    from disk_flutter_ros.ros.node import InputHealth

    ms = 1_000_000
    h = InputHealth(period_ns=100 * ms)
    t = 1_000_000 * ms
    frame = 50 * ms
    for k in range(4):  # in order, taken in 5 ms after their end
        h.frame("p0", t + k * frame, frame, t + (k + 1) * frame + 5 * ms, 2 * ms)
    v = h.values()
    assert v["input_status"] == "ok" and v["input_frames"] == "4"
    assert v["input_missing_frames"] == "0" and v["input_max_lag_s"] == "0.0050"
    h.frame("p0", t + 6 * frame, frame, t + 7 * frame, 250 * ms)  # frames 4, 5 missing; late
    h.frame("p0", t + 5 * frame, frame, t + 7 * frame, 1 * ms)  # late arrival: no new gap
    h.frame("p0", t + 6 * frame, frame, t + 7 * frame, 1 * ms)  # duplicate: none either
    h.frame("p0", t + 7 * frame, frame, t + 8 * frame, 1 * ms)
    h.lost_messages(3)
    v = h.values()
    assert v["input_missing_frames"] == "2" and v["input_late_frames"] == "1", v
    assert v["input_max_queue_delay_s"] == "0.2500" and v["input_lost_messages"] == "3"
    assert "behind: 1 probe frames waited more than 0.1 s" in v["input_status"], v
    assert "dropping data: 2 probe frames missing" in v["input_status"], v
    assert "3 messages lost" in v["input_status"], v
    assert h.values()["input_status"] == "ok"  # a new window; the totals stay
    h.frame("p0", t - 3600 * 1000 * ms, frame, t, None)  # the stream started again
    h.frame("p0", t - 3600 * 1000 * ms + frame, frame, t, None)
    assert h.values()["input_missing_frames"] == "2"
    h.frame("p1", t, None, t, None)  # an impossible rate: counted, nothing else
    h.tick(t, 0.001)
    h.tick(t + 350 * ms, 0.002)  # 3.5 periods: late
    h.tick(t + 10_000 * ms, 0.001, check_late=False)  # sim time: a paused clock is not late
    v = h.values()
    assert v["update_late"] == "1" and "1 updates more than 0.1 s late" in v["input_status"]
    assert v["update_max_time_s"] == "0.0020" and v["input_frames"] == "11"


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "slow":
        sys.exit(slow_subscriber_main(sys.argv[2:]))
    sys.exit("usage: python tests/test_faults_load.py slow NAMESPACE OUT_JSON [--delay S]")
