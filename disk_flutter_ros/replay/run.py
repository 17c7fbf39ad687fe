"""Replay recorded bags through the SAME Monitor the live node runs (no second copy).

Messages are fed in bag (log) time order: speed samples and probe frames with their
header stamps, exactly as the node does, and ``Monitor.update(t)`` is called every
``update_period_s`` of bag time. Updates follow the data, not empty time: across a gap in
the log times the updates go on for ``gap_horizon_s`` (long enough for every timeout and
hold of the Monitor to play out), then jump to the grid point just before the next message
(a one-day gap, or a first log time of 0, costs a few hundred updates, not millions); each
such gap is listed in ``gaps``.

A topic whose messages lack the fields (or their types) the monitor reads (a ``probes``
topic of another type, a ``sample_rate_hz`` of type string, no header) is not analysed:
one error names the topic and what is missing. A bag whose footer statistics disagree with
the messages it holds (and is otherwise undamaged) gets an error saying so, and the counts
read are reported as present. The result is plain data: the state timeline, zones
entered, lock-ins, recommendations, measured vs predicted frequencies, and the message
counts analysed vs present (a damaged bag is analysed up to the damage).

The timeline and the spectrogram kept for the figures are bounded (decimate.py): past
``TIMELINE_MAX_ROWS`` / ``SPECTROGRAM_MAX_ROWS`` rows, neighbours are merged (mean time and
speed, largest amplitude), so a long shift takes no more memory than a short bag; every
state change stays a row of its own, and every event, zone, lock-in and recommendation is
kept.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..bag import PROJECT_METADATA, BagError, BagReader
from ..monitor import Assessment, Monitor, MonitorConfig
from ..monitor.feed import MonitorFeed
from ..monitor.live_calibration import LiveCalibration
from ..solver.flutter_map import FlutterMap
from ..threads import blas_limited
from ..vocabulary import (
    DEFAULT_NAMESPACE,
    NS_PER_S,
    PROBE_TOPIC,
    SPEED_RPM_TOPIC,
    SPEED_TOPIC,
    PeakKind,
    State,
)
from .decimate import FIRST, MAX, MEAN, Decimator

#: Spectrogram rows keep the band up to this frequency (Hz).
SPECTROGRAM_MAX_HZ = 250.0
#: Most spectrogram rows kept (then neighbours are merged): 2000 rows of the band.
SPECTROGRAM_MAX_ROWS = 2000
#: Most timeline samples kept between state changes (then neighbours are merged).
TIMELINE_MAX_ROWS = 4000


@dataclass
class Timeline:
    """Samples of the updates for figures, at most ``TIMELINE_MAX_ROWS`` between state
    changes: past that, neighbouring samples are merged (``merged`` of them in a row).

    A merged row has the mean bag time (s), speed (rpm) and recommended speed (rpm) of its
    samples and their largest amplitude (m); level and state are those of its samples (a
    row never spans a state change: the first update of each state is a row of its own).
    """

    t_s: list[float] = field(default_factory=list)
    speed_rpm: list[float] = field(default_factory=list)
    level: list[int] = field(default_factory=list)
    state: list[str] = field(default_factory=list)
    amplitude_m: list[float] = field(default_factory=list)
    recommended_rpm: list[float] = field(default_factory=list)
    merged: list[int] = field(default_factory=list)


@dataclass
class Spectrogram:
    """Spectra of the dominant probe at each new spectrum (band up to SPECTROGRAM_MAX_HZ),
    at most ``SPECTROGRAM_MAX_ROWS`` rows: past that, neighbouring rows are merged
    (``merged`` spectra in a row), with their mean bag time (s) and speed (rpm) and the
    largest amplitude (m) of each bin, so a peak of one spectrum survives."""

    t_s: list[float] = field(default_factory=list)
    speed_rpm: list[float] = field(default_factory=list)
    freq_hz: np.ndarray | None = None
    rows: list[np.ndarray] = field(default_factory=list)
    merged: list[int] = field(default_factory=list)


@dataclass(frozen=True)
class StateChange:
    """The monitor's state changed: at ``t_s`` (s of bag time from the first message), to
    ``state`` at ``level``, at ``speed_rpm`` (None: unknown), saying ``message``."""

    t_s: float
    state: State
    level: int
    speed_rpm: float | None
    message: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "t_s": self.t_s,
            "state": self.state.value,
            "level": self.level,
            "speed_rpm": self.speed_rpm,
            "message": self.message,
        }


@dataclass(frozen=True)
class ZoneVisit:
    """A predicted zone the saw ran in: its label and edges (rpm), when it was entered and
    left (s of bag time; left None: still inside at the end), the worst state in it."""

    zone: str
    start_rpm: float | None
    end_rpm: float | None
    t_enter_s: float
    t_leave_s: float | None
    max_state: State

    def to_dict(self) -> dict[str, Any]:
        return {
            "zone": self.zone,
            "start_rpm": self.start_rpm,
            "end_rpm": self.end_rpm,
            "t_enter_s": self.t_enter_s,
            "t_leave_s": self.t_leave_s,
            "max_state": self.max_state.value,
        }


@dataclass
class ReplayResult:
    """What a replay found (plain data; ``to_dict`` for JSON)."""

    bags: list[str]
    map_source: str
    events: list[StateChange] = field(default_factory=list)
    zones_entered: list[ZoneVisit] = field(default_factory=list)
    lockins: list[dict[str, Any]] = field(default_factory=list)
    recommendations: list[dict[str, Any]] = field(default_factory=list)
    frequencies: list[dict[str, Any]] = field(default_factory=list)
    message_counts: dict[str, dict[str, int]] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)
    duration_s: float = 0.0
    timeline: Timeline = field(default_factory=Timeline)
    spectrogram: Spectrogram = field(default_factory=Spectrogram)
    ground_truth: dict[str, Any] | None = None
    #: Gaps in the log times longer than the gap horizon: {"t_s", "duration_s"} (bag time).
    gaps: list[dict[str, float]] = field(default_factory=list)
    #: Largest amplitude (m) of the dominant component seen (NaN: none).
    peak_amplitude_m: float = math.nan
    #: With live calibration: {"history": [status at each change of map], "final": status,
    #: "nominal_zones", "zones"} (None: the replay ran on its map only).
    calibration: dict[str, Any] | None = None

    def state_sequence(self) -> list[str]:
        return [e.state.value for e in self.events]

    def to_dict(self) -> dict[str, Any]:
        return {
            "bags": self.bags,
            "map_source": self.map_source,
            "duration_s": self.duration_s,
            "events": [e.to_dict() for e in self.events],
            "zones_entered": [z.to_dict() for z in self.zones_entered],
            "lockins": self.lockins,
            "recommendations": self.recommendations,
            "frequencies": self.frequencies,
            "message_counts": self.message_counts,
            "errors": self.errors,
            "gaps": self.gaps,
            **({} if self.calibration is None else {"calibration": self.calibration}),
        }


#: How bad a state is for the saw (the worst state of a zone); the data states (STALE,
#: SENSOR_FAULT) say nothing about the zone and rank below OK.
_SEVERITY = {
    State.OK: 0,
    State.APPROACHING: 1,
    State.RESONANCE: 2,
    State.FLUTTER: 3,
    State.LOCKED_IN: 4,
}


def _key(x: float) -> float | None:
    """A speed (rpm) rounded to 1 rpm as a de-duplication key; None when not finite."""
    return round(x, 0) if math.isfinite(x) else None


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


class _Collector:
    """Turns the stream of Assessments into the replay's findings."""

    def __init__(self, result: ReplayResult, t0_ns: int, fmap: FlutterMap) -> None:
        self.r, self.t0, self.fmap = result, t0_ns, fmap
        self.last_state: str | None = None
        self.last_rec: tuple[float | str | None, ...] | None = None
        #: The zones entered so far, as mutable records (ZoneVisit once the replay ends).
        self.visits: list[dict[str, Any]] = []
        self.zone_open: dict[str, Any] | None = None
        self.locked = False
        self.last_spectrum_end: int | None = None
        #: Per predicted line: matches, sum and sum of squares of the errors (Hz, Hz^2).
        self.freq_stats: dict[str, list[float]] = {}
        self.timeline = _timeline_decimator(result.timeline)
        self.spectrogram = _spectrogram_decimator(result.spectrogram)
        #: The bin grid last seen, its spectrogram bins and their number (_band_of).
        self._band: tuple[np.ndarray, slice | np.ndarray, int] | None = None

    def t(self, ns: int) -> float:
        return (ns - self.t0) / NS_PER_S

    def add(self, a: Assessment) -> None:
        r, t = self.r, self.t(a.stamp_ns)
        changed = a.state.value != self.last_state
        if math.isfinite(a.amplitude_m) and not a.amplitude_m <= r.peak_amplitude_m:
            r.peak_amplitude_m = a.amplitude_m
        self.timeline.append(
            {
                "t_s": t,
                "speed_rpm": a.speed_rpm,
                "level": int(a.level),
                "state": a.state.value,
                "amplitude_m": a.amplitude_m,
                "recommended_rpm": a.recommendation.recommended_rpm,
            },
            pin=changed,
        )
        if changed:
            r.events.append(StateChange(t, a.state, int(a.level), _num(a.speed_rpm), a.message))
            self.last_state = a.state.value
        rec = a.recommendation
        # A change of advice, not of the speed it follows: "stay" in a window is one
        # advice however the speed moves inside it. NaN (speed unknown) never equals
        # itself: it is keyed as None, so it de-duplicates.
        key: tuple[float | str | None, ...] = (
            (0.0, _key(rec.window_start_rpm), _key(rec.window_end_rpm))
            if rec.direction == 0 and not rec.stop_recommended
            else (
                float(rec.direction),
                _key(rec.recommended_rpm),
                float(rec.stop_recommended),
                rec.crossing,
            )
        )
        if key != self.last_rec:
            r.recommendations.append(
                {
                    "t_s": t,
                    "recommended_rpm": _num(rec.recommended_rpm),
                    "direction": rec.direction,
                    "stop_recommended": rec.stop_recommended,
                    "reason": rec.reason,
                    "window_start_rpm": _num(rec.window_start_rpm),
                    "window_end_rpm": _num(rec.window_end_rpm),
                    "crossing": rec.crossing,
                }
            )
            self.last_rec = key
        self._zones(a, t)
        if a.locked_in and not self.locked:
            r.lockins.append(
                {
                    "t_s": t,
                    "freq_hz": _num(a.dominant_freq_hz),
                    "speed_rpm": _num(a.speed_rpm),
                    "zone": a.zone_label,
                }
            )
        if a.locked_in:
            # The zone summary agrees with the lock-in list: the zone the lock-in is on
            # (the nearest zone, left or not) had LOCKED_IN as its worst state.
            for z in reversed(self.visits):
                if z["zone"] == a.zone_label:
                    z["max_state"] = State.LOCKED_IN.value
                    break
        self.locked = a.locked_in
        self._spectrum(a, t)

    def _zones(self, a: Assessment, t: float) -> None:
        inside = a.in_zone and bool(a.zone_label)
        if inside and (self.zone_open is None or self.zone_open["zone"] != a.zone_label):
            if self.zone_open is not None:
                self.zone_open["t_leave_s"] = t
            self.zone_open = {
                "zone": a.zone_label,
                "start_rpm": _num(a.zone_start_rpm),
                "end_rpm": _num(a.zone_end_rpm),
                "t_enter_s": t,
                "t_leave_s": None,
                "max_state": a.state.value,
            }
            self.visits.append(self.zone_open)
        elif not inside and self.zone_open is not None:
            self.zone_open["t_leave_s"] = t
            self.zone_open = None
        zone = self.zone_open
        if zone is not None and _SEVERITY.get(a.state, -1) > _SEVERITY.get(
            State(zone["max_state"]), -1
        ):
            zone["max_state"] = a.state.value

    def _spectrum(self, a: Assessment, t: float) -> None:
        s = a.spectrum
        if s is None or s.end_stamp_ns == self.last_spectrum_end:
            return
        self.last_spectrum_end = s.end_stamp_ns
        for p in a.peaks:
            if p.kind == PeakKind.LINE and math.isfinite(p.line_freq_hz):
                err = p.freq_hz - p.line_freq_hz
                acc = self.freq_stats.setdefault(p.label, [0.0, 0.0, 0.0])
                acc[0] += 1.0
                acc[1] += err
                acc[2] += err * err
        band, n_band = self._band_of(s.freq_hz)
        sg = self.r.spectrogram
        if sg.freq_hz is None:
            sg.freq_hz = np.asarray(s.freq_hz[band], dtype=np.float32)
        if sg.freq_hz.size != n_band:
            return  # the bin grid changed (another sample rate): keep the first grid
        self.spectrogram.append(
            {
                "t_s": t,
                "speed_rpm": a.speed_rpm,
                "rows": np.asarray(s.amplitude_m[band], dtype=np.float32),
            }
        )

    def _band_of(self, freq_hz: np.ndarray) -> tuple[slice | np.ndarray, int]:
        """The bins of ``freq_hz`` kept in the spectrogram (up to SPECTROGRAM_MAX_HZ) and
        their number: a slice when they are the first ones (ascending bins, the usual
        case), else a mask. Found once per bin grid (spectra share their grid's array)."""
        cached = self._band
        if cached is not None and cached[0] is freq_hz:
            return cached[1], cached[2]
        band = freq_hz <= SPECTROGRAM_MAX_HZ
        n = int(np.count_nonzero(band))
        sel: slice | np.ndarray = slice(0, n) if bool(band[:n].all()) else band
        self._band = (freq_hz, sel, n)
        return sel, n

    def finish(self, t_end_ns: int) -> None:
        if self.zone_open is not None:
            self.zone_open["t_leave_s"] = self.t(t_end_ns)
        self.r.zones_entered = [
            ZoneVisit(**{**v, "max_state": State(v["max_state"])}) for v in self.visits
        ]
        for label, (n, total, squares) in sorted(self.freq_stats.items()):
            self.r.frequencies.append(
                {
                    "line": label,
                    "matches": int(n),
                    "mean_error_hz": total / n,
                    "rms_error_hz": math.sqrt(squares / n),
                }
            )


def _timeline_decimator(tl: Timeline) -> Decimator:
    """The bounded table of ``tl``'s lists: mean times and speeds, the largest amplitude;
    level and state are constant in a row (the caller pins each state change)."""
    pooling = {"t_s": MEAN, "speed_rpm": MEAN, "level": FIRST, "state": FIRST}
    pooling |= {"amplitude_m": MAX, "recommended_rpm": MEAN}
    columns = {k: getattr(tl, k) for k in pooling}
    return Decimator(columns, pooling, tl.merged, TIMELINE_MAX_ROWS)


def _spectrogram_decimator(sg: Spectrogram) -> Decimator:
    """The bounded table of ``sg``'s rows: mean time and speed, the largest amplitude."""
    pooling = {"t_s": MEAN, "speed_rpm": MEAN, "rows": MAX}
    columns = {k: getattr(sg, k) for k in pooling}
    return Decimator(columns, pooling, sg.merged, SPECTROGRAM_MAX_ROWS)


#: Fewest seconds of bag time the updates go on across a gap in the log times.
GAP_HORIZON_MIN_S = 30.0


def gap_horizon_s(config: MonitorConfig) -> float:
    """How long updates go on across a gap in the data: twice the longest time setting of
    the Monitor (window, timeouts, holds, dwell) plus 10 s, at least GAP_HORIZON_MIN_S.
    After that the Monitor's state no longer changes without new data (STALE)."""
    longest = max(
        (
            float(getattr(config, f.name))
            for f in dataclasses.fields(config)
            if f.name.endswith("_s") and isinstance(getattr(config, f.name), float)
        ),
        default=0.0,
    )
    return max(GAP_HORIZON_MIN_S, 2.0 * longest + 10.0)


def _shape_problem(kind: str, msg: Any) -> str | None:
    """Why a message of an input topic cannot be fed to the Monitor (a field missing or of
    another type), or None. Checked once per message class: the types follow the schema."""

    def number(v: Any) -> bool:
        return isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)

    def stamp_problem() -> str | None:
        st = getattr(getattr(msg, "header", None), "stamp", None)
        sec, nsec = getattr(st, "sec", None), getattr(st, "nanosec", None)
        if not (isinstance(sec, int) and isinstance(nsec, int)):
            return "no header.stamp with integer sec and nanosec"
        return None

    if kind == SPEED_RPM_TOPIC:
        return None if number(getattr(msg, "data", None)) else "no numeric field data"
    problem = stamp_problem()
    if problem is not None:
        return problem
    if kind == SPEED_TOPIC:
        return None if number(getattr(msg, "speed_rpm", None)) else "no numeric field speed_rpm"
    if not isinstance(getattr(msg, "probe_id", None), str):
        return "no string field probe_id"
    for name in ("sample_rate_hz", "radius_m", "angle_rad"):
        if not number(getattr(msg, name, None)):
            return f"no numeric field {name}"
    samples = getattr(msg, "samples_m", None)
    if not (isinstance(samples, np.ndarray) and samples.ndim == 1 and samples.dtype.kind in "fiu"):
        return "no numeric array field samples_m"
    return None


@blas_limited
def replay(
    bags: Sequence[str | Path],
    fmap: FlutterMap,
    config: MonitorConfig | None = None,
    update_period_s: float = 0.1,
    map_source: str = "",
    observer: Callable[[Assessment], None] | None = None,
    calibration: LiveCalibration | None = None,
) -> ReplayResult:
    """Replay ``bags`` (in order) through a Monitor on ``fmap``; ``observer`` (if given)
    sees every Assessment as it is made (e.g. the calibration's peak collector);
    ``calibration`` (if given, made on ``fmap``) calibrates as the live node does, and the
    Monitor moves to each map it adopts."""
    monitor = Monitor(fmap, config)
    feed = MonitorFeed(monitor)
    result = ReplayResult(bags=[str(b) for b in bags], map_source=map_source)
    period = round(update_period_s * NS_PER_S)
    horizon = round(gap_horizon_s(monitor.config) * NS_PER_S)
    collector: _Collector | None = None
    next_update: int | None = None
    t_last = None
    t_min = t_max = None
    for path in bags:
        reader = BagReader(path, on_damage="report")
        try:
            present = reader.summary().counts
        except BagError as exc:
            result.errors.append(str(exc))
            present = {}
        kinds: dict[str, str] = {}  # topic -> its last name component
        #: per message class of an input topic: None (usable) or why not
        shapes: dict[tuple[str, type], str | None] = {}
        refused: dict[str, int] = {}
        refusal: dict[str, str] = {}
        update = monitor.update
        try:
            for topic, type_name, log_ns, msg in reader.messages():
                if next_update is None:
                    t_last = log_ns
                    collector = _Collector(result, log_ns, fmap)
                    next_update = log_ns + period
                if log_ns >= next_update:
                    assert collector is not None and t_last is not None
                    while log_ns >= next_update:
                        if next_update - t_last > horizon and log_ns - next_update >= period:
                            # empty time: the state settled long ago; on to the next data
                            skip = (log_ns - next_update) // period
                            result.gaps.append(
                                {
                                    "t_s": collector.t(t_last),
                                    "duration_s": (log_ns - t_last) / NS_PER_S,
                                }
                            )
                            next_update += skip * period
                        assessment = update(next_update)
                        collector.add(assessment)
                        if observer is not None:
                            observer(assessment)
                        if calibration is not None:
                            calibration.observe(assessment)
                            new_map = calibration.poll(next_update)
                            if new_map is not None:
                                monitor.use_map(new_map)
                        next_update += period
                t_last = log_ns
                if t_min is None or log_ns < t_min:
                    t_min = log_ns
                if t_max is None or log_ns > t_max:
                    t_max = log_ns
                name = kinds.get(topic)
                if name is None:
                    name = kinds[topic] = topic.rsplit("/", 1)[-1]
                if name not in _INPUTS:
                    continue
                key = (topic, type(msg))
                if key not in shapes:
                    shapes[key] = _shape_problem(name, msg)
                    if shapes[key] is not None:
                        refusal.setdefault(topic, f"type {type_name}: {shapes[key]}")
                if shapes[key] is not None:
                    refused[topic] = refused.get(topic, 0) + 1
                    continue
                if name == PROBE_TOPIC:
                    feed.probe(msg)
                elif name == SPEED_TOPIC:
                    feed.speed(msg)
                else:  # a bare rpm value: stamped with its log time
                    feed.speed_value(msg.data, log_ns)
        except BagError as exc:  # raise-mode errors still end the analysis of this file cleanly
            result.errors.append(str(exc))
        result.errors += [str(d) for d in reader.damages]
        for topic, why in refusal.items():
            result.errors.append(
                f"{path}: topic {topic}: {why}: its {refused[topic]} messages are not "
                "analysed (not the monitor's message type)"
            )
        analysed = {t: n - refused.get(t, 0) for t, n in reader.counts.items()}
        result.errors += _missing_inputs(path, analysed)
        if not reader.damages:
            # an undamaged file read to its end holds exactly what was read: statistics
            # that say otherwise are wrong, and are not reported as messages present
            held = dict(reader.counts)
            for topic, n in reader.undecodable.items():
                held[topic] = held.get(topic, 0) + n
            for topic in sorted(set(present) | set(held)):
                if present.get(topic, 0) != held.get(topic, 0):
                    result.errors.append(
                        f"{path}: the footer statistics say {present.get(topic, 0)} messages "
                        f"on topic {topic}, the file holds {held.get(topic, 0)}: statistics "
                        "ignored"
                    )
            present = held
        for topic, n in analysed.items():
            c = result.message_counts.setdefault(topic, {"present": 0, "analysed": 0})
            c["analysed"] += n
        for topic, n in present.items():
            c = result.message_counts.setdefault(topic, {"present": 0, "analysed": 0})
            c["present"] += max(n, reader.counts.get(topic, 0))
    if collector is not None and t_last is not None and next_update is not None:
        # One last update just after the final message, so its data is assessed.
        collector.add(monitor.update(max(next_update, t_last)))
        collector.finish(t_last)
        if calibration is not None:
            final = calibration.status().to_dict()
            history = [{**h, "t_s": collector.t(h["stamp_ns"])} for h in calibration.history]
            result.calibration = {
                "history": history,
                "final": final,
                "nominal_zones_rpm": final["nominal_zones_rpm"],
                "zones_rpm": final["zones_rpm"],
            }
        # the span of the log times (a bag written backwards has no negative duration)
        if t_min is not None and t_max is not None:
            result.duration_s = (t_max - t_min) / NS_PER_S
    return result


_INPUTS = frozenset({PROBE_TOPIC, SPEED_TOPIC, SPEED_RPM_TOPIC})


def _missing_inputs(path: str | Path, counts: dict[str, int]) -> list[str]:
    """Errors naming the file and the input topic it has no messages of."""
    names = {t.rsplit("/", 1)[-1]: t for t in counts if counts[t] > 0}
    ns = next(
        (
            t.rsplit("/", 1)[0]
            for t in counts
            if t.rsplit("/", 1)[-1] in (SPEED_TOPIC, SPEED_RPM_TOPIC, PROBE_TOPIC)
        ),
        DEFAULT_NAMESPACE,
    )
    out = []
    if SPEED_TOPIC not in names and SPEED_RPM_TOPIC not in names:
        out.append(
            f"{path}: no speed messages: topic {ns}/{SPEED_TOPIC} is missing "
            "(the replay read STALE throughout)"
        )
    if PROBE_TOPIC not in names:
        out.append(
            f"{path}: no probe frames: topic {ns}/{PROBE_TOPIC} is missing "
            "(the replay read STALE throughout)"
        )
    return out


#: rosbag2's name of the k-th split file of a recording: ``<name>_<k>.mcap``.
_SPLIT_NAME = re.compile(r"^(?P<stem>.+)_(?P<k>\d+)$")


def _recording_key(path: Path) -> tuple[Any, ...] | None:
    """What makes files the splits of one recording: an explicit ``recording_id`` in the
    project metadata, else the same folder, the same rosbag2 split stem (``name_<k>``) and
    the same project metadata. None: a run of its own (not a split, or unreadable)."""
    try:
        meta = BagReader(path, on_damage="report").metadata()
    except BagError:
        return None
    project = meta.get(PROJECT_METADATA, {})
    if project.get("recording_id"):
        return ("id", project["recording_id"])
    m = _SPLIT_NAME.match(path.stem) if path.is_file() else None
    if m is None or not project:
        return None
    return ("split", str(path.parent.resolve()), m.group("stem"), tuple(sorted(project.items())))


def _start_ns(path: Path) -> int:
    try:
        start = BagReader(path, on_damage="report").summary().start_ns
    except BagError:
        start = None
    return -1 if start is None else start


def recording_runs(bags: Sequence[str | Path]) -> list[list[Path]]:
    """Split ``bags`` into runs: each bag is a run of its own, except the split files of one
    recording (see ``_recording_key``; the rosbag2 record is not compared: it differs per file),
    which make one run, chained in time order (their first message). Runs keep the
    order of their first bag on the command line."""
    runs: list[list[Path]] = []
    by_key: dict[tuple[Any, ...], list[Path]] = {}
    for b in bags:
        path = Path(b)
        key = _recording_key(path)
        if key is None:
            runs.append([path])
        elif key in by_key:
            by_key[key].append(path)
        else:
            by_key[key] = [path]
            runs.append(by_key[key])
    for run in runs:
        if len(run) > 1:
            run.sort(key=_start_ns)
    return runs
