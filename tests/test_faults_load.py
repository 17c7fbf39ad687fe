"""Load over real DDS: a 10x burst of probe frames, a stalled node, a slow subscriber.

The node runs at the reference load (4 probes at 20 kHz in 1000-sample frames: 80
frames/s, speed with every frame, updates at 10 Hz, spectrum published), with a slow
subscriber process (this file run as a script) that sleeps 0.5 s in every callback on
the status, safe speed, spectrum and /diagnostics. tests/fault_publisher.py publishes:

1. 6 s at the reference load: after the first 2 s (the node's warm-up), the node is
   never behind by more than one update period in any /diagnostics window
   (``input_max_queue_delay_s`` <= 0.1 s, no frame waiting longer in the input queue,
   at most one late timer tick in all those windows: a hiccup of the machine);
2. 10 s at 10x the frame rate (800 frames/s, 200 kHz in 1000-sample frames): the node
   keeps publishing at its rate, its memory is flat during the burst (ring buffers and
   bounded queues), and it drops nothing: its input queue (500 frames, 0.625 s of the
   burst) holds what arrives while an update runs;
3. the reference load again; the node is stopped (SIGSTOP) for 3 s and let go: frames
   are lost meanwhile, and it says it was behind and dropped data (/diagnostics at
   least WARN), the status names the gap, and it is OK again afterwards. Every frame is
   accounted for: frames published = frames taken in + frames it reports missing.

The node's bookkeeping of late, missing and lost frames is also checked on its own
(``InputHealth``, no processes).

    python tests/test_faults_load.py slow NAMESPACE OUT_JSON [--delay S]
"""

from __future__ import annotations

import json
import os
import re
import signal
import sys
import time
from pathlib import Path

import pytest

#: ROS 2 processes on timelines: run alone, in make test's serial pass.
pytestmark = pytest.mark.serial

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


#: The publisher's phases: reference load, the 10x burst, reference load again (with the
#: stall in it), in seconds.
WARMUP_S, BURST_S = 6.0, 10.0
#: The first seconds of data are the node's warm-up (its first update with data takes
#: about 0.3 s: first spectra, first map queries): the reference-load bound applies from
#: then on, until the burst.
WARMUP_IGNORED_S = 2.0
#: The stall (SIGSTOP): a node stopped for 1 s loses nothing (the middleware and the
#: node's input queue hold the 80 frames); stopped for seconds it does: the middleware
#: gives up on a reader that does not respond (Fast DDS's shared-memory transport
#: discards what it cannot deliver), and the node must say so. Shorter than the stamp gap
#: that InputHealth still counts as missing frames (5 s), so every frame is accounted for.
STALL_S = 3.0
BURST_FRAMES_PER_S = 800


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

    from disk_flutter_ros.bag import qos as qos_table

    from rosproc import REPO, processes, ros_env

    # The input queue holds 0.5 s of the burst (the node's slowest update, ~70 ms, and
    # scheduling hiccups) and is bounded: about 2 MB of 1000-sample frames.
    assert qos_table.PROBE_INPUT["depth"] >= 0.5 * BURST_FRAMES_PER_S
    assert qos_table.PROBE_INPUT["depth"] * 1000 * 4 < 4_000_000
    env = ros_env(DOMAIN, tmp_path / "log")
    listener = listener_for(DOMAIN)
    sched_path = tmp_path / "schedule.json"
    slow_out = tmp_path / "slow.json"
    now = lambda: listener.node.get_clock().now().nanoseconds  # noqa: E731
    period_s = 0.1
    good_s = 3.0 + STALL_S + 5.0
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
                    str(WARMUP_S),
                    "--bad-s",
                    str(BURST_S),
                    "--good-s",
                    str(good_s),
                    "--schedule",
                    str(sched_path),
                ],
                env,
                tmp_path / "pub.log",
            )
            rss: dict[str, dict[str, int]] = {}
            t_stop = t_cont = None
            deadline = time.monotonic() + 90.0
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
                if "burst_9s" not in rss and t >= BURST_S - 0.5:
                    rss["burst_9s"] = rss_kb(node.pid)
                ended = (burst["end_ns"] - burst["start_ns"]) / 1e9 > BURST_S - 0.5
                t_end = (now() - burst["end_ns"]) / 1e9
                if t_stop is None and ended and t_end >= 3.0:
                    os.killpg(node.pid, signal.SIGSTOP)  # the node stalls
                    t_stop = now()
                    time.sleep(STALL_S)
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
    assert (b1 - b0) / 1e9 > BURST_S - 0.5
    assert t_stop is not None and t_cont is not None
    sts = statuses(listener)
    diags = diagnostics(listener)
    # Kept with the test's temporary files, for a look at a failure: every window's values.
    (tmp_path / "diagnostics.json").write_text(
        json.dumps({"burst": [b0, b1], "stall": [t_stop, t_cont], "rss": rss, "diags": diags})
    )
    info = f"rss {rss}\n{timeline(sts, b0)}"

    def window(d: tuple) -> str:
        return f"{(d[0] - b0) / 1e9:+.1f} s: {d[3]}"

    # 1. Reference load, after the warm-up: never behind by more than one update period,
    # in any /diagnostics window (the worst frame of each).
    w0 = b0 - round((WARMUP_S - WARMUP_IGNORED_S) * 1e9)
    reference = [d for d in diags if w0 <= d[0] < b0 or b1 + 2_000_000_000 <= d[0] < t_stop]
    assert len(reference) >= 8, info
    queue_delays = sorted(float(d[3]["input_max_queue_delay_s"]) for d in reference)
    for d in reference:
        assert float(d[3]["input_max_queue_delay_s"]) <= period_s, window(d)
        assert "waited more than" not in d[3]["input_status"], window(d)
    # A late timer tick is the node behind only if it repeats: one isolated tick is a
    # hiccup of the whole machine (CI once showed a window with 1 late tick, a 0.31 s
    # stamp-to-arrival lag, 7 ms queue delay and 7 ms updates: the frames were late
    # before they reached the node, and its own work was not).
    late_ticks = [
        re.search(r"behind: (\d+) updates more than", d[3]["input_status"]) for d in reference
    ]
    assert sum(int(m.group(1)) for m in late_ticks if m) <= 1, [
        window(d) for d, m in zip(reference, late_ticks, strict=True) if m
    ]

    # 2. The burst: the node keeps its update rate, its memory is flat, and it drops
    # nothing (its input queue holds the frames that arrive during an update).
    during = [s for s in sts if b0 <= s.stamp_ns <= b1]
    assert len(during) >= 8 * (b1 - b0) / 1e9, (len(during), info)
    # Flat: the peak (VmHWM) no longer rises after the first 3 s of the burst.
    assert rss["burst_9s"]["VmHWM"] - rss["burst_3s"]["VmHWM"] < 25_000, info
    assert rss["end"]["VmHWM"] - rss["before"]["VmRSS"] < 300_000, info
    assert rss["end"]["VmRSS"] < rss["burst_9s"]["VmRSS"] + 30_000, info
    assert any(s.state == "OK" and b1 < s.stamp_ns < t_stop for s in sts), info
    before_stall = [d for d in diags if d[0] < t_stop]
    burst_missing = int(before_stall[-1][3]["input_missing_frames"])
    assert burst_missing == 0, [window(d) for d in before_stall if d[0] >= b0]
    assert not any("dropping data" in d[3]["input_status"] for d in before_stall), info
    burst_queue = max(float(d[3]["input_max_queue_delay_s"]) for d in diags if b0 <= d[0] <= b1)

    # Every frame is accounted for: taken in, or reported missing.
    last = diags[-1][3]
    taken, missing = int(last["input_frames"]), int(last["input_missing_frames"])
    published = sched["published"]["probe"]
    assert taken + missing == published, (taken, missing, published, last)

    # 3. The stall: behind and dropping data said in /diagnostics, the gap in the status,
    # then OK again.
    assert missing > 0, last  # the stall did lose frames (see STALL_S)
    after = [d for d in diags if t_cont <= d[0] <= t_cont + 3_000_000_000]
    said = [d for d in after if "behind" in d[3]["input_status"]]
    assert said, [d[3]["input_status"] for d in after]
    assert said[0][1] >= 1 and "Node input: behind" in said[0][2], said[0]
    dropping = [d for d in after if "dropping data" in d[3]["input_status"]]
    assert dropping and all(d[1] >= 1 for d in dropping), after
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
        f"\nload: reference-load worst queue delay per window: median "
        f"{1e3 * queue_delays[len(queue_delays) // 2]:.1f} ms, max {1e3 * queue_delays[-1]:.1f} ms"
        f" ({len(reference)} windows); burst: frames missing {burst_missing}, worst queue "
        f"delay {1e3 * burst_queue:.0f} ms, statuses {len(during)}; after the {STALL_S:g} s "
        f"stall: frames published {published}, taken {taken}, reported missing {missing}; "
        f"RSS kB {rss}; slow subscriber {counts}"
    )


def test_input_health_counts_late_missing_and_lost_frames():
    """The node's input bookkeeping (pure; the DDS test above shows it end to end)."""
    from disk_flutter_ros.ros.input_health import InputHealth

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
