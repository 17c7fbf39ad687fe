"""Helpers for the monitor tests: a small hand-built FlutterMap, the real default map
(computed once per session), and a feeder that streams synthetic probe signals.

No tests live here; the other tests/test_monitor_*.py modules import it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence

import numpy as np

from disk_flutter_ros.monitor import Assessment, Monitor, MonitorConfig
from disk_flutter_ros.solver.critical import CriticalSpeed, InterlacingCheck
from disk_flutter_ros.solver.flutter_map import FlutterMap
from disk_flutter_ros.solver.tracking import Branch
from disk_flutter_ros.solver.zones import Zone

NS = 1_000_000_000

# The toy map: one flutter zone 2000-2100 rpm at 20 Hz where BW(3,0) meets RW(2,0), a
# critical speed at 1500 rpm, and two more lines.
ZONE_START, ZONE_END, ZONE_FREQ = 2000.0, 2100.0, 20.0
CRITICAL_RPM = 1500.0


def f_bw30(rpm: float) -> float:
    return 20.0 - 0.05 * (rpm - 2050.0)  # falls 3 Hz per 60 rpm, range 0-2400 rpm


def f_rw20(rpm: float) -> float:
    return 20.0 + (rpm - 2050.0) / 30.0  # rises 2 Hz per 60 rpm, range 1500-3000 rpm


def f_fw20(rpm: float) -> float:
    return 50.0 + 2.0 * rpm / 60.0


F_ST01 = 80.0


def _branch(
    label: str, n: int, s: int, lo: float, hi: float, freq: Callable[[float], float], unstable: bool
) -> Branch:
    rpm = np.arange(lo, hi + 1.0, 10.0)
    growth = (
        np.where((rpm >= ZONE_START) & (rpm <= ZONE_END), 1.0, -1.0)
        if unstable
        else (np.full(rpm.size, -2.0))
    )
    return Branch(
        n=n,
        s=s,
        speed_rpm=rpm,
        freq_hz=np.array([freq(float(r)) for r in rpm]),
        growth_rate_1_s=growth,
        wave=tuple(label[:2] for _ in rpm),
        label=label,
    )


@functools.lru_cache(maxsize=1)
def toy_map() -> FlutterMap:
    from disk_flutter_ros.solver.diskfile import load_disk

    zone = Zone(
        kind="flutter",
        start_rpm=ZONE_START,
        end_rpm=ZONE_END,
        modes=("BW(3,0)", "RW(2,0)"),
        frequency_hz=ZONE_FREQ,
        max_growth_rate_1_s=1.0,
        peak_rpm=2050.0,
    )
    return FlutterMap(
        model=load_disk(),
        max_rpm=3000.0,
        natural_frequencies_hz={},
        critical_speeds=(CriticalSpeed(2, 0, CRITICAL_RPM * math.pi / 30.0),),
        unguided_critical_speeds=(),
        zones=(zone,),
        branches=(
            _branch("BW(3,0)", 3, 0, 0.0, 2400.0, f_bw30, True),
            _branch("RW(2,0)", 2, 0, 1500.0, 3000.0, f_rw20, True),
            _branch("FW(2,0)", 2, 0, 0.0, 3000.0, f_fw20, False),
            _branch("ST(0,1)", 0, 1, 0.0, 3000.0, lambda r: F_ST01, False),
        ),
        interlacing=InterlacingCheck(CRITICAL_RPM, None, 4, True),
    )


@functools.lru_cache(maxsize=1)
def real_map() -> FlutterMap:
    """The default disk's map, computed once per test session (about 3 s)."""
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.diskfile import load_disk

    return compute_map(load_disk())


Signal = Callable[[str, np.ndarray], np.ndarray]


def constant(rpm: float) -> Callable[[float], float]:
    return lambda t: rpm


def ramp(rpm0: float, rate_rpm_s: float, t_start: float = 0.0) -> Callable[[float], float]:
    return lambda t: rpm0 + rate_rpm_s * max(t - t_start, 0.0)


def noise(level_m: float = 2e-7, seed: int = 0) -> Callable[[int], np.ndarray]:
    rng = np.random.default_rng(seed)
    return lambda n: level_m * rng.standard_normal(n)


class Feeder:
    """Streams speed samples and probe frames into a monitor and updates it.

    Time runs on a simulated clock from ``t_s``; ``signal(probe_id, t)`` gives the
    samples (m) at the times ``t`` (s). ``speed(t)`` gives the rpm.
    """

    def __init__(
        self,
        monitor: Monitor,
        signal: Signal,
        speed: Callable[[float], float],
        probes: Sequence[str] = ("p0",),
        fs: float = 2000.0,
        frame: int = 100,
        update_hz: float = 10.0,
        speed_hz: float = 50.0,
    ) -> None:
        self.monitor = monitor
        self.signal = signal
        self.speed = speed
        self.probes = tuple(probes)
        self.fs = fs
        self.frame = frame
        self.update_ns = round(NS / update_hz)
        self.speed_ns = round(NS / speed_hz)
        self.frame_ns = round(frame * NS / fs)
        self.t_ns = 0
        self.next_speed = 0
        self.next_frame = 0
        self.next_update = self.update_ns
        self.history: list[Assessment] = []
        self.send_speed = True
        self.send_probes = True

    def run(self, duration_s: float) -> list[Assessment]:
        """Advance ``duration_s``; returns the assessments of this stretch."""
        end = self.t_ns + round(duration_s * NS)
        out = []
        while True:
            t = min(self.next_speed, self.next_frame, self.next_update)
            if t > end:
                break
            self.t_ns = t
            if t == self.next_speed:
                if self.send_speed:
                    self.monitor.on_speed(t, self.speed(t / NS))
                self.next_speed += self.speed_ns
            if t == self.next_frame:
                if self.send_probes:
                    tt = t / NS + np.arange(self.frame) / self.fs
                    for pid in self.probes:
                        self.monitor.on_probe_frame(pid, t, self.fs, self.signal(pid, tt))
                self.next_frame += self.frame_ns
            if t == self.next_update:
                out.append(self.monitor.update(t))
                self.next_update += self.update_ns
        self.t_ns = end
        self.history.extend(out)
        return out


def fast_config(**kw: object) -> MonitorConfig:
    """Default config with a shorter dwell and hold (keeps the tests short)."""
    base: dict[str, object] = {"min_dwell_s": 1.0, "fault_hold_s": 0.5}
    base.update(kw)
    return MonitorConfig(**base)  # type: ignore[arg-type]


def states(history: Sequence[Assessment]) -> list[str]:
    return [a.state.value for a in history]
