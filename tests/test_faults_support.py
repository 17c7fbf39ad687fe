"""Helpers for the fault-injection tests over real DDS (tests/test_faults_*.py).

No tests live here. A node process is started with fast de-escalation settings so that
each fault, and the recovery after it, take a few seconds; the status it publishes is
collected by a Listener in the test process and checked against the schedule that
tests/fault_publisher.py writes (the ROS-clock times of each bad phase).

ROS domains of the fault tests (one per test that starts processes): 92-101.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fault_publisher import FAULTS

from rosproc import REPO, Listener, monitor_args

NS = "/saw1"
STATUS_TOPIC = f"{NS}/flutter_status"
DIAG_TOPIC = "/diagnostics"
PUBLISHER = str(REPO / "tests" / "fault_publisher.py")

#: Monitor settings for quick faults and recoveries: a 0.5 s fault hold and dwell, a 1 s
#: spectrum window of 0.5 s segments; probes p0 and p1 expected.
FAST = {
    "monitor.min_dwell_s": "0.5",
    "monitor.fault_hold_s": "0.5",
    "monitor.window_s": "1.0",
    "monitor.segment_s": "0.5",
    "monitor.expected_probes": "[p0,p1]",
}


def node_args(map_file: Path, extra: dict[str, str] | None = None, fast: bool = True) -> list[str]:
    return monitor_args({"map_file": map_file, **(FAST if fast else {}), **(extra or {})}, NS)


def listener_for(domain: int) -> Listener:
    from diagnostic_msgs.msg import DiagnosticArray
    from disk_flutter_msgs.msg import FlutterStatus

    from disk_flutter_ros.ros import qos

    listener = Listener(domain)
    listener.subscribe(FlutterStatus, STATUS_TOPIC, qos.LATCHED)
    listener.subscribe(DiagnosticArray, DIAG_TOPIC, qos.DIAGNOSTICS)
    return listener


def stamp_of(msg: Any) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


@dataclass(frozen=True)
class Status:
    stamp_ns: int
    state: str
    message: str


def statuses(listener: Listener) -> list[Status]:
    return [
        Status(stamp_of(m), m.state, m.message) for _, m in listener.received.get(STATUS_TOPIC, [])
    ]


def diagnostics(listener: Listener) -> list[tuple[int, int, str, dict[str, str]]]:
    """(stamp ns, level, message, key/values) of every /diagnostics received."""
    out = []
    for _, m in listener.received.get(DIAG_TOPIC, []):
        st = m.status[0]
        level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
        out.append((stamp_of(m), level, st.message, {v.key: v.value for v in st.values}))
    return out


def wait_for_status(listener: Listener, timeout_s: float, log: Path) -> None:
    """Until the node's first (latched) status arrives: the node is up."""
    listener.wait_for_first(STATUS_TOPIC, timeout_s, log)


def wait_for_state(listener: Listener, state: str, timeout_s: float, after_ns: int = 0) -> bool:
    return listener.spin_until(
        lambda: any(s.state == state and s.stamp_ns > after_ns for s in statuses(listener)),
        timeout_s,
    )


def read_schedule(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text())


def timeline(sts: list[Status], t0: int) -> str:
    """The state changes, for assertion messages."""
    out, last = [], None
    for s in sts:
        if s.state != last:
            out.append(f"{(s.stamp_ns - t0) / 1e9:+8.2f} {s.state}: {s.message[:110]}")
            last = s.state
    return "\n".join(out)


def fault_findings(sts: list[Status], schedule: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Per fault of the schedule: was the node never OK while bad, was the fault named,
    did it recover to OK before the next fault (and stay there)."""
    phases = schedule["faults"]
    out: dict[str, dict[str, Any]] = {}
    for i, ph in enumerate(phases):
        f = FAULTS[ph["fault"]]
        start, end = ph["start_ns"], ph["end_ns"]
        nxt = phases[i + 1]["start_ns"] if i + 1 < len(phases) else schedule["end_ns"]
        detect = round(f.detect_s * 1e9)
        during = [s for s in sts if start + detect <= s.stamp_ns <= end]
        window = [s for s in sts if start <= s.stamp_ns <= end + detect + 1_000_000_000]
        after = [s for s in sts if end < s.stamp_ns <= nxt]
        out[ph["fault"]] = {
            "ok_while_bad": [s for s in during if s.state == "OK"],
            "named": any(s.state != "OK" and any(w in s.message for w in f.words) for s in window),
            "not_ok_seen": any(s.state != "OK" for s in window),
            "recovered": bool(after) and after[-1].state == "OK",
            "states": sorted({s.state for s in window}),
        }
    return out


def assert_faults_handled(sts: list[Status], schedule: dict[str, Any], names: list[str]) -> None:
    assert [p["fault"] for p in schedule["faults"]] == names, schedule
    t0 = schedule["faults"][0]["start_ns"]
    found = fault_findings(sts, schedule)
    for name in names:
        r = found[name]
        ctx = f"fault {name!r}: {r}\n{timeline(sts, t0)}"
        assert not r["ok_while_bad"], "OK while the data was bad: " + ctx
        assert r["named"], f"fault not named (words {FAULTS[name].words}): " + ctx
        assert r["recovered"], "no recovery to OK once good data returned: " + ctx


def rss_kb(pid: int) -> dict[str, int]:
    """VmRSS and VmHWM (peak) of a process, in kB."""
    out = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[key] = int(value.split()[0])
    return out


def kill_group(proc: subprocess.Popen[str], sig: int = signal.SIGKILL) -> None:
    """Signal a child started by rosproc.processes (its own process group) and reap it."""
    os.killpg(proc.pid, sig)
    proc.wait(timeout=10)
