"""Property: adversarial input never raises, and latest-invalid data never reads as OK.

Each example starts from a monitor that reads OK on a clean stream (two probes, a speed
signal), then applies a random mix of good frames and speeds, bad ones (NaN, inf,
saturated, empty, impossible rate, duplicated or out-of-order stamps, bad stamps, wrong
shape) and garbage. After every input the update must not raise or record an internal
error, and when the newest input was invalid the state must not be OK.
"""

from __future__ import annotations

import copy
import functools
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_monitor_support import toy_map

from disk_flutter_ros.monitor import Monitor, MonitorConfig
from disk_flutter_ros.vocabulary import STATE_LEVEL, State

CFG = MonitorConfig(min_dwell_s=0.0, fault_hold_s=0.0, max_probes=2)
FS = 400.0
N = 40  # samples per frame: 0.1 s
FRAME_NS = 100_000_000
SPEED = 1200.0
PROBES = ("p0", "p1")

FRAME_KINDS = ["good"] * 8 + [
    "nan", "inf", "saturated", "empty", "rate0", "rate_neg", "rate_nan", "rate_huge",
    "duplicate", "old", "bad_stamp", "2d", "strings", "garbage", "new_probe",
]  # fmt: skip
SPEED_KINDS = ["good"] * 4 + ["nan", "inf", "negative", "huge", "old", "bad_stamp"]

ops = st.lists(
    st.one_of(
        st.tuples(
            st.just("frame"),
            st.sampled_from(PROBES),
            st.sampled_from(FRAME_KINDS),
            st.integers(0, 2**31),
        ),
        st.tuples(st.just("speed"), st.sampled_from(SPEED_KINDS), st.integers(0, 2**31)),
        st.tuples(
            st.just("update"),
            st.sampled_from(["now", "early", "late", "garbage"]),
            st.integers(0, 2**31),
        ),
    ),
    min_size=1,
    max_size=30,
)


@functools.lru_cache(maxsize=1)
def _warm() -> tuple[Monitor, int]:
    """A monitor that reads OK after 2.5 s of clean data; returns it and the data end."""
    mon = Monitor(toy_map(), CFG)
    rng = np.random.default_rng(0)
    t = 0
    for _ in range(25):
        mon.on_speed(t, SPEED)
        for pid in PROBES:
            mon.on_probe_frame(pid, t, FS, 1e-6 * rng.standard_normal(N))
        t += FRAME_NS
        a = mon.update(t)
    assert a.state is State.OK, a.message
    return mon, t


def _frame(kind, rng, t_next, last):
    """(stamp, rate, samples, invalid) for a frame of ``kind``."""
    x = 1e-6 * rng.standard_normal(N)
    if kind == "good":
        return t_next, FS, x, last is not None and t_next <= last
    if kind == "nan":
        x[rng.integers(N)] = math.nan
    elif kind == "inf":
        x[rng.integers(N)] = -math.inf
    elif kind == "saturated":
        x[rng.integers(N)] = CFG.saturation_m * (1.0 + rng.random())
    elif kind == "empty":
        x = np.zeros(0)
    elif kind == "2d":
        x = x.reshape(2, -1)
    elif kind == "strings":
        return t_next, FS, ["a"] * 3, True
    rate = {"rate0": 0.0, "rate_neg": -FS, "rate_nan": math.nan, "rate_huge": 1e12}.get(kind, FS)
    stamp: object = t_next
    if kind == "duplicate":
        stamp = last if last is not None else -1
    elif kind == "old":
        stamp = (last if last is not None else 0) - int(rng.integers(0, 10**9))
    elif kind == "bad_stamp":
        stamp = [math.nan, -5, 2**70, "now"][int(rng.integers(4))]
    elif kind == "garbage":
        stamp = int(rng.integers(0, 10**11))
        rate = float(rng.choice([FS, 0.0, 1000.0, 3.0]))
        x = rng.choice([0.0, 1e-6, 1e300, math.nan, -math.inf], size=int(rng.integers(0, 60)))
        a = np.asarray(x, dtype=float)
        content_ok = a.size > 0 and np.all(np.isfinite(a)) and np.max(np.abs(a)) < CFG.saturation_m
        order_ok = last is None or stamp > last
        return stamp, rate, x, not (content_ok and order_ok and rate in (FS, 1000.0))
    return stamp, rate, x, True


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(ops)
def test_adversarial_input_never_raises_and_invalid_is_never_ok(sequence):
    warm, t0 = _warm()
    mon = copy.deepcopy(warm)
    t_next = dict.fromkeys(PROBES, t0)
    last = dict.fromkeys(PROBES, t0 - FRAME_NS)
    last_speed = t0 - FRAME_NS
    now = t0
    for op in sequence:
        rng = np.random.default_rng(op[-1])
        invalid = False
        if op[0] == "frame":
            _, pid, kind, _ = op
            if kind == "new_probe":
                pid, kind = f"extra{int(rng.integers(3))}", "good"
            stamp, rate, x, invalid = _frame(kind, rng, t_next.get(pid, now), last.get(pid))
            if pid not in PROBES:  # max_probes = 2: ignored, a fault
                invalid = True
            mon.on_probe_frame(pid, stamp, rate, x)
            advancing = isinstance(stamp, int) and (last.get(pid) is None or stamp > last[pid])
            if advancing and 0 <= stamp < 2**62:  # type: ignore[operator]
                last[pid] = stamp  # type: ignore[assignment]
            if kind == "good" and pid in t_next:
                t_next[pid] += FRAME_NS
                now = max(now, t_next[pid])
        elif op[0] == "speed":
            kind = op[1]
            value = {"nan": math.nan, "inf": math.inf, "negative": -5.0, "huge": 1e9}.get(
                kind, SPEED
            )
            stamp = {"old": last_speed - int(rng.integers(0, 10**9)), "bad_stamp": -1}.get(
                kind, now
            )
            invalid = kind != "good" or stamp <= last_speed
            mon.on_speed(stamp, value)
            if not invalid:
                last_speed = stamp
        else:
            how = op[1]
            if how == "early":
                now = max(now - int(rng.integers(0, 10**9)), 0)
            elif how == "late":
                now += int(rng.integers(0, 5 * 10**9))
            elif how == "garbage":
                a = mon.update([math.nan, -1, "x", None][int(rng.integers(4))])  # type: ignore[arg-type]
                assert a.state is not State.OK
                continue
        a = mon.update(now)
        assert a.level is STATE_LEVEL[a.state]
        assert not any("internal error" in f for f in a.faults), a.faults
        if invalid:
            assert a.state is not State.OK, (op, a.faults)
        a.to_dict()  # always serialisable


def test_the_clean_baseline_reads_ok():
    """The property is not vacuous: without bad input the monitor stays OK."""
    warm, t0 = _warm()
    mon = copy.deepcopy(warm)
    rng = np.random.default_rng(1)
    t = t0
    for _ in range(30):
        mon.on_speed(t, SPEED)
        for pid in PROBES:
            mon.on_probe_frame(pid, t, FS, 1e-6 * rng.standard_normal(N))
        t += FRAME_NS
        assert mon.update(t).state is State.OK
