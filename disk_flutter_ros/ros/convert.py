"""Message <-> plain data conversions (msg -> numpy in, Assessment -> msgs out)."""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from disk_flutter_msgs.msg import FlutterStatus, ProbeFrame, SafeSpeed, Spectrum, SpindleSpeed

from ..monitor import Assessment
from ..vocabulary import stamp_fields


def to_time(ns: int) -> Time:
    ns = max(int(ns), 0)
    return Time(**stamp_fields(ns))


def _finite(x: float) -> float:
    return float(x) if math.isfinite(x) else math.nan


def status_msg(a: Assessment, saw_id: str, frame_id: str = "", map_id: str = "") -> FlutterStatus:
    m = FlutterStatus()
    m.header.stamp = to_time(a.stamp_ns)
    m.header.frame_id = frame_id
    m.saw_id = saw_id
    m.level = int(a.level)
    m.state = a.state.value
    m.speed_rpm = _finite(a.speed_rpm)
    m.zone = a.zone_label
    m.zone_start_rpm = _finite(a.zone_start_rpm)
    m.zone_end_rpm = _finite(a.zone_end_rpm)
    m.distance_to_zone_rpm = _finite(a.distance_to_zone_rpm)
    m.dominant_freq_hz = _finite(a.dominant_freq_hz)
    m.matched_line = a.matched_line
    m.matched_line_freq_hz = _finite(a.matched_line_freq_hz)
    m.growth_rate_1_s = _finite(a.growth_rate_1_s)
    m.amplitude_m = _finite(a.amplitude_m)
    m.locked_in = bool(a.locked_in)
    m.message = a.message
    if hasattr(m, "map_id"):  # messages built before the field was added lack it
        m.map_id = map_id
    return m


def safe_speed_msg(a: Assessment, saw_id: str) -> SafeSpeed:
    r = a.recommendation
    m = SafeSpeed()
    m.header.stamp = to_time(a.stamp_ns)
    m.saw_id = saw_id
    m.recommended_rpm = _finite(r.recommended_rpm)
    m.window_start_rpm = _finite(r.window_start_rpm)
    m.window_end_rpm = _finite(r.window_end_rpm)
    m.margin_rpm = _finite(r.margin_rpm)
    m.direction = int(max(-1, min(1, r.direction)))
    m.stop_recommended = bool(r.stop_recommended)
    m.reason = r.reason
    if hasattr(m, "crossing"):  # messages built before the field was added lack it
        m.crossing = r.crossing
    return m


def _fmt(x: float) -> str:
    return "nan" if not math.isfinite(x) else f"{x:.6g}"


def diagnostics_msg(a: Assessment, name: str, saw_id: str, map_id: str = "") -> DiagnosticArray:
    """/diagnostics with one status; the key/values carry the safe speed (key "safe_speed_rpm")
    and the identity of the node's map (key "map_id")."""
    r = a.recommendation
    st = DiagnosticStatus()
    st.level = bytes([int(a.level)])
    st.name = name
    st.message = a.message
    st.hardware_id = saw_id
    values = {
        "state": a.state.value,
        "speed_rpm": _fmt(a.speed_rpm),
        "zone": a.zone_label,
        "distance_to_zone_rpm": _fmt(a.distance_to_zone_rpm),
        "dominant_freq_hz": _fmt(a.dominant_freq_hz),
        "matched_line": a.matched_line,
        "growth_rate_1_s": _fmt(a.growth_rate_1_s),
        "amplitude_m": _fmt(a.amplitude_m),
        "locked_in": str(bool(a.locked_in)).lower(),
        "safe_speed_rpm": _fmt(r.recommended_rpm),
        "safe_speed_direction": {-1: "below", 0: "stay", 1: "above"}.get(r.direction, "?"),
        "safe_speed_window_rpm": f"{_fmt(r.window_start_rpm)}-{_fmt(r.window_end_rpm)}",
        "safe_speed_stop_recommended": str(bool(r.stop_recommended)).lower(),
        "safe_speed_reason": r.reason,
        "safe_speed_crossing": r.crossing,
        "faults": "; ".join(a.faults),
        "map_id": map_id,
    }
    st.values = [KeyValue(key=k, value=v) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = to_time(a.stamp_ns)
    arr.status = [st]
    return arr


def spectrum_msg(a: Assessment) -> Spectrum | None:
    s = a.spectrum
    if s is None:
        return None
    m = Spectrum()
    m.header.stamp = to_time(s.end_stamp_ns)
    m.probe_id = s.probe_id
    m.speed_rpm = _finite(s.speed_rpm)
    m.freq_resolution_hz = _finite(s.resolution_hz)
    m.freq_hz = np.asarray(s.freq_hz, dtype=np.float32).tolist()
    m.amplitude_m = np.asarray(s.amplitude_m, dtype=np.float32).tolist()
    return m


def speed_msg(stamp: int, saw_id: str, speed_rpm: float) -> SpindleSpeed:
    m = SpindleSpeed()
    m.header.stamp = to_time(stamp)
    m.saw_id = saw_id
    m.speed_rpm = float(speed_rpm)
    return m


def probe_msg(
    stamp: int,
    probe_id: str,
    rate_hz: float,
    radius_m: float,
    angle_rad: float,
    samples_m: np.ndarray,
) -> ProbeFrame:
    m = ProbeFrame()
    m.header.stamp = to_time(stamp)
    m.probe_id = probe_id
    m.sample_rate_hz = float(rate_hz)
    m.radius_m = float(radius_m)
    m.angle_rad = float(angle_rad)
    m.samples_m = np.asarray(samples_m, dtype=np.float32)
    return m
