"""The shared vocabulary: wave labels, alarm states and levels, topic names, time units.

Everything that more than one layer spells out lives here, once.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum
from typing import Any


class Wave(StrEnum):
    """Kind of travelling wave a Campbell-diagram branch belongs to (space-fixed frame).

    FW: forward wave, frequency omega_ns + n*Omega.
    BW: backward wave, frequency omega_ns - n*Omega, before its critical speed.
    RW: reflected wave, a backward wave past its critical speed (n*Omega - omega_ns).
    ST: standing (axisymmetric, n = 0) mode: no travelling direction.
    """

    FW = "FW"
    BW = "BW"
    RW = "RW"
    ST = "ST"


class ZoneKind(StrEnum):
    """Kind of instability zone: FLUTTER (a complex pair with sigma > 0: the travelling
    waves of two modes merge) or DIVERGENCE (a real eigenvalue > 0: a backward wave
    past its critical speed standing still)."""

    FLUTTER = "flutter"
    DIVERGENCE = "divergence"


class PeakKind(StrEnum):
    """What explains a measured spectral peak: a predicted LINE of the map, RUNOUT (a
    multiple of the running speed), or nothing (UNEXPLAINED)."""

    LINE = "line"
    RUNOUT = "runout"
    UNEXPLAINED = "unexplained"


def mode_label(wave: Wave | str, n: int, s: int) -> str:
    """Human label of a branch, e.g. ``"BW(2,0)"``."""
    return f"{Wave(wave).value}({n},{s})"


def mode_key(n: int, s: int) -> str:
    """Key of a mode in JSON maps: ``"n,s"``, e.g. ``"2,0"``."""
    return f"{n},{s}"


class State(StrEnum):
    """Alarm state of the monitor (what the saw line sees)."""

    OK = "OK"
    APPROACHING = "APPROACHING"
    FLUTTER = "FLUTTER"
    LOCKED_IN = "LOCKED_IN"
    RESONANCE = "RESONANCE"
    STALE = "STALE"
    SENSOR_FAULT = "SENSOR_FAULT"


class Level(IntEnum):
    """Diagnostic level, numerically equal to diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


#: The diagnostic level each state maps to. No data is never OK.
STATE_LEVEL: dict[State, Level] = {
    State.OK: Level.OK,
    State.APPROACHING: Level.WARN,
    State.RESONANCE: Level.WARN,
    State.FLUTTER: Level.ERROR,
    State.LOCKED_IN: Level.ERROR,
    State.SENSOR_FAULT: Level.ERROR,
    State.STALE: Level.STALE,
}

#: Hex digits of the disk model's SHA-256 that identify a flutter map (status, /diagnostics,
#: dashboard, replay --map).
MAP_ID_DIGITS = 16


def map_id(model_sha256: str) -> str:
    """The short identity of a map from its model's SHA-256 (hex)."""
    return model_sha256[:MAP_ID_DIGITS]


#: The simulator's named scenarios (the keys of disk_flutter_ros.sim.scenarios.SCENARIOS,
#: in this order: a test checks it), for command lines that must not import the simulator.
SCENARIO_NAMES = (
    "runup-through-zone",
    "steady-stable",
    "lock-in",
    "sensor-fault",
    "critical-pass",
    "cutting",
    "saturating-flutter",
    "heating",
)

# -- time: stamps are integer nanoseconds inside ---------------------------------------------
NS_PER_S = 1_000_000_000


def stamp_ns(stamp: Any) -> int:
    """A ROS stamp (``builtin_interfaces/Time``: ``sec``, ``nanosec``, from rclpy or a bag
    reader) as integer ns."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def stamp_fields(ns: int) -> dict[str, int]:
    """Integer ns as the fields of a ROS stamp (``sec``, ``nanosec``)."""
    return {"sec": ns // NS_PER_S, "nanosec": ns % NS_PER_S}


# -- ROS names (relative topics live in the saw's namespace) ---------------------------------
DEFAULT_NAMESPACE = "/saw1"
DEFAULT_SAW_ID = "saw1"
NODE_NAME = "flutter_monitor"
SIM_NODE_NAME = "saw_simulator"
SPEED_TOPIC = "spindle_speed"  # disk_flutter_msgs/SpindleSpeed
SPEED_RPM_TOPIC = "spindle_speed_rpm"  # std_msgs/Float64, rpm (lines that only have that)
PROBE_TOPIC = "probes"  # disk_flutter_msgs/ProbeFrame
STATUS_TOPIC = "flutter_status"  # disk_flutter_msgs/FlutterStatus, latched
SAFE_SPEED_TOPIC = "safe_speed"  # disk_flutter_msgs/SafeSpeed, latched
SPECTRUM_TOPIC = "spectrum"  # disk_flutter_msgs/Spectrum (optional)
CALIBRATION_TOPIC = "calibration"  # std_msgs/String (JSON), latched; with calibrate:=true
DIAGNOSTICS_TOPIC = "/diagnostics"  # diagnostic_msgs/DiagnosticArray
CLOCK_TOPIC = "/clock"  # rosgraph_msgs/Clock
