"""A fault-injection publisher process for the node fault tests: good data, then bad.

Publishes, in real time on the saw's topics, a healthy saw running steady at a stable
speed (1055 rpm, the middle of the default disk's widest stable window): speed samples
and probe frames (runout + noise; ``--probes`` at ``--rate-hz`` in ``--frame``-sample
frames, stamped with the time of their first sample and published once complete). After
``--warmup-s`` of good data it injects each fault named in ``--faults`` for ``--bad-s``,
each followed by ``--good-s`` of good data again, then exits. Content faults hit probe
``p1`` only (``p0`` stays healthy, as when one sensor fails); speed faults replace the
speed samples.

The times of each bad phase (ROS clock ns, from the first to the last bad message
published) and the counts of messages published go to ``--schedule`` as JSON
(``{"faults": [{"fault", "start_ns", "end_ns"}...], "published": {"speed": N, "probe": M},
"end_ns": ...}``), so the test can check the node's status and counters against them.
``FAULTS`` maps each fault name to the words the node must use for it.

    python tests/fault_publisher.py NAMESPACE [--faults nan,empty,...] [--schedule FILE]
        [--warmup-s S] [--bad-s S] [--good-s S] [--duration S] [--no-speed] [--no-probes]
        [--probes p0,p1] [--rate-hz HZ] [--frame N]

``--duration S`` with no faults: good data for S seconds (0: until SIGINT/SIGTERM).
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

NS = 1_000_000_000
SPEED_RPM = 1055.0  # the default disk's widest stable window is about 750-1360 rpm
SAW_ID = "saw1"
RADIUS_M = 0.27
#: A sample far outside the probe's range (MonitorConfig.saturation_m is 2 mm).
SATURATED_M = 3e-3
#: Samples in a huge frame: 2^20 (4 MiB of float32 on the wire).
HUGE_SAMPLES = 1048576


@dataclass(frozen=True)
class Fault:
    """A fault: what it breaks, the words (any of them) the node must use for it, and how
    long after the first bad message the node can tell (s)."""

    target: str  # "probe" (probe p1), "speed", "probes" (a new probe id) or "load"
    words: tuple[str, ...]
    description: str
    detect_s: float = 0.3  # transport + one update period, with margin


FAULTS: dict[str, Fault] = {
    # probe frame content
    "nan": Fault("probe", ("NaN/inf",), "NaN samples"),
    "inf": Fault("probe", ("NaN/inf",), "+-inf samples"),
    "empty": Fault("probe", ("empty frame",), "zero-length frames"),
    "saturated": Fault("probe", ("saturated",), "samples beyond the probe's range"),
    # a flat line shows only over MonitorConfig.flat_window_s (0.5 s) of data
    "flat": Fault("probe", ("flat line",), "a constant signal (dead sensor)", 0.9),
    "huge": Fault(
        "probe",
        ("ahead of the clock", "overlap", "gap"),
        f"one frame of {HUGE_SAMPLES} samples (105 s of data, 4 MiB)",
        0.6,
    ),
    # sample rate
    "rate_zero": Fault("probe", ("impossible sample rate",), "sample rate 0 Hz"),
    "rate_nan": Fault("probe", ("impossible sample rate",), "sample rate NaN"),
    "rate_negative": Fault("probe", ("impossible sample rate",), "negative sample rate"),
    "rate_huge": Fault("probe", ("impossible sample rate",), "sample rate 1 GHz"),
    "rate_wrong": Fault("probe", ("gap",), "sample rate labelled twice the true rate"),
    "rate_changing": Fault(
        "probe", ("sample rate changed",), "sample rate alternating 10 kHz / 12.5 kHz"
    ),
    # stamps
    "duplicate": Fault("probe", ("duplicate",), "every frame sent twice, same stamp"),
    "out_of_order": Fault("probe", ("out-of-order",), "frames sent in swapped pairs"),
    "bad_stamp": Fault("probe", ("invalid stamp",), "negative stamp seconds"),
    "future_stamp": Fault(
        "probe", ("ahead of the clock",), "one frame stamped 1 h in the future, then good"
    ),
    # probe ids
    "unconfigured_probe": Fault("probes", ("probe p9",), "frames from probe p9, never configured"),
    # speed
    "speed_negative": Fault("speed", ("impossible value",), "speed -50 rpm"),
    "speed_nan": Fault("speed", ("impossible value",), "speed NaN"),
    "speed_absurd": Fault("speed", ("impossible value",), "speed 1e6 rpm"),
    "speed_beyond_map": Fault(
        "speed", ("BEYOND THE MAP",), "speed 3500 rpm, above the map's 3000 rpm"
    ),
    "speed_duplicate": Fault("speed", ("duplicate",), "every speed sample sent twice"),
    "speed_out_of_order": Fault("speed", ("out-of-order",), "each speed followed by an older one"),
    "speed_future": Fault(
        "speed", ("ahead of the clock",), "one speed stamped 1 h in the future, then good"
    ),
    # load
    "burst10x": Fault(
        "load",
        ("gap", "behind"),
        "10x the probe frame rate (same frame size: 10x the sample rate)",
    ),
}


#: Faults that spoil only the first tick of their phase (the rest of it is good data).
ONE_SHOT = frozenset({"huge", "future_stamp", "speed_future"})


@dataclass
class Msg:
    """One message to publish: a speed sample or a probe frame."""

    kind: str  # "speed" or "probe"
    stamp_ns: int
    rpm: float = math.nan
    probe_id: str = ""
    rate_hz: float = math.nan
    angle_rad: float = 0.0
    samples: np.ndarray | None = None


class Saw:
    """The healthy signal: runout at the speed's 1x line plus probe noise."""

    def __init__(self, probes: list[str], seed: int = 7) -> None:
        self.probes = probes
        self.angles = {p: math.radians(90.0 + 110.0 * i) for i, p in enumerate(probes)}
        self.rng = np.random.default_rng(seed)

    def samples(self, pid: str, t_s: float, n: int, rate_hz: float) -> np.ndarray:
        tt = t_s + np.arange(n) / rate_hz
        phase = self.angles.get(pid, 0.0)
        runout = 5e-6 * np.sin(2 * np.pi * SPEED_RPM / 60.0 * tt + phase)
        return runout + 2e-7 * self.rng.standard_normal(n)


def good_tick(saw: Saw, t_s: float, stamp: int, n: int, fs: float, speed: bool, probes: bool):
    out: list[Msg] = []
    if speed:
        out.append(Msg("speed", stamp, rpm=SPEED_RPM))
    if probes:
        for pid in saw.probes:
            x = saw.samples(pid, t_s, n, fs)
            out.append(Msg("probe", stamp, probe_id=pid, rate_hz=fs, samples=x))
            out[-1].angle_rad = saw.angles[pid]
    return out


def bad_tick(
    name: str, k: int, msgs: list[Msg], frame_ns: int, held: list[Msg]
) -> tuple[list[Msg], bool]:
    """The tick's good messages ``msgs`` turned bad by fault ``name`` (``k``: bad tick index),
    and whether anything was bad in this tick (one-shot faults spoil only their first tick)."""
    f = FAULTS[name]
    if name in ONE_SHOT and k > 0:
        return msgs, False
    p1 = next((m for m in msgs if m.kind == "probe" and m.probe_id == "p1"), None)
    sp = next((m for m in msgs if m.kind == "speed"), None)
    if f.target == "probe" and p1 is not None:
        assert p1.samples is not None
        x = p1.samples
        if name == "nan":
            x[::50] = math.nan
        elif name == "inf":
            x[7] = math.inf if k % 2 else -math.inf
        elif name == "empty":
            p1.samples = np.zeros(0)
        elif name == "saturated":
            x[len(x) // 2 :] = SATURATED_M
        elif name == "flat":
            p1.samples = np.full(len(x), 1e-4)
        elif name == "huge":
            p1.samples = np.resize(x, HUGE_SAMPLES)
        elif name == "rate_zero":
            p1.rate_hz = 0.0
        elif name == "rate_nan":
            p1.rate_hz = math.nan
        elif name == "rate_negative":
            p1.rate_hz = -p1.rate_hz
        elif name == "rate_huge":
            p1.rate_hz = 1e9
        elif name == "rate_wrong":
            p1.rate_hz = 2.0 * p1.rate_hz
        elif name == "rate_changing" and k % 2 == 0:
            p1.rate_hz = 1.25 * p1.rate_hz
        elif name == "duplicate":
            msgs.append(Msg(**{**p1.__dict__, "samples": x.copy()}))
        elif name == "out_of_order":
            if k % 2 == 0:  # hold this frame, send it after the next one
                msgs.remove(p1)
                held.append(p1)
            elif held:
                msgs.append(held.pop())
        elif name == "bad_stamp":
            p1.stamp_ns = -5 * NS
        elif name == "future_stamp":
            p1.stamp_ns += 3600 * NS
    elif f.target == "speed" and sp is not None:
        if name == "speed_negative":
            sp.rpm = -50.0
        elif name == "speed_nan":
            sp.rpm = math.nan
        elif name == "speed_absurd":
            sp.rpm = 1e6
        elif name == "speed_beyond_map":
            sp.rpm = 3500.0
        elif name == "speed_duplicate":
            msgs.append(Msg("speed", sp.stamp_ns, rpm=sp.rpm))
        elif name == "speed_out_of_order":
            msgs.append(Msg("speed", sp.stamp_ns - frame_ns // 2, rpm=sp.rpm))
        elif name == "speed_future":
            sp.stamp_ns += 3600 * NS
    elif f.target == "probes" and p1 is not None:
        assert p1.samples is not None
        msgs.append(Msg(**{**p1.__dict__, "probe_id": "p9", "samples": p1.samples.copy()}))
    return msgs, True


@dataclass
class Phase:
    fault: str  # "" for good data
    duration_s: float


def plan(args: argparse.Namespace) -> list[Phase]:
    faults = [f for f in args.faults.split(",") if f] if args.faults else []
    for f in faults:
        if f not in FAULTS:
            raise SystemExit(f"unknown fault {f!r} (known: {', '.join(FAULTS)})")
    if not faults:
        return [Phase("", args.duration if args.duration > 0 else math.inf)]
    phases = [Phase("", args.warmup_s)]
    for f in faults:
        phases += [Phase(f, args.bad_s), Phase("", args.good_s)]
    return phases


def ticks(
    args: argparse.Namespace, phases: list[Phase]
) -> Iterator[tuple[Phase, int, float, float, int]]:
    """(phase, index in the phase, data time of the tick start (s), sample rate (Hz),
    samples per frame) of every tick of the plan."""
    t = 0.0
    for ph in phases:
        k = 0
        t_end = t + ph.duration_s
        while t < t_end - 1e-9:
            fs, n = args.rate_hz, args.frame
            if ph.fault == "burst10x":
                fs = 10.0 * args.rate_hz  # 10x the frames per second, same frame size
            dt = n / fs
            yield ph, k, t, fs, n
            t += dt
            k += 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("namespace")
    ap.add_argument("--faults", default="")
    ap.add_argument("--schedule", type=Path, default=None)
    ap.add_argument("--warmup-s", type=float, default=3.0)
    ap.add_argument("--bad-s", type=float, default=1.5)
    ap.add_argument("--good-s", type=float, default=3.5)
    ap.add_argument("--duration", type=float, default=0.0)
    ap.add_argument("--probes", default="p0,p1")
    ap.add_argument("--rate-hz", type=float, default=10_000.0)
    ap.add_argument("--frame", type=int, default=500)
    ap.add_argument("--no-speed", action="store_true")
    ap.add_argument("--no-probes", action="store_true")
    args = ap.parse_args(argv)
    phases = plan(args)

    import rclpy
    from disk_flutter_msgs.msg import ProbeFrame, SpindleSpeed
    from rclpy.executors import ExternalShutdownException

    from disk_flutter_ros.ros import convert, qos
    from disk_flutter_ros.vocabulary import PROBE_TOPIC, SPEED_TOPIC

    rclpy.init()
    node = rclpy.create_node("fault_publisher", namespace=args.namespace)
    pub_speed = node.create_publisher(SpindleSpeed, SPEED_TOPIC, qos.SENSOR)
    pub_probe = node.create_publisher(ProbeFrame, PROBE_TOPIC, qos.PROBES)
    saw = Saw(args.probes.split(","))
    schedule: list[dict[str, Any]] = []
    published = {"speed": 0, "probe": 0}
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))

    def publish(m: Msg) -> None:
        published[m.kind] += 1
        if m.kind == "speed":
            msg = convert.speed_msg(0, SAW_ID, m.rpm)
            sec, nsec = divmod(m.stamp_ns, NS)
            msg.header.stamp.sec, msg.header.stamp.nanosec = int(sec), int(nsec)
            pub_speed.publish(msg)
        else:
            assert m.samples is not None
            pm = convert.probe_msg(0, m.probe_id, m.rate_hz, RADIUS_M, m.angle_rad, m.samples)
            sec, nsec = divmod(m.stamp_ns, NS)
            pm.header.stamp.sec, pm.header.stamp.nanosec = int(sec), int(nsec)
            pub_probe.publish(pm)

    # Wait (up to 10 s) for the node's subscriptions, so no data is published into the void.
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and (
        (not args.no_probes and pub_probe.get_subscription_count() == 0)
        or (not args.no_speed and pub_speed.get_subscription_count() == 0)
    ):
        rclpy.spin_once(node, timeout_sec=0.05)
    stamp0 = node.get_clock().now().nanoseconds
    m0 = time.monotonic()
    held: list[Msg] = []
    current: dict[str, Any] | None = None

    def dump(done: bool) -> None:
        """Write the schedule so far (at each phase change, and at the end with done)."""
        if args.schedule is None:
            return
        out = {
            "faults": schedule,
            "published": published,
            "end_ns": node.get_clock().now().nanoseconds if done else None,
        }
        tmp = args.schedule.with_suffix(".tmp")
        tmp.write_text(json.dumps(out, indent=1))
        tmp.replace(args.schedule)

    try:
        for ph, k, t, fs, n in ticks(args, phases):
            if stop["now"]:
                break
            # Publish the frame once complete: at the end of its data span.
            while time.monotonic() - m0 < t + n / fs:
                time.sleep(0.0005)
            stamp = stamp0 + round(t * NS)
            msgs = good_tick(saw, t, stamp, n, fs, not args.no_speed, not args.no_probes)
            bad = False
            if ph.fault:
                msgs, bad = bad_tick(ph.fault, k, msgs, round(n / fs * NS), held)
            new_phase = bad and (current is None or current["fault"] != ph.fault)
            if new_phase:
                current = {"fault": ph.fault, "start_ns": node.get_clock().now().nanoseconds}
                schedule.append(current)
            for m in msgs:
                publish(m)
            if bad and current is not None:
                current["end_ns"] = node.get_clock().now().nanoseconds
            if new_phase:
                dump(False)
            if not ph.fault and current is not None:
                current = None
                dump(False)
            rclpy.spin_once(node, timeout_sec=0.0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        dump(True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
