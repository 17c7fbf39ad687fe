"""Monitor: the streaming facade the ROS node and the bag replay both call.

    monitor = Monitor(fmap, config)
    monitor.on_speed(stamp_ns, speed_rpm)
    monitor.on_probe_frame(probe_id, stamp_ns, sample_rate_hz, samples_m, radius_m, angle_rad)
    assessment = monitor.update(now_ns)

Time is injected: stamps come from the data, ``now_ns`` from the caller's clock (the ROS
clock live, the bag's time in replay); the core never reads a clock. The data callbacks
never raise on bad input: they record a fault, which the next update reports. Spectra
are recomputed at ``spectrum_rate_hz`` and only when new samples arrived, so an update
with nothing new only re-runs the (cheap) state machine.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..solver.flutter_map import FlutterMap, PredictedLine
from ..solver.zones import Zone
from ..threads import blas_limited
from ..vocabulary import STATE_LEVEL, PeakKind, State
from .alarm import AlarmStateMachine
from .assessment import Assessment, Peak, Recommendation
from .buffers import NS_PER_S, ProbeStream, TimeSeries
from .conditions import Observed, SpeedPosition, alarm_conditions
from .config import MonitorConfig
from .faults import FaultLog
from .growth import GrowthHistory, centred_times, growth_rates
from .lockin import NOT_LOCKED, LockIn, LockInDetector
from .matching import LineTable, line_table, match_peaks, merge_order
from .messages import Situation, compose
from .recommend import recommend, stable_windows, zone_label
from .spectrum import (
    Spectrum,
    SpectrumRequest,
    WelchEstimator,
    peak_table,
    segment_length,
    welch_spectra,
)
from .validate import as_float, as_stamp, frame_check, rate_problem, speed_problem

FloatArray = npt.NDArray[np.float64]

#: Speed samples kept (at 1 kHz: 8 s, more than any window needs at usual rates).
SPEED_HISTORY_LEN = 8192
#: Longest probe id kept (longer ones are truncated).
MAX_ID_LEN = 64
#: Fewest samples for the flat-line test.
FLAT_MIN_SAMPLES = 16
#: The predicted lines are re-read from the map when the speed moved more than this (rpm):
#: a line moves at most n/60 Hz per rpm (0.07 Hz for n = 8 over 0.5 rpm), far inside the
#: matching tolerance.
LINE_SPEED_STEP_RPM = 0.5
#: Saturation counts as an amplitude beyond the probe's range (flutter) rather than a
#: sensor fault when the frame peaks of the last ``ENVELOPE_WINDOW_S`` rose by at least
#: ``ENVELOPE_RISE`` (later half over earlier half) up to ``ENVELOPE_NEAR_RANGE`` of the
#: range, when another probe saturated within ``SATURATION_TOGETHER_S``, or when a growing
#: component of a zone was measured (or FLUTTER / LOCKED_IN is raised). It stays a sensor
#: fault when another live probe reads less than ``DISAGREE_FRACTION`` of the range.
ENVELOPE_WINDOW_S = 2.0
ENVELOPE_RISE = 1.25
ENVELOPE_NEAR_RANGE = 0.5
SATURATION_TOGETHER_S = 1.0
DISAGREE_FRACTION = 0.1
#: Frame peaks kept per probe for the envelope test.
ENVELOPE_LEN = 256


def clock_disagreement(ahead_s: float, refused: bool = False) -> str:
    """Plain words for data stamped ``ahead_s`` (s) ahead of the monitor's clock."""
    return (
        f"data stamped {ahead_s:.1f} s ahead of the clock{': refused' if refused else ''}; "
        "the monitor's clock and the data's stamps disagree (data on simulated time, or "
        "played faster than real time, against a node on wall time: start the node with "
        "use_sim_time:=true)"
    )


_NO_LINES = LineTable((), np.empty(0), np.empty(0))
#: ``x.max()`` / ``x.min()`` without their Python-level wrappers (same values).
_MAX, _MIN = np.maximum.reduce, np.minimum.reduce

_FRAME_KINDS = frozenset(
    {"stamp", "samples", "empty", "nan", "saturated", "rate", "order", "ahead"}
)
_SPEED_KINDS = frozenset({"stamp", "value", "order", "ahead"})
_SPEED_CLOCK_KEY = ("speed", "clock")


#: Speed samples that differ by more than SPEED_JUMP_MIN_RPM at a rate above
#: MAX_SPEED_SLEW_RPM_S (a saw spindle takes seconds to change by 1000 rpm), one way and
#: back at the next sample, come from contradictory sources.
SPEED_JUMP_MIN_RPM = 300.0
MAX_SPEED_SLEW_RPM_S = 2000.0

#: A probe learned from the data (not in expected_probes) is forgotten after this many
#: probe timeouts without a frame while another probe is live.
PROBE_FORGET_TIMEOUTS = 10.0


@dataclass
class _Probe:
    pid: str
    stream: ProbeStream
    growth: GrowthHistory
    welch: WelchEstimator = field(default_factory=WelchEstimator)
    spectrum: Spectrum | None = None
    seen_total: int = -1
    seen_generation: int = 0
    radius_m: float = math.nan
    angle_rad: float = math.nan
    #: The last sample rate found valid (frames repeat their rate: checked once).
    good_rate: float = math.nan
    #: The monitor's clock (ns, the last update's) when a frame of it last arrived.
    last_frame_now: int = 0
    #: (stamp ns, peak |x| m) of the recent frames taken (the envelope test).
    envelope: deque[tuple[int, float]] = field(default_factory=lambda: deque(maxlen=ENVELOPE_LEN))
    #: Stamp (ns) of the newest saturated frame (None: none yet).
    saturated_ns: int | None = None
    #: Data time (ns) until which the probe's saturation reads "amplitude beyond range".
    beyond_until_ns: int = -1
    #: The fault source name ("probe <id>") and its fault keys used at every frame.
    source: str = ""
    position_key: tuple[str, str] = ("", "")
    flat_key: tuple[str, str] = ("", "")
    clock_key: tuple[str, str] = ("", "")
    saturated_key: tuple[str, str] = ("", "")

    def __post_init__(self) -> None:
        self.source = f"probe {self.pid}"
        self.position_key = (self.source, "position")
        self.flat_key = (self.source, "flat")
        self.clock_key = (self.source, "clock")
        self.saturated_key = (self.source, "saturated")


@dataclass
class _Analysis:
    """Result of the latest spectral analysis (recomputed at the spectrum rate)."""

    peaks: tuple[Peak, ...] = ()
    vibration: Peak | None = None  # strongest non-runout peak
    dominant: Peak | None = None  # vibration, else the strongest (runout) peak
    zone_component: Peak | None = None  # peak on the unstable line / zone frequency
    lockin: LockIn = NOT_LOCKED
    spectrum: Spectrum | None = None
    lines: tuple[PredictedLine, ...] = field(default_factory=tuple)


class Monitor:
    """Streaming flutter monitor of one saw (see module docstring).

    Parameters
    ----------
    fmap : FlutterMap
        The disk's precomputed flutter map.
    config : MonitorConfig, optional
        Thresholds; the documented defaults if omitted.
    """

    def __init__(self, fmap: FlutterMap, config: MonitorConfig | None = None) -> None:
        if not isinstance(fmap, FlutterMap):
            raise TypeError(f"fmap must be a FlutterMap, not {type(fmap).__name__}")
        cfg = MonitorConfig() if config is None else config
        if not isinstance(cfg, MonitorConfig):
            raise TypeError(f"config must be a MonitorConfig, not {type(cfg).__name__}")
        self._map = fmap
        self._cfg = cfg
        self._windows = stable_windows(fmap, cfg)
        self._alarm = AlarmStateMachine(cfg.min_dwell_s, cfg.confirm_count)
        self._faults = FaultLog(cfg.fault_hold_s)
        self._lockin = LockInDetector(cfg, fmap.zones)
        self._speed = TimeSeries(SPEED_HISTORY_LEN)
        self._probes: dict[str, _Probe] = {}
        self._analysis = _Analysis()
        self._period_ns = round(NS_PER_S / cfg.spectrum_rate_hz)
        self._last_spectrum_now: int | None = None
        self._last_now = 0
        self._accel_cache: tuple[int, float] = (-1, math.nan)
        self._accel_window_ns = round(cfg.speed_trend_window_s * NS_PER_S)
        self._rec_cache: tuple[float, Recommendation] | None = None
        self._lines_cache: tuple[float, LineTable] = (math.nan, _NO_LINES)
        #: A speed sample that jumped, held until the next confirms it: (stamp ns, rpm).
        self._held_speed: tuple[int, float] | None = None

    # -- read-only views -----------------------------------------------------------------
    @property
    def config(self) -> MonitorConfig:
        return self._cfg

    @property
    def flutter_map(self) -> FlutterMap:
        return self._map

    def use_map(self, fmap: FlutterMap) -> None:
        """Run on ``fmap`` from now on (a calibrated map of the same saw): its zones, lines,
        stable windows and lock-in bands; the buffers, spectra, faults, the alarm state and
        the lock-in history are kept (the next update judges the same data against the new
        map)."""
        if not isinstance(fmap, FlutterMap):
            raise TypeError(f"fmap must be a FlutterMap, not {type(fmap).__name__}")
        self._map = fmap
        self._windows = stable_windows(fmap, self._cfg)
        self._lockin = self._lockin.with_zones(fmap.zones)
        self._rec_cache = None
        self._lines_cache = (math.nan, _NO_LINES)

    @property
    def transitions(self) -> int:
        """Number of state changes so far."""
        return self._alarm.transitions

    # -- input ---------------------------------------------------------------------------
    def on_speed(self, stamp_ns: int, speed_rpm: float) -> None:
        """Feed one spindle-speed sample (stamp in ns, speed in rpm). Never raises."""
        try:
            self._on_speed(stamp_ns, speed_rpm)
        except Exception as exc:  # last resort: bad input must not crash the node
            self._internal_error("on_speed", exc)

    def on_probe_frame(
        self,
        probe_id: str,
        stamp_ns: int,
        sample_rate_hz: float,
        samples_m: Any,
        radius_m: float = math.nan,
        angle_rad: float = math.nan,
    ) -> None:
        """Feed one probe frame: evenly spaced samples (m), the first taken at ``stamp_ns``.

        Bad frames (NaN/inf, saturated, empty, impossible rate or stamp, out of order)
        are rejected and recorded as faults of that probe. Never raises.
        """
        try:
            self._on_probe_frame(probe_id, stamp_ns, sample_rate_hz, samples_m, radius_m, angle_rad)
        except Exception as exc:  # last resort: bad input must not crash the node
            self._internal_error("on_probe_frame", exc)

    @blas_limited
    def update(self, now_ns: int) -> Assessment:
        """Assess at ``now_ns`` (ns, the caller's clock). Never raises."""
        try:
            return self._update(now_ns)
        except Exception as exc:  # last resort: report it as a fault, never as OK
            self._internal_error("update", exc)
            return self._fallback(now_ns)

    # -- input internals -----------------------------------------------------------------
    def _internal_error(self, where: str, exc: Exception) -> None:
        self._faults.set(
            ("monitor", "internal"),
            f"monitor: internal error in {where} ({type(exc).__name__}: {exc})"[:300],
        )

    def _on_speed(self, stamp_ns: object, speed_rpm: object) -> None:
        src = "speed"
        t = as_stamp(stamp_ns)
        if t is None:
            self._faults.set((src, "stamp"), f"speed: invalid stamp {stamp_ns!r:.40}")
            return
        problem = speed_problem(speed_rpm, self._cfg)
        if problem is not None:
            self._faults.set((src, "value"), f"speed: {problem}")
            return
        ahead = self._ahead_of_clock(t, self._cfg.speed_timeout_s)
        if ahead is not None:
            self._faults.set((src, "ahead"), f"speed: {ahead}")
            return
        v = float(speed_rpm)  # type: ignore[arg-type]
        last = self._speed.last()
        if last is not None and t <= last[0]:
            what = "duplicate" if t == last[0] else "out-of-order"
            self._faults.set(
                (src, "order"),
                f"speed: {what} stamp ({(t - last[0]) / NS_PER_S:+.3f} s from the previous)",
            )
            return
        if last is not None and self._speed_held(t, v, last):
            self._faults.clear_source(src, _SPEED_KINDS)
            return
        self._speed.append(t, v)
        self._faults.clear_source(src, _SPEED_KINDS)

    @staticmethod
    def _jump(a: tuple[int, float], b: tuple[int, float]) -> bool:
        """Speed ``b`` differs from ``a`` more than a spindle can change in between."""
        dv = abs(b[1] - a[1])
        return dv > SPEED_JUMP_MIN_RPM and dv > MAX_SPEED_SLEW_RPM_S * (b[0] - a[0]) / NS_PER_S

    def _speed_held(self, t: int, v: float, last: tuple[int, float]) -> bool:
        """A sample that jumps faster than a spindle can is held until the next one
        confirms it (then both are taken: a real step costs one sample of delay); if the
        next one is back near the speed before, the two come from contradictory sources (a
        second publisher on the topic): a fault, named, held ``fault_hold_s``, and the held
        sample is dropped. True: ``(t, v)`` is held (not taken now)."""
        held, self._held_speed = self._held_speed, None
        if held is not None:
            if not self._jump(held, (t, v)):
                self._speed.append(*held)  # confirmed: a real change of speed
                return False
            if not self._jump(last, (t, v)):
                lo, hi = sorted((held[1], last[1]))
                self._faults.pulse(
                    ("speed", "sources"),
                    f"speed: contradictory speed sources: samples alternate between {lo:.0f} "
                    f"and {hi:.0f} rpm {(t - held[0]) / NS_PER_S:.3f} s apart, faster than a "
                    "spindle changes speed (more than one publisher of the speed?)",
                )
                return False
        if self._jump(last, (t, v)):
            self._held_speed = (t, v)
            return True
        return False

    def _ahead_of_clock(self, stamp: int, timeout_s: float) -> str | None:
        """Why data stamped ``stamp`` (ns) is refused as being from the future, or None.

        Only once an update has run on a running clock (``now_ns`` > 0): until then there
        is no clock to compare with. Refused data does not move the stream's ordering, so a
        single bad stamp cannot lock the stream out until the clock reaches it.
        """
        now = self._last_now
        if now <= 0 or stamp - now <= timeout_s * NS_PER_S:
            return None
        return clock_disagreement((stamp - now) / NS_PER_S, refused=True)

    def _beyond_range(self, probe: _Probe, t: int) -> bool:
        """Whether ``probe``'s saturated frame at ``t`` (ns) is an amplitude beyond its
        range (flutter) rather than a sensor fault (see ``ENVELOPE_WINDOW_S``).

        Evidence for flutter: the probe is already in such an episode; another probe
        saturated at the same time (its fault is withdrawn); the probe's envelope rose
        towards its range; a growing zone component was measured or FLUTTER / LOCKED_IN
        is raised. Evidence against (kept a sensor fault): another probe with current
        data reads less than ``DISAGREE_FRACTION`` of the range and has not saturated.
        """
        cfg = self._cfg
        rng = cfg.saturation_m
        together_ns = SATURATION_TOGETHER_S * NS_PER_S
        recent_ns = cfg.probe_timeout_s * NS_PER_S
        others = [p for p in self._probes.values() if p is not probe]
        together = [
            p
            for p in others
            if p.saturated_ns is not None and abs(t - p.saturated_ns) <= together_ns
        ]
        for p in others:
            if p in together or not p.envelope or t - p.envelope[-1][0] > recent_ns:
                continue
            recent = [pk for ts, pk in p.envelope if ts >= t - recent_ns]
            if recent and max(recent) < DISAGREE_FRACTION * rng:
                return False  # one probe disagrees with the others: that sensor
        if together:
            for p in together:
                self._faults.discard(p.saturated_key)
                p.beyond_until_ns = max(p.beyond_until_ns, t + round(cfg.fault_hold_s * NS_PER_S))
            return True
        if t <= probe.beyond_until_ns:
            return True
        comp = self._analysis.zone_component
        if (
            (
                comp is not None
                and math.isfinite(comp.growth_rate_1_s)
                and comp.growth_rate_1_s >= cfg.growth_threshold_1_s
            )
            or self._alarm.raised(State.FLUTTER)
            or self._alarm.raised(State.LOCKED_IN)
        ):
            return True
        env = [(ts, pk) for ts, pk in probe.envelope if ts >= t - ENVELOPE_WINDOW_S * NS_PER_S]
        if len(env) < 4 or env[-1][1] < ENVELOPE_NEAR_RANGE * rng:
            return False
        mid = (env[0][0] + env[-1][0]) / 2
        early = max(pk for ts, pk in env if ts <= mid)
        late = max(pk for ts, pk in env if ts > mid)
        return late >= ENVELOPE_RISE * early

    def _beyond_probes(self, now: int) -> tuple[str, ...]:
        """Probes whose amplitude is beyond their range (saturated by flutter) at ``now``."""
        return tuple(p.pid for p in self._probes.values() if p.beyond_until_ns >= now)

    def _probe(self, probe_id: object) -> _Probe | None:
        pid = probe_id if isinstance(probe_id, str) else repr(probe_id)
        pid = pid[:MAX_ID_LEN] or "?"
        probe = self._probes.get(pid)
        if probe is None:
            expected = self._cfg.expected_probes
            if expected and pid not in expected:
                # One key for every unknown id: a flood of random ids stays one fault.
                self._faults.pulse(
                    ("monitor", "unconfigured"),
                    f"probe {pid}: not in expected_probes ({', '.join(expected)}): ignored",
                )
                return None
            if len(self._probes) >= self._cfg.max_probes:
                self._faults.pulse(
                    ("monitor", "probes"),
                    f"probe {pid}: ignored, more than max_probes = {self._cfg.max_probes} probes",
                )
                return None
            cfg = self._cfg
            maxlen = math.ceil(cfg.growth_window_s * cfg.spectrum_rate_hz) + 4
            probe = _Probe(
                pid=pid,
                stream=ProbeStream(
                    max(cfg.window_s, cfg.flat_window_s), cfg.gap_tolerance_s, cfg.gap_fill_max_s
                ),
                growth=GrowthHistory(cfg.growth_window_s, cfg.growth_min_points, maxlen),
            )
            self._probes[pid] = probe
        return probe

    def _on_probe_frame(
        self,
        probe_id: object,
        stamp_ns: object,
        sample_rate_hz: object,
        samples_m: object,
        radius_m: object,
        angle_rad: object,
    ) -> None:
        probe = self._probes.get(probe_id) if type(probe_id) is str else None
        if probe is None:
            probe = self._probe(probe_id)
            if probe is None:
                return
        src, cfg, stream = probe.source, self._cfg, probe.stream
        probe.last_frame_now = self._last_now
        issues: dict[str, str] = {}
        t = as_stamp(stamp_ns)
        if t is None:
            issues["stamp"] = f"invalid stamp {stamp_ns!r:.40}"
        else:
            ahead = self._ahead_of_clock(t, cfg.probe_timeout_s)
            if ahead is not None:
                issues["ahead"] = ahead
        if not (type(sample_rate_hz) is float and sample_rate_hz == probe.good_rate):
            bad_rate = rate_problem(sample_rate_hz, cfg)
            if bad_rate is not None:
                issues["rate"] = bad_rate
            elif type(sample_rate_hz) is float:
                probe.good_rate = sample_rate_hz
        x, content, peak = frame_check(samples_m, cfg)
        if content:
            issues.update(content)
        if "saturated" in issues and t is not None:
            probe.saturated_ns = t
            if len(issues) == 1 and self._beyond_range(probe, t):
                # Flutter at its worst, not a sensor fault: the (clipped) frame is taken.
                del issues["saturated"]
                fs_frame = float(sample_rate_hz)  # type: ignore[arg-type]  # no rate issue
                frame_ns = round(x.size / fs_frame * NS_PER_S) if x is not None else 0
                probe.beyond_until_ns = t + frame_ns + round(cfg.fault_hold_s * NS_PER_S)
        order_bad = False
        last = stream.last_stamp_ns
        if t is not None and last is not None and t <= last:
            what = "duplicate" if t == last else "out-of-order"
            issues["order"] = f"{what} frame stamp ({(t - last) / NS_PER_S:+.4f} s from the newest)"
            order_bad = True
        faults = self._faults
        if issues:
            for kind, text in issues.items():
                faults.set((src, kind), f"{src}: {text}")
            faults.clear_source(src, _FRAME_KINDS - set(issues))
            # A refused stamp (out of order, from the future) loses no time span of data;
            # any other fault does: the buffer restarts after this frame's stamp.
            if set(issues) - {"order", "ahead"}:
                stream.restart()
                if t is not None and not order_bad and "ahead" not in issues:
                    stream.note_stamp(t)
            return
        assert x is not None and t is not None
        faults.clear_source(src, _FRAME_KINDS)
        probe.envelope.append((t, peak))
        fs = float(sample_rate_hz)  # type: ignore[arg-type]
        for event in stream.push(t, fs, x):
            faults.pulse((src, event.kind), f"{src}: {event.detail}")
        r = radius_m if type(radius_m) is float else as_float(radius_m)
        if r is not None and (math.isnan(r) or (math.isfinite(r) and r >= 0)):
            probe.radius_m = r
            faults.clear(probe.position_key)
        else:
            faults.set(probe.position_key, f"{src}: impossible radius {radius_m!r:.40} m")
        a = angle_rad if type(angle_rad) is float else as_float(angle_rad)
        if a is not None and (math.isnan(a) or math.isfinite(a)):
            probe.angle_rad = a

    # -- analysis ------------------------------------------------------------------------
    def _latest_speed(self) -> tuple[int | None, float]:
        last = self._speed.last()
        return (None, math.nan) if last is None else last

    def _acceleration(self) -> float:
        """Regression slope (rpm/s) of the speed over the acceleration window; NaN if unknown."""
        last = self._speed.last()
        if last is None:
            return math.nan
        if self._accel_cache[0] == last[0]:
            return self._accel_cache[1]
        w_ns = self._accel_window_ns
        t, v = self._speed.since(last[0] - w_ns)
        accel = math.nan
        if t.size >= 3 and int(t[-1]) - int(t[0]) >= 0.25 * w_ns:
            # The centred times depend only on the stamps relative to the newest: the same
            # at every update of a steadily sampled speed (kept by centred_times).
            tc, ss = centred_times(tuple((t - t[-1]).tolist()))
            accel = float(np.dot(tc, v - np.add.reduce(v) / v.size) / ss)
        self._accel_cache = (last[0], accel)
        return accel

    def _refresh_spectra(self, now: int) -> bool:
        """Recompute the spectra of probes with new samples; True if any changed."""
        cfg = self._cfg
        _, speed = self._latest_speed()
        changed = False
        requests: list[tuple[_Probe, SpectrumRequest]] = []
        for probe in self._probes.values():
            stream = probe.stream
            if stream.generation != probe.seen_generation:
                probe.seen_generation = stream.generation
                probe.spectrum = None
                probe.growth.clear()
                changed = True
            if stream.total == probe.seen_total or stream.ring is None or stream.end_ns is None:
                continue
            probe.seen_total = stream.total
            fs = stream.sample_rate_hz
            ring = stream.ring
            n_flat = min(ring.count, round(cfg.flat_window_s * fs))
            key = probe.flat_key
            if n_flat >= FLAT_MIN_SAMPLES:
                recent = ring.latest(n_flat)
                # std >= (max - min) / sqrt(2 n): a wide enough range is not flat, and
                # costs two reductions instead of the standard deviation.
                spread = float(_MAX(recent)) - float(_MIN(recent))
                if spread >= cfg.flat_std_floor_m * math.sqrt(2.0 * n_flat) * (1.0 + 1e-9):
                    sd = math.inf
                else:
                    sd = float(np.std(recent))
                if sd < cfg.flat_std_floor_m:
                    self._faults.set(
                        key,
                        f"{probe.source}: flat line (std {sd:.2g} m over {n_flat / fs:.2f} s, "
                        f"floor {cfg.flat_std_floor_m:g} m)",
                    )
                else:
                    self._faults.clear(key)
            window = ring.latest(math.ceil(cfg.window_s * fs))
            requests.append(
                (
                    probe,
                    SpectrumRequest(
                        probe.welch,
                        probe.pid,
                        window,
                        ring.written,
                        stream.generation,
                        fs,
                        stream.end_ns,
                        speed,
                    ),
                )
            )
        # All the probes' spectra at once (the same values as one by one).
        specs = welch_spectra(
            [r for _, r in requests], cfg.window_s, cfg.segment_s, cfg.min_freq_hz, cfg.max_freq_hz
        )
        for (probe, _), spec in zip(requests, specs, strict=True):
            if spec is not None:
                probe.spectrum = spec
                probe.growth.add(spec)
                changed = True
        return changed

    def _analyse(self, now: int) -> None:
        cfg = self._cfg
        _, speed = self._latest_speed()
        line_table = self._lines(speed)
        lines = line_table.lines
        timeout_ns = cfg.probe_timeout_s * NS_PER_S
        spectra: dict[str, Spectrum] = {}
        current: list[tuple[_Probe, Spectrum]] = []
        for probe in self._probes.values():
            spec = probe.spectrum
            if spec is None or now - spec.end_stamp_ns > timeout_ns:
                continue
            spectra[probe.pid] = spec
            current.append((probe, spec))
        table = peak_table(
            [spec for _, spec in current], cfg.peak_snr, cfg.min_peak_amplitude_m, cfg.max_peaks
        )
        # Every probe's peaks (in probe order, strongest first). Merging looks only at
        # frequencies and amplitudes: growth rates and labels are found for the peaks it
        # keeps only.
        freqs = table.freq_hz.tolist()
        kept = merge_order(freqs, table.amplitude_m.tolist(), cfg, cfg.max_peaks)
        # Growth rates over the bins within max(1.5 bins, min(match tolerance, 3 bins)) of
        # each peak, in probe order (as growth_rates takes them).
        by_probe = np.array(sorted(kept), dtype=np.intp)
        which = table.spectrum[by_probe]
        f = table.freq_hz[by_probe]
        res = [spec.resolution_hz for _, spec in current]
        df: float | FloatArray = res[0] if len(set(res)) == 1 else np.array([*res, 0.0])[which]
        match_tol = np.maximum(cfg.match_tolerance_hz, cfg.match_tolerance_rel * np.abs(f))
        tols = np.maximum(1.5 * df, np.minimum(match_tol, 3.0 * df))
        rates = growth_rates([probe.growth for probe, _ in current], which, f, tols)
        growth = dict(zip(by_probe.tolist(), rates.tolist(), strict=True))
        owner = table.spectrum.tolist()
        peaks = match_peaks(
            [freqs[i] for i in kept],
            [float(table.amplitude_m[i]) for i in kept],
            [growth[i] for i in kept],
            [current[owner[i]][0].pid for i in kept],
            line_table,
            speed,
            cfg,
        )
        vibration = next((p for p in peaks if p.kind != PeakKind.RUNOUT), None)
        dominant = vibration if vibration is not None else (peaks[0] if peaks else None)
        # The component of the zone the speed is in (or next to): on an unstable line or
        # at the zone's frequency.
        component = None
        zone = self._zone_for_component(speed)
        if zone is not None:
            targets = [zone.frequency_at(speed)]
            targets += [ln.freq_hz for ln in lines if ln.growth_rate_1_s > 0]
            for p in peaks:
                if p.kind != PeakKind.RUNOUT and any(
                    abs(p.freq_hz - f) <= cfg.match_tolerance(f) for f in targets
                ):
                    component = p
                    break
        lockin = self._analysis.lockin
        if spectra:
            t_data = max(s.end_stamp_ns for s in spectra.values())
            self._lockin.add(t_data, vibration.freq_hz if vibration is not None else math.nan)
            w_ns = round(cfg.lockin_window_s * NS_PER_S)
            st, sv = self._speed.since(t_data - 2 * w_ns)
            strong = vibration is not None and vibration.amplitude_m >= cfg.resonance_amplitude_m
            rate = vibration.growth_rate_1_s if vibration is not None else math.nan
            amp = vibration.amplitude_m if vibration is not None else math.nan
            lockin = self._lockin.evaluate(st, sv, strong, rate, amp)
        else:
            lockin = NOT_LOCKED
        shown = None
        if dominant is not None and dominant.probe_id in spectra:
            shown = spectra[dominant.probe_id]
        elif spectra:
            shown = next(iter(spectra.values()))
        self._analysis = _Analysis(peaks, vibration, dominant, component, lockin, shown, lines)

    def _lines(self, speed: float) -> LineTable:
        """The map's predicted lines at ``speed`` (rpm), re-read only when it moved."""
        if not math.isfinite(speed):
            return _NO_LINES
        at, table = self._lines_cache
        if not abs(speed - at) <= LINE_SPEED_STEP_RPM:
            table = line_table(self._map.predicted_lines(speed), self._cfg)
            self._lines_cache = (speed, table)
        return table

    def _zone_for_component(self, speed: float) -> Zone | None:
        if not math.isfinite(speed):
            return None
        zone = self._map.zone_at(speed)
        if zone is not None:
            return zone
        near, dist = self._map.nearest_zone(speed)
        cfg = self._cfg
        return near if dist <= cfg.approach_margin_rpm + cfg.hysteresis_rpm else None

    # -- staleness -----------------------------------------------------------------------
    def _stale_reasons(self, now: int) -> list[str]:
        cfg = self._cfg
        out: list[str] = []
        ahead_ns = cfg.probe_timeout_s * NS_PER_S
        t_speed, _ = self._latest_speed()
        if t_speed is None:
            out.append("speed: no speed received")
        else:
            age = (now - t_speed) / NS_PER_S
            if age > cfg.speed_timeout_s:
                out.append(f"speed: no data for {age:.1f} s")
            self._clock_check(_SPEED_CLOCK_KEY, t_speed, now, cfg.speed_timeout_s * NS_PER_S)
        for pid in cfg.expected_probes:
            if pid not in self._probes:
                out.append(f"probe {pid}: no data received")
        if not self._probes and not cfg.expected_probes:
            out.append("probes: no probe data received")
        ready = 0
        best_fill = 0.0
        forget = self._forgettable(now)
        for probe in self._probes.values():
            if probe.pid in forget:
                continue
            end = probe.stream.end_ns
            if end is None:
                out.append(f"{probe.source}: no valid data received")
                continue
            age = (now - end) / NS_PER_S
            if age > cfg.probe_timeout_s:
                out.append(f"{probe.source}: no data for {age:.1f} s")
            self._clock_check(probe.clock_key, end, now, ahead_ns)
            if probe.spectrum is not None:
                ready += 1
            else:
                fs = probe.stream.sample_rate_hz
                need = segment_length(fs, cfg.segment_s)
                best_fill = max(best_fill, probe.stream.count / need)
        if self._probes and ready == 0 and not out:
            out.append(
                f"probes: collecting data ({min(best_fill, 1.0) * cfg.segment_s:.1f} of "
                f"{cfg.segment_s:g} s)"
            )
        return out

    def _forgettable(self, now: int) -> set[str]:
        """Forget the probes learned from the data (not in ``expected_probes``) that have
        sent nothing for ``PROBE_FORGET_TIMEOUTS`` probe timeouts while another probe is
        live: one frame of a stray id must not keep the monitor STALE for ever (a probe that
        must be there belongs in ``expected_probes``: it is never forgotten). Each is said
        once, as a fault held ``fault_hold_s``. Returns the ids forgotten now."""
        cfg = self._cfg
        if len(self._probes) < 2:
            return set()
        limit = PROBE_FORGET_TIMEOUTS * cfg.probe_timeout_s * NS_PER_S
        live = cfg.probe_timeout_s * NS_PER_S
        for p in self._probes.values():
            if p.last_frame_now <= 0:  # arrived before the first update: count from now
                p.last_frame_now = now
        if not any(
            p.stream.end_ns is not None and now - p.stream.end_ns <= live
            for p in self._probes.values()
        ):
            return set()  # every probe is silent: the monitor is blind, STALE says so
        gone = {
            pid
            for pid, p in self._probes.items()
            if now - p.last_frame_now > limit and pid not in cfg.expected_probes
        }
        for pid in gone:
            probe = self._probes.pop(pid)
            self._faults.clear_source(probe.source)
            silent = (now - probe.last_frame_now) / NS_PER_S
            self._faults.pulse(
                ("monitor", f"forgot {pid}"),
                f"{probe.source}: no frame for {silent:.1f} s: forgotten (not in "
                "expected_probes; list it there to require it)",
            )
        return gone

    def _clock_check(self, key: tuple[str, str], stamp: int, now: int, tol_ns: float) -> None:
        """Fault ``key`` = (source, "clock") while the newest data is ahead of ``now``."""
        if stamp - now > tol_ns:
            self._faults.set(key, f"{key[0]}: {clock_disagreement((stamp - now) / NS_PER_S)}")
        else:
            self._faults.clear(key)

    # -- update --------------------------------------------------------------------------
    def _update(self, now_ns: object) -> Assessment:
        now = as_stamp(now_ns)
        if now is None:
            self._faults.set(("monitor", "clock"), f"monitor: invalid now_ns {now_ns!r:.40}")
            now = self._last_now
        else:
            self._faults.clear(("monitor", "clock"))
        self._faults.clear(("monitor", "internal"))
        self._last_now = now
        cfg, fmap = self._cfg, self._map
        last = self._last_spectrum_now
        if last is None or now - last >= self._period_ns or now < last:
            self._last_spectrum_now = now
            if self._refresh_spectra(now):
                self._analyse(now)
        stale = tuple(self._stale_reasons(now))
        self._faults.tick(now)
        faults = self._faults.messages()
        an = self._analysis

        beyond = self._beyond_probes(now)
        _, speed = self._latest_speed()
        pos = SpeedPosition.locate(speed, self._acceleration(), fmap, cfg.approach_horizon_s)
        observed = Observed(
            position=pos,
            vibration_m=an.vibration.amplitude_m if an.vibration is not None else 0.0,
            zone_component=an.zone_component,
            lockin=an.lockin,
            faults=bool(faults),
            stale=bool(stale),
            beyond_range=bool(beyond),
        )
        conditions = alarm_conditions(observed, fmap, cfg)
        state = self._alarm.step(now, conditions)
        rec = self._recommendation(speed)
        locked = self._alarm.raised(State.LOCKED_IN)
        situation = Situation(
            state=state,
            position=pos,
            vibration=an.vibration,
            zone_component=an.zone_component,
            lockin=an.lockin,
            faults=faults,
            stale=stale,
            recommendation=rec,
            flutter_amplitude_m=cfg.flutter_amplitude_m,
            min_dwell_s=cfg.min_dwell_s,
            map_max_rpm=fmap.max_rpm,
            beyond_range=beyond,
            probe_range_m=cfg.saturation_m,
        )
        # In FLUTTER / LOCKED_IN the component that matters is the zone's, even when another
        # line happens to be stronger: report it as the dominant measured component.
        dom = an.dominant
        if state in (State.FLUTTER, State.LOCKED_IN) and an.zone_component is not None:
            dom = an.zone_component
        return _assessment(
            now,
            state,
            compose(situation),
            faults + stale,
            rec,
            pos,
            dominant=dom,
            locked_in=locked,
            peaks=an.peaks,
            spectrum=an.spectrum,
        )

    def _recommendation(self, speed: float) -> Recommendation:
        cached = self._rec_cache
        if cached is not None and (
            cached[0] == speed or (math.isnan(cached[0]) and math.isnan(speed))
        ):
            return cached[1]
        rec = recommend(speed, self._windows, self._map, self._cfg)
        self._rec_cache = (speed, rec)
        return rec

    def _fallback(self, now_ns: object) -> Assessment:
        """Minimal SENSOR_FAULT assessment when the update itself failed."""
        now = as_stamp(now_ns)
        nan = math.nan
        faults = self._faults.messages()
        rec = Recommendation(nan, nan, nan, nan, 0, False, "monitor error: no recommendation")
        return _assessment(
            self._last_now if now is None else now,
            State.SENSOR_FAULT,
            f"SENSOR FAULT: {faults[0] if faults else 'monitor error'}. Flutter "
            "monitoring is unreliable.",
            faults,
            rec,
            SpeedPosition(),
        )


def _assessment(
    now: int,
    state: State,
    message: str,
    faults: tuple[str, ...],
    rec: Recommendation,
    pos: SpeedPosition,
    *,
    dominant: Peak | None = None,
    locked_in: bool = False,
    peaks: tuple[Peak, ...] = (),
    spectrum: Spectrum | None = None,
) -> Assessment:
    """The Assessment of one update; what is unknown (None) reads NaN / empty."""
    nan, dom, zone, critical = math.nan, dominant, pos.zone, pos.critical
    return Assessment(
        stamp_ns=now,
        state=state,
        level=STATE_LEVEL[state],
        speed_rpm=pos.speed_rpm,
        speed_trend_rpm_s=pos.speed_trend_rpm_s,
        zone_label=zone_label(zone) if zone is not None else "",
        zone_start_rpm=zone.start_rpm if zone is not None else nan,
        zone_end_rpm=zone.end_rpm if zone is not None else nan,
        distance_to_zone_rpm=pos.distance_to_zone_rpm if zone is not None else nan,
        in_zone=pos.in_zone,
        critical_rpm=critical.rpm if critical is not None else nan,
        distance_to_critical_rpm=pos.distance_to_critical_rpm if critical is not None else nan,
        dominant_freq_hz=dom.freq_hz if dom is not None else nan,
        matched_line=dom.label if dom is not None else "",
        matched_line_freq_hz=dom.line_freq_hz if dom is not None else nan,
        growth_rate_1_s=dom.growth_rate_1_s if dom is not None else nan,
        amplitude_m=dom.amplitude_m if dom is not None else nan,
        dominant_probe_id=dom.probe_id if dom is not None else "",
        locked_in=locked_in,
        message=message,
        faults=faults,
        recommendation=rec,
        peaks=peaks,
        spectrum=spectrum,
    )
