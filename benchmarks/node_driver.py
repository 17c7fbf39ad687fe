"""A benchmark's saw: the monitoring node in its own process, fed probe frames in real
time over DDS (loopback), and the zone-entry latency trial (bench_node.py,
bench_calibration.py).

Frames are stamped with their data time (a sensor's sample clock) and published once
complete. Data time t (s) runs with the wall clock from t = 0 at ``start()``: frame
[t, t + frame_s) is published at t + frame_s and stamped with t. (Stamped with the time
of publishing, a publisher delayed by more than the monitor's gap tolerance, 5 ms, makes
a stamp gap, which the node rightly reports as a SENSOR_FAULT for fault_hold_s, 2 s: a
trial of 2 s with no FLUTTER.) The status is read with the tests' Listener
(tests/rosproc.py).
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))  # rosproc: the tests' DDS listener

RATE = 20_000.0
FRAME = 1000
PROBES = [(f"p{i}", 0.27, math.radians(60.0 + 75.0 * i)) for i in range(4)]
#: The node's settings in the trials: 10 Hz updates and spectra, a short dwell.
TRIAL_PARAMS = {
    "update_rate_hz": "10.0",
    "monitor.min_dwell_s": "0.5",
    "monitor.spectrum_rate_hz": "10.0",
}
#: The states a trial waits for.
ALARM_STATES = ("FLUTTER", "LOCKED_IN")
#: Longest quiet part of a trial (s): it ends once the node left its alarm state.
QUIET_MAX_S = 12.0


def cpu_seconds(pid: int) -> float:
    """CPU time (user + system, s) of process ``pid`` so far, from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def start_node(params: Mapping[str, Any], namespace: str) -> subprocess.Popen[bytes]:
    """The monitor node with ``params`` under ``namespace``, one BLAS thread, quiet."""
    from rosproc import monitor_args

    return subprocess.Popen(
        [sys.executable, *monitor_args(dict(params), namespace)],
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


def stop_node(proc: subprocess.Popen[bytes]) -> None:
    """SIGINT to the node's process group; SIGKILL after 10 s."""
    os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)


@dataclass
class Trial:
    """One zone entry: the data time reached (s), the wall time of the first frame in
    the zone (monotonic s), the arrival times of the alarm statuses after it, and the
    number of statuses received before the entry."""

    t: float
    t_first: float
    hits: list[float]
    n_before: int
    #: the state of the newest status before the first frame in the zone
    state_before: str = ""
    #: the trial started from an alarm (FLUTTER / LOCKED_IN still or already raised
    #: before the first frame in the zone): its latency is no zone-entry figure
    began_in_alarm: bool = False


class ProbeDriver:
    """Publishes speed and 4 probe frames in real time for a benchmark's node.

    Parameters
    ----------
    node : rclpy.node.Node
        The publishing node (in the benchmark's namespace).
    listener : rosproc.Listener
        Subscribed to ``status_topic``; spun while waiting.
    status_topic : str
        The node's FlutterStatus topic.
    zone_freq_hz : float
        Frequency of the growing flutter component (Hz).
    lines_hz : callable, optional
        ``lines_hz(speed_rpm)``: frequencies (Hz) of 1 um background lines (the disk's own
        modes), each wandering by 0.1 Hz from frame to frame with a continuous phase;
        none by default.
    seed : int
        Noise seed.
    """

    def __init__(
        self,
        node: Any,
        listener: Any,
        status_topic: str,
        zone_freq_hz: float,
        lines_hz: Callable[[float], np.ndarray] | None = None,
        seed: int = 1,
    ) -> None:
        from disk_flutter_msgs.msg import ProbeFrame, SpindleSpeed

        from disk_flutter_ros.ros import qos

        self.pub_speed = node.create_publisher(SpindleSpeed, "spindle_speed", qos.SENSOR)
        self.pub_probe = node.create_publisher(ProbeFrame, "probes", qos.PROBES)
        self.clock = node.get_clock()
        self.listener = listener
        self.status_topic = status_topic
        self.zone_freq_hz = zone_freq_hz
        self.lines_hz = lines_hz
        self.rng = np.random.default_rng(seed)
        self.frame_s = FRAME / RATE
        self._anchor: tuple[float, int] | None = None
        #: phase (rad) of each background line at the end of the last frame: a line's
        #: frequency wanders, its phase does not jump (a phase drawn anew for every 50 ms
        #: frame spreads a line into a band about 20 Hz wide, whose peaks are no line)
        self._phases: dict[int, float] = {}

    def start(self) -> None:
        """Data time 0 is now (monotonic clock and the node's ROS clock)."""
        self._anchor = (time.monotonic(), self.clock.now().nanoseconds)

    def publish(self, speed_rpm: float, t: float, flutter_m: float) -> None:
        """The speed and the 4 probe frames of data time [t, t + frame_s)."""
        from disk_flutter_ros.ros import convert

        assert self._anchor is not None, "start() first"
        stamp = self._anchor[1] + round(t * 1e9)
        self.pub_speed.publish(convert.speed_msg(stamp, "bench", speed_rpm))
        dt = np.arange(FRAME) / RATE
        tt = t + dt
        rng = self.rng
        x = 5e-6 * np.sin(2 * np.pi * speed_rpm / 60 * tt) + 3e-7 * rng.standard_normal(FRAME)
        for i, f in enumerate(self.lines_hz(speed_rpm) if self.lines_hz is not None else ()):
            w = 2 * np.pi * (f + 0.1 * rng.standard_normal())
            phase = self._phases.get(i, 0.0)
            x = x + 1e-6 * np.sin(phase + w * dt)
            self._phases[i] = (phase + w * self.frame_s) % (2 * np.pi)
        x = x + flutter_m * np.sin(2 * np.pi * self.zone_freq_hz * tt)
        for pid, r, a in PROBES:
            self.pub_probe.publish(convert.probe_msg(stamp, pid, RATE, r, a, x))

    def wait_until(self, t: float, done: Callable[[], bool] | None = None) -> bool:
        """Spin until data time ``t`` is reached on the wall clock (or ``done()``)."""
        assert self._anchor is not None, "start() first"
        while time.monotonic() - self._anchor[0] < t:
            self.listener.executor.spin_once(timeout_sec=0.001)
            if done is not None and done():
                return True
        return False

    def run_for(self, seconds: float, speed_rpm: float, flutter_m: Any, t: float) -> float:
        """Publish in real time for ``seconds`` from data time ``t`` (``flutter_m``: a
        number or a function of t, m); returns the data time reached."""
        end = t + seconds
        while t < end - 1e-9:
            self.wait_until(t + self.frame_s)
            self.publish(speed_rpm, t, flutter_m(t) if callable(flutter_m) else flutter_m)
            t += self.frame_s
        return t

    def zone_entry(self, below_rpm: float, inside_rpm: float, t: float) -> Trial:
        """One trial: 3 s quiet at ``below_rpm`` (WARN), 2 s with a component at the
        zone's frequency growing (below the large-amplitude alarm level), then into the
        zone at ``inside_rpm`` for up to 3 s, until an alarm status arrives.

        The quiet part runs on (up to ``QUIET_MAX_S``) until the node's newest status is
        no alarm: the previous trial's FLUTTER / LOCKED_IN outlives its flutter (an alarm
        clears only after ``min_dwell_s``; a lock-in holds until its vibration fades). A trial whose
        node was in FLUTTER / LOCKED_IN before its first frame in the zone is marked
        ``began_in_alarm``."""
        t = self.run_for(3.0, below_rpm, 0.0, t)
        quiet_end = t + QUIET_MAX_S - 3.0
        while self._newest_state() in ALARM_STATES and t < quiet_end:
            t = self.run_for(0.5, below_rpm, 0.0, t)
        grow_t0 = t

        def growing(x: float) -> float:
            return min(5e-5 * math.exp(x - grow_t0), 4.5e-4)

        t = self.run_for(2.0, below_rpm, growing, t)
        n_before = len(self.listener.received[self.status_topic])

        def hits() -> list[float]:
            seen = self.listener.states(self.status_topic, n_before)
            return [tr for tr, s in seen if s in ALARM_STATES]

        self.wait_until(t + self.frame_s)
        state_before = self._newest_state()
        early = bool(hits()) or state_before in ALARM_STATES
        t_first: float | None = None
        end = t + 3.0
        hit: list[float] = []
        while t < end and not hit and not early:
            self.publish(inside_rpm, t, growing(t))
            t_first = t_first if t_first is not None else time.monotonic()
            t += self.frame_s
            self.wait_until(t + self.frame_s, lambda: bool(hits()))
            hit = hits()
        if early:
            return Trial(t, time.monotonic(), hits(), n_before, state_before, True)
        assert t_first is not None
        return Trial(t, t_first, hit, n_before, state_before)

    def _newest_state(self) -> str:
        received = self.listener.received[self.status_topic]
        return str(received[-1][1].state) if received else ""
