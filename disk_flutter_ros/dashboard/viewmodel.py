"""The dashboard's pure logic: received messages -> JSON view models, staleness, history.

No rclpy, no web server, no clock: messages come in as plain field dicts (the ROS bridge
copies the fields out of the messages) and every call takes ``now``, a monotonic time in
seconds, so that staleness and history are testable with injected time.

What the operator sees per saw (namespace):

- the indicator: ``ok`` (green), ``warn`` (amber), ``error`` (red) or ``stale`` (grey),
  from the status' state through :data:`disk_flutter_ros.vocabulary.STATE_LEVEL`. An
  unknown state is shown as an error, never as OK. No status for more than
  :data:`STALE_AFTER_S` seconds (or none yet) is grey, whatever the last state was;
- the current and recommended speed, the action in a few words, the reason (the
  monitor's own message and the safe-speed reason, plain text);
- the operating point and the measured peaks for the Campbell diagram;
- a history of the displayed states (including the greys of missing data).

Every string is passed through as text: escaping is the page's job (it only ever sets
``textContent``), and nothing here builds markup. Every number is finite or ``None``, so
the JSON never holds NaN or Infinity.
"""

from __future__ import annotations

import json
import math
import threading
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from ..vocabulary import STATE_LEVEL, Level, State, map_id

#: No flutter status for longer than this (s) and the saw is shown as STALE (grey).
STALE_AFTER_S = 2.0
#: How far back the state history goes (s).
HISTORY_S = 600.0
#: How far back the trail of measured dominant peaks on the Campbell diagram goes (s).
TRAIL_S = 60.0
#: At most this many history segments per saw are kept.
HISTORY_MAX = 500
#: Longest text passed on to the page (characters); longer text is cut with an ellipsis.
TEXT_MAX = 2000
#: What the node appends to its /diagnostics message about its own input health.
NODE_INPUT_MARK = "Node input:"
#: Spectral peaks shown per spectrum.
SPECTRUM_PEAKS = 5

#: Fields copied from disk_flutter_msgs/FlutterStatus.
STATUS_FIELDS = (
    "saw_id",
    "level",
    "state",
    "speed_rpm",
    "zone",
    "zone_start_rpm",
    "zone_end_rpm",
    "distance_to_zone_rpm",
    "dominant_freq_hz",
    "matched_line",
    "matched_line_freq_hz",
    "growth_rate_1_s",
    "amplitude_m",
    "locked_in",
    "message",
    "map_id",
)
#: Fields copied from disk_flutter_msgs/SafeSpeed.
SAFE_SPEED_FIELDS = (
    "saw_id",
    "recommended_rpm",
    "window_start_rpm",
    "window_end_rpm",
    "margin_rpm",
    "direction",
    "stop_recommended",
    "reason",
    "crossing",
)


class Indicator(StrEnum):
    """What the big indicator shows (also its CSS class and ``data-state``)."""

    OK = "ok"
    WARN = "warn"
    ERROR = "error"
    STALE = "stale"
    #: A fault of the monitoring itself (a sensor, a wrong map): not flutter, not OK.
    FAULT = "fault"


LEVEL_INDICATOR: dict[Level, Indicator] = {
    Level.OK: Indicator.OK,
    Level.WARN: Indicator.WARN,
    Level.ERROR: Indicator.ERROR,
    Level.STALE: Indicator.STALE,
}
INDICATOR_LABEL: dict[Indicator, str] = {
    Indicator.OK: "OK",
    Indicator.WARN: "WARN",
    Indicator.ERROR: "ERROR",
    Indicator.STALE: "STALE",
    Indicator.FAULT: "FAULT",
}
#: The headline per state, in the words of the saw line (the biggest text on the page).
HEADLINE: dict[State, str] = {
    State.OK: "Running normally",
    State.APPROACHING: "Close to an unstable speed",
    State.RESONANCE: "Resonance at a critical speed",
    State.FLUTTER: "Blade flutter",
    State.LOCKED_IN: "Blade flutter, locked in",
    State.SENSOR_FAULT: "Sensor fault: monitoring unreliable",
    State.STALE: "No sensor data: monitor blind",
}
#: Words for the wave types of a mode label such as ``RW(2,0)``.
WAVE_WORDS = {
    "FW": "forward travelling wave",
    "BW": "backward travelling wave",
    "RW": "reflected wave (a backward wave past its critical speed)",
    "ST": "standing mode",
}


def indicator_for(state: str) -> tuple[Indicator, str]:
    """Indicator of a status' state, and a note if the state is not a known one.

    An unknown state (a newer node, a corrupt message) reads as an error: bad input never
    reads as OK.
    """
    try:
        st = State(state)
    except ValueError:
        return Indicator.ERROR, f"Unknown state {state!r} from the monitor: treated as an error."
    if st is State.SENSOR_FAULT:
        return Indicator.FAULT, ""
    return LEVEL_INDICATOR[STATE_LEVEL[st]], ""


def mode_words(label: str) -> str:
    """Plain words for a mode label: ``RW(2,0)`` -> ``reflected wave (...), 2 nodal
    diameters``; ``""`` when it is not one."""
    import re

    m = re.fullmatch(r"\s*(FW|BW|RW|ST)\((\d+),(\d+)\)\s*", label)
    if not m:
        return ""
    wave, n, s_ = m.group(1), int(m.group(2)), int(m.group(3))
    if wave == "ST" and n == 0 and s_ == 0:
        return "umbrella mode (the whole rim moves together)"
    parts = [WAVE_WORDS[wave], f"{n} nodal diameter{'s' if n != 1 else ''}"]
    if s_:
        parts.append(f"{s_} nodal circle{'s' if s_ != 1 else ''}")
    return ", ".join(parts)


def zone_words(zone_label: str) -> str:
    """Plain words for a zone label ``A(n,s)+B(m,t) lo-hi rpm``: which waves meet."""
    modes = zone_label.split(" ", 1)[0].split("+")
    words = [w for w in (mode_words(m) for m in modes) if w]
    if len(words) != 2:
        return ""
    return f"where the {words[0].split(' (')[0]} meets the {words[1].split(' (')[0]}"


def num(x: Any) -> float | None:
    """A finite float, or None (NaN, infinity, missing or not a number)."""
    if isinstance(x, bool):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def text(x: Any, limit: int = TEXT_MAX) -> str:
    """A string for the page (as is: the page shows it as text), cut to ``limit`` chars."""
    s = x if isinstance(x, str) else ("" if x is None else str(x))
    return s if len(s) <= limit else s[: limit - 1] + "…"


def fmt(x: float | None, unit: str, digits: int = 0) -> str:
    return "—" if x is None else f"{x:.{digits}f} {unit}".rstrip()


def fmt_age(age_s: float) -> str:
    if age_s < 120:
        return f"{age_s:.1f} s"
    if age_s < 7200:
        return f"{age_s / 60:.0f} min"
    return f"{age_s / 3600:.1f} h"


def spectrum_peaks(
    freq_hz: Sequence[float] | np.ndarray,
    amplitude_m: Sequence[float] | np.ndarray,
    count: int = SPECTRUM_PEAKS,
    rel_floor: float = 0.1,
) -> list[tuple[float, float, float]]:
    """The ``count`` largest local maxima of a spectrum: (freq_hz, amplitude_m, relative).

    A peak is a bin not below its left and above its right neighbour, at least
    ``rel_floor`` of the largest amplitude; the 0 Hz bin is skipped. Relative amplitude is
    to the largest peak (1.0). Non-finite bins are ignored; bad input gives no peaks.
    """
    f = np.asarray(freq_hz, dtype=float).ravel()
    a = np.asarray(amplitude_m, dtype=float).ravel()
    if f.size != a.size or f.size < 3:
        return []
    a = np.where(np.isfinite(a) & np.isfinite(f), a, 0.0)
    top = float(a.max())
    if not top > 0.0:
        return []
    mid = a[1:-1]
    is_peak = (mid >= a[:-2]) & (mid > a[2:]) & (mid >= rel_floor * top) & (f[1:-1] > 0.0)
    idx = np.nonzero(is_peak)[0] + 1
    idx = idx[np.argsort(-a[idx], kind="stable")][:count]
    best = float(a[idx].max()) if idx.size else 1.0
    return [(float(f[i]), float(a[i]), float(a[i]) / best) for i in idx]


@dataclass
class _Stamped:
    t: float
    fields: dict[str, Any]


@dataclass
class _Segment:
    cls: Indicator
    state: str
    start: float
    end: float


@dataclass
class SawTracker:
    """Everything received for one saw namespace, and its view at a time ``now``."""

    namespace: str
    stale_after_s: float = STALE_AFTER_S
    #: Identity of the map this dashboard draws (vocabulary.map_id); "" = unknown.
    map_id: str = ""
    status: _Stamped | None = None
    #: When the last status with live data (any state but STALE) arrived.
    live_t: float | None = None
    safe_speed: _Stamped | None = None
    speed: tuple[float, float] | None = None  # (t, rpm) of the last spindle_speed
    spectrum: tuple[float, float | None, list[tuple[float, float, float]]] | None = None
    diagnostic: _Stamped | None = None
    #: The live calibration's status (calibrate:=true), as parsed by calibration_view.
    calibration: dict[str, Any] | None = None
    status_count: int = 0
    trail: deque[tuple[float, float, float]] = field(default_factory=lambda: deque(maxlen=1200))
    history: list[_Segment] = field(default_factory=list)

    # -- inputs -------------------------------------------------------------------------
    def on_status(self, fields: Mapping[str, Any], now: float) -> None:
        f = {k: fields.get(k) for k in STATUS_FIELDS}
        self.status = _Stamped(now, f)
        self.status_count += 1
        rpm, freq = num(f["speed_rpm"]), num(f["dominant_freq_hz"])
        if rpm is not None and freq is not None and freq > 0.0:
            self.trail.append((now, rpm, freq))
        if text(f["state"]) != State.STALE.value:
            self.live_t = now
        node_map = text(f.get("map_id"), 64)
        if self.map_id and node_map and node_map != self.map_id:
            self._record(Indicator.FAULT, "MAP MISMATCH", now)  # as view() shows it
            return
        cls, _ = indicator_for(text(f["state"]))
        self._record(cls, text(f["state"], 40), now)

    def on_safe_speed(self, fields: Mapping[str, Any], now: float) -> None:
        self.safe_speed = _Stamped(now, {k: fields.get(k) for k in SAFE_SPEED_FIELDS})

    def on_speed(self, speed_rpm: Any, now: float) -> None:
        rpm = num(speed_rpm)
        if rpm is not None:
            self.speed = (now, rpm)

    def on_spectrum(
        self,
        speed_rpm: Any,
        freq_hz: Sequence[float] | np.ndarray,
        amplitude_m: Sequence[float] | np.ndarray,
        now: float,
    ) -> None:
        self.spectrum = (now, num(speed_rpm), spectrum_peaks(freq_hz, amplitude_m))

    def on_diagnostic(self, level: Any, name: Any, message: Any, now: float) -> None:
        self.diagnostic = _Stamped(now, {"level": level, "name": name, "message": message})

    def on_calibration(self, data: Any, now: float) -> None:
        view = calibration_view(data)
        if view is not None:
            self.calibration = view

    # -- history ------------------------------------------------------------------------
    def _record(self, cls: Indicator, state: str, now: float) -> None:
        h = self.history
        if h and h[-1].cls == cls and h[-1].state == state:
            h[-1].end = max(h[-1].end, now)
        else:
            if h:
                h[-1].end = max(h[-1].end, now)
            h.append(_Segment(cls, state, now, now))
        cut = now - HISTORY_S
        while h and (h[0].end < cut or len(h) > HISTORY_MAX):
            h.pop(0)

    # -- the view -----------------------------------------------------------------------
    def view(self, now: float) -> dict[str, Any]:
        """The JSON view model at ``now`` (s, monotonic); records the shown state."""
        st = self.status
        topic = f"{self.namespace}/flutter_status"
        f: dict[str, Any] = st.fields if st is not None else dict.fromkeys(STATUS_FIELDS)
        state = text(f["state"], 40)
        reason: list[str] = []
        age = None if st is None else max(now - st.t, 0.0)
        fresh = st is not None and age is not None and age <= self.stale_after_s
        node_map = text(f.get("map_id"), 64)
        mismatch = bool(fresh and self.map_id and node_map and node_map != self.map_id)
        if st is None:
            cls, state_label = Indicator.STALE, "NO STATUS"
            headline = "Waiting for the monitor"
            reason.append(
                f"No flutter status received yet on {topic}: is the monitor node running "
                "in this namespace?"
            )
        elif not fresh:
            assert age is not None
            cls, state_label = Indicator.STALE, "NO STATUS"
            headline = "No status from the monitor"
            reason.append(
                f"No flutter status for {fmt_age(age)} (the last one said {state or '?'}): the "
                "monitor node is down or unreachable. Do not rely on this display."
            )
        else:
            cls, note = indicator_for(state)
            state_label = state or "?"
            try:
                headline = HEADLINE[State(state)]
            except ValueError:
                headline = "Unknown state"
            if note:
                reason.append(note)
            if text(f["message"]):
                reason.append(text(f["message"]))
        if mismatch:
            # The drawing and the words would describe another disk than the node's.
            cls, state_label = Indicator.FAULT, "MAP MISMATCH"
            headline = "Wrong map on this display"
            reason.insert(
                0,
                f"The monitor runs the map {node_map}, this dashboard shows the map "
                f"{self.map_id}: its Campbell diagram and zones are of another disk. Restart "
                "the dashboard with the monitor's map (--map). The monitor's state was "
                f"{state or '?'}.",
            )
        self._record(cls, state_label, now)

        # Live data: the node's values are only current while its state is not STALE.
        live = fresh and state != State.STALE.value
        data_age = None if self.live_t is None else max(now - self.live_t, 0.0)

        ss = self.safe_speed
        safe = ss.fields if ss is not None and now - ss.t <= self.stale_after_s else None
        speed: float | None = None
        speed_age: float | None = None
        speed_stale = False
        if self.speed is not None and now - self.speed[0] <= self.stale_after_s:
            speed = self.speed[1]
        elif st is not None:
            # The node's last speed: current only while the node has live data.
            speed = num(f["speed_rpm"])
            if speed is not None and not live:
                speed_stale = True
                speed_age = max(now - self.speed[0], 0.0) if self.speed is not None else data_age
                if speed_age is None:
                    speed_age = age
        advice, recommended, window = self._advice(safe if fresh else None, speed)
        if recommended is not None and cls is Indicator.STALE:  # blind node: advice from old data
            advice = "Data stale; last advice: " + advice
        advice_reason = text(safe["reason"]) if fresh and safe is not None else ""
        crossing = text(safe.get("crossing")) if fresh and safe is not None else ""
        if crossing:
            # Said once, under the advice: not again in its reason or in the message.
            advice_reason = advice_reason.replace(f"; {crossing}", "")
            reason = [r.replace(f" ({crossing})", "") for r in reason]

        dom = num(f["dominant_freq_hz"]) if live and not mismatch else None
        status_rpm = num(f["speed_rpm"])
        stale_values = st is not None and not live
        values_age = data_age if data_age is not None else age

        return {
            "namespace": self.namespace,
            "saw_id": text(f["saw_id"], 100) or self.namespace.strip("/"),
            "indicator": cls.value,
            "label": INDICATOR_LABEL[cls],
            "state": state_label,
            "state_line": state_label
            if INDICATOR_LABEL[cls] == state_label
            else f"{state_label} · {INDICATOR_LABEL[cls]}",
            "fresh": fresh,
            "live": bool(live),
            "received": self.status_count,
            "age_s": None if age is None else round(age, 3),
            "data_age_s": None if data_age is None else round(data_age, 3),
            "headline": headline,
            "advice": advice,
            "advice_reason": advice_reason,
            "crossing": crossing,
            "reason": reason,
            "speed_rpm": speed,
            "speed_text": fmt(speed, "rpm"),
            "speed_stale": speed_stale,
            "speed_age_text": f"{fmt_age(speed_age)} old" if speed_age is not None else "",
            "recommended_rpm": recommended,
            "recommended_text": fmt(recommended, "rpm"),
            "window_rpm": window,
            "window_text": ("—" if window is None else f"{window[0]:.0f} – {window[1]:.0f} rpm"),
            "stop": bool(safe is not None and fresh and safe["stop_recommended"] is True),
            "zone": self._zone(f) if st is not None and not mismatch else None,
            "map_mismatch": mismatch,
            "map_id": node_map,
            "details": self._details(f, st is not None, age, data_age, live),
            "details_stale": bool(stale_values),
            "details_age_text": ""
            if not stale_values or values_age is None
            else (f"values {fmt_age(values_age)} old"),
            "peaks": self._peaks(
                now, dom, status_rpm if not mismatch else None, live and not mismatch
            ),
            "advice_stale": bool(recommended is not None and cls is Indicator.STALE),
            "calibration": self.calibration if not mismatch else None,
            "history": [
                {
                    "cls": s.cls.value,
                    "state": s.state,
                    "start_ago_s": round(now - s.start, 3),
                    "end_ago_s": round(max(now - s.end, 0.0), 3),
                }
                for s in self.history
            ],
        }

    def _advice(
        self, safe: dict[str, Any] | None, speed: float | None = None
    ) -> tuple[str, float | None, tuple[float, float] | None]:
        """The advice in words with the change, e.g. ``Lower by 117 rpm to 2339 rpm``."""
        if safe is None:
            return "", None, None
        rec = num(safe["recommended_rpm"])
        lo, hi = num(safe["window_start_rpm"]), num(safe["window_end_rpm"])
        window = (lo, hi) if lo is not None and hi is not None else None
        direction = num(safe["direction"])
        if safe["stop_recommended"] is True:
            return "STOP THE SAW: no stable speed within the operating limits", rec, window
        if rec is None:
            return "No speed recommendation (speed unknown)", None, window
        by = f" by {abs(rec - speed):.0f} rpm" if speed is not None else ""
        if direction is not None and direction < 0:
            return f"Lower{by} to {rec:.0f} rpm", rec, window
        if direction is not None and direction > 0:
            return f"Raise{by} to {rec:.0f} rpm", rec, window
        return "Keep this speed", rec, window

    @staticmethod
    def _zone(f: Mapping[str, Any]) -> dict[str, Any] | None:
        lo, hi = num(f["zone_start_rpm"]), num(f["zone_end_rpm"])
        if not text(f["zone"]) or lo is None or hi is None:
            return None
        return {"label": text(f["zone"], 100), "start_rpm": lo, "end_rpm": hi}

    @staticmethod
    def _details(
        f: Mapping[str, Any],
        have: bool,
        age: float | None,
        data_age: float | None = None,
        live: bool = True,
    ) -> list[list[str]]:
        if not have:
            return []
        lo, hi = num(f["zone_start_rpm"]), num(f["zone_end_rpm"])
        zone_label = text(f["zone"], 100)
        zone = zone_label or "—"
        if zone != "—" and lo is not None and hi is not None and not zone.endswith("rpm"):
            zone += f" ({lo:.0f} – {hi:.0f} rpm)"  # the monitor's labels carry the range
        if zone_label and (words := zone_words(zone_label)):
            zone += f": {words}"
        dist = num(f["distance_to_zone_rpm"])
        amp = num(f["amplitude_m"])
        matched = text(f["matched_line"], 100)
        line = matched or "none"
        lf = num(f["matched_line_freq_hz"])
        if line != "none" and lf is not None:
            line += f" (predicted {lf:.2f} Hz)"
        if matched and (words := mode_words(matched)):
            line += f": {words}"
        if live:
            data = "live"
        elif data_age is None:
            data = "no live data received yet"
        else:
            data = f"{fmt_age(data_age)} old (the monitor has no current data)"
        return [
            ["Nearest zone", zone],
            ["Distance to zone", fmt(dist, "rpm")],
            ["Dominant peak", fmt(num(f["dominant_freq_hz"]), "Hz", 2)],
            ["Matched line", line],
            ["Growth rate", fmt(num(f["growth_rate_1_s"]), "1/s", 3)],
            ["Amplitude", "—" if amp is None else f"{amp * 1e6:.1f} µm"],
            ["Locked in", "yes" if f["locked_in"] is True else "no"],
            ["Measured values", data],
            ["Last status", "—" if age is None else f"{fmt_age(age)} ago"],
        ]

    def _peaks(
        self, now: float, dom: float | None, rpm: float | None, live: bool = True
    ) -> dict[str, Any]:
        # Without live data nothing measured is drawn: no old operating point, no trail.
        trail = [(t, r, fr) for t, r, fr in self.trail if now - t <= TRAIL_S] if live else []
        step = max(1, len(trail) // 200)
        spec: list[list[float]] = []
        if self.spectrum is not None and now - self.spectrum[0] <= self.stale_after_s:
            s_rpm = self.spectrum[1] if self.spectrum[1] is not None else rpm
            if s_rpm is not None:
                spec = [[s_rpm, fr, rel] for fr, _, rel in self.spectrum[2]]
        return {
            "dominant": None if dom is None or rpm is None or dom <= 0 else [rpm, dom],
            "trail": [[r, fr, round(now - t, 2)] for t, r, fr in trail[::step]],
            "spectrum": spec,
        }

    def diagnostic_view(self, now: float) -> dict[str, Any] | None:
        d = self.diagnostic
        if d is None:
            return None
        lv = d.fields["level"]
        if isinstance(lv, bytes | bytearray):
            lv = lv[0] if lv else None
        level = num(lv)
        try:
            cls = LEVEL_INDICATOR[Level(int(level))] if level is not None else Indicator.ERROR
        except ValueError:
            cls = Indicator.ERROR
        # The status message is shown once (under "Why"): here only what /diagnostics
        # adds to it (e.g. the node's input health).
        message = text(d.fields["message"])
        said = text(self.status.fields.get("message")) if self.status is not None else ""
        if said and message.startswith(said):
            extra = message[len(said) :].strip()
        elif NODE_INPUT_MARK in message:  # a status message of a moment ago, then the health
            extra = message[message.index(NODE_INPUT_MARK) :]
        elif self.status is not None:
            extra = ""  # the status message (of its moment): shown under "Why"
        else:
            extra = message
        return {
            "indicator": cls.value,
            "label": INDICATOR_LABEL[cls],
            "name": text(d.fields["name"], 200),
            "message": extra,
            "age_s": round(max(now - d.t, 0.0), 3),
        }


class DashboardHub:
    """Thread-safe store of every saw's tracker: the ROS thread writes, the server reads."""

    def __init__(
        self, namespaces: Iterable[str], stale_after_s: float = STALE_AFTER_S, map_id: str = ""
    ) -> None:
        self._lock = threading.Lock()
        self.namespaces = tuple(namespaces)
        if not self.namespaces:
            raise ValueError("namespaces: at least one saw namespace is needed")
        self.stale_after_s = stale_after_s
        self.map_id = map_id
        self._saws = {ns: SawTracker(ns, stale_after_s, map_id) for ns in self.namespaces}

    def _saw(self, ns: str) -> SawTracker | None:
        return self._saws.get(ns)

    def on_status(self, ns: str, fields: Mapping[str, Any], now: float) -> None:
        with self._lock:
            if (s := self._saw(ns)) is not None:
                s.on_status(fields, now)

    def on_safe_speed(self, ns: str, fields: Mapping[str, Any], now: float) -> None:
        with self._lock:
            if (s := self._saw(ns)) is not None:
                s.on_safe_speed(fields, now)

    def on_speed(self, ns: str, speed_rpm: Any, now: float) -> None:
        with self._lock:
            if (s := self._saw(ns)) is not None:
                s.on_speed(speed_rpm, now)

    def on_spectrum(
        self,
        ns: str,
        speed_rpm: Any,
        freq_hz: Sequence[float] | np.ndarray,
        amplitude_m: Sequence[float] | np.ndarray,
        now: float,
    ) -> None:
        saw = self._saw(ns)  # the dict of trackers never changes after __init__
        if saw is None:
            return
        peaks = spectrum_peaks(freq_hz, amplitude_m)  # outside the lock: numpy work
        with self._lock:
            saw.spectrum = (now, num(speed_rpm), peaks)

    def on_calibration(self, ns: str, data: Any, now: float) -> None:
        with self._lock:
            if (s := self._saw(ns)) is not None:
                s.on_calibration(data, now)

    def on_diagnostic(self, level: Any, name: Any, message: Any, now: float) -> None:
        """A /diagnostics status, given to the saw whose namespace its name starts with."""
        n = text(name, 500)
        with self._lock:
            for ns in sorted(self._saws, key=len, reverse=True):
                if n.startswith(ns.rstrip("/") + "/"):
                    self._saws[ns].on_diagnostic(level, n, message, now)
                    return

    def snapshot(self, now: float) -> dict[str, Any]:
        """The update pushed to every page: one view per saw, in the configured order."""
        with self._lock:
            saws = []
            for ns in self.namespaces:
                s = self._saws[ns]
                v = s.view(now)
                v["diagnostic"] = s.diagnostic_view(now)
                saws.append(v)
        return {"type": "update", "stale_after_s": self.stale_after_s, "saws": saws}


#: Longest calibration status text parsed, and most zones kept of it.
CALIBRATION_TEXT_MAX = 65536
CALIBRATION_ZONES_MAX = 32


def _zone_pairs(raw: Any) -> list[list[float]]:
    out: list[list[float]] = []
    if not isinstance(raw, list):
        return out
    for z in raw[:CALIBRATION_ZONES_MAX]:
        if isinstance(z, list) and len(z) == 2:
            a, b = num(z[0]), num(z[1])
            if a is not None and b is not None and a <= b:
                out.append([a, b])
    return out


def calibration_view(data: Any) -> dict[str, Any] | None:
    """The live calibration's JSON status (the node's ``calibration`` topic) as the page
    shows it: state, the nominal and the calibrated flutter zones (rpm), the estimates in
    words. None for text that is not such a status (too long, not JSON, not an object)."""
    if not isinstance(data, str) or len(data) > CALIBRATION_TEXT_MAX:
        return None
    try:
        d = json.loads(data)
    except (ValueError, RecursionError):
        return None
    if not isinstance(d, dict):
        return None
    words = []
    est = d.get("estimates")
    if isinstance(est, dict):
        for name, e in list(est.items())[:8]:
            if not isinstance(e, dict):
                continue
            v, sd = num(e.get("value")), num(e.get("std"))
            label = text(name, 40)
            words.append(
                f"{label} {v:.4g} ± {sd:.2g}" if v is not None and sd is not None else f"{label} —"
            )
    state = text(d.get("state"), 20)
    return {
        "state": state,
        "zones_rpm": _zone_pairs(d.get("zones_rpm")),
        "nominal_zones_rpm": _zone_pairs(d.get("nominal_zones_rpm")),
        "text": f"Calibration {state or '?'}: " + ("; ".join(words) or "no estimate yet"),
    }


def _round(x: float, digits: int) -> float | None:
    return round(x, digits) if math.isfinite(x) else None


def nice_ceiling(x: float) -> float:
    """The next 1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k at or above ``x`` (> 0)."""
    if not x > 0:
        return 1.0
    k = math.floor(math.log10(x))
    for m in (1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0):
        if m * 10**k >= x * (1 - 1e-9):
            return m * 10**k
    return 10.0 ** (k + 1)


def campbell_view(fmap: Any) -> dict[str, Any]:
    """The Campbell diagram of a FlutterMap as plain JSON data for the page.

    Branches (label, speed_rpm, freq_hz, wave per point), zones (kind, edges, frequency,
    modes), critical speeds, the speed range and a default frequency range that shows the
    zones (three times the highest zone frequency, at least 20 Hz).
    """
    branches = []
    fmax = 0.0
    for b in fmap.branches:
        rpm = [_round(float(x), 1) for x in b.speed_rpm]
        freq = [_round(float(x), 3) for x in b.freq_hz]
        fmax = max(fmax, max((x for x in freq if x is not None), default=0.0))
        branches.append(
            {"label": text(b.label, 40), "rpm": rpm, "freq": freq, "wave": list(b.wave)}
        )
    zones = [
        {
            "kind": text(z.kind, 40),
            "start_rpm": _round(z.start_rpm, 1),
            "end_rpm": _round(z.end_rpm, 1),
            "frequency_hz": _round(z.frequency_hz, 3),
            "peak_rpm": _round(z.peak_rpm, 1),
            "growth_1_s": _round(z.max_growth_rate_1_s, 4),
            "modes": [text(m, 40) for m in z.modes],
            "open_end": bool(z.open_end),
            "open_start": bool(z.open_start),
        }
        for z in fmap.zones
    ]
    zone_f = max((z.frequency_hz for z in fmap.zones if math.isfinite(z.frequency_hz)), default=0)
    critical = [
        {"label": f"({c.n},{c.s})", "rpm": _round(c.rpm, 1)}
        for c in fmap.critical_speeds
        if math.isfinite(c.rpm)
    ]
    return {
        "disk": text(fmap.model.name, 200),
        "map_id": map_id(fmap.model_sha256),
        "max_rpm": float(fmap.max_rpm),
        "freq_max_hz": nice_ceiling(fmax),
        "default_freq_max_hz": nice_ceiling(max(3.0 * zone_f, 20.0)),
        "branches": branches,
        "zones": zones,
        "critical": critical,
    }
