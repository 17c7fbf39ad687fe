"""ROS parameters of the monitoring node: declared with descriptors, turned into configs.

Node parameters (read-only at run time): ``saw_id``, ``map_file`` (a FlutterMap JSON),
``disk_file`` (a disk TOML: compute the map at start-up, or check the map was made for
it), ``update_rate_hz``, ``diagnostics_rate_hz``, ``publish_spectrum``,
``float64_speed`` (also subscribe to std_msgs/Float64 rpm on ``spindle_speed_rpm``).
Every :class:`~disk_flutter_ros.monitor.MonitorConfig` field is a parameter
``monitor.<field>``; those may be changed at run time, and are validated as a whole by
``MonitorConfig`` (an invalid value is rejected with the reason, the old value stays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.node import Node

from ..errors import ConfigError
from ..monitor import MonitorConfig
from ..monitor.config import descriptions, ranges
from ..vocabulary import DEFAULT_SAW_ID

MONITOR_PREFIX = "monitor."


@dataclass(frozen=True)
class NodeConfig:
    """Node-level settings (validated)."""

    saw_id: str = DEFAULT_SAW_ID
    map_file: str = ""
    disk_file: str = ""
    update_rate_hz: float = 10.0
    diagnostics_rate_hz: float = 2.0
    publish_spectrum: bool = False
    float64_speed: bool = False

    def __post_init__(self) -> None:
        if not self.saw_id or not isinstance(self.saw_id, str):
            raise ConfigError("saw_id", self.saw_id, "must be a non-empty string")
        for name, lo, hi in (("update_rate_hz", 0.5, 100.0), ("diagnostics_rate_hz", 0.1, 50.0)):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and lo <= v <= hi):
                raise ConfigError(name, v, f"must be in [{lo}, {hi}]")


_NODE_DOC = {
    "saw_id": "Identifier of the saw, copied into every status message",
    "map_file": "FlutterMap JSON to load; empty: compute the map of disk_file at start-up",
    "disk_file": "Disk description (TOML); empty: the embedded default disk",
    "update_rate_hz": "Rate of monitor updates and status publications (Hz)",
    "diagnostics_rate_hz": "Rate of /diagnostics publications (Hz); also sent on change",
    "publish_spectrum": "Publish the live spectrum of the dominant probe",
    "float64_speed": "Also accept std_msgs/Float64 speed in rpm on spindle_speed_rpm",
}
_RANGES = {"update_rate_hz": (0.5, 100.0), "diagnostics_rate_hz": (0.1, 50.0)}


def _ptype(value: Any) -> int:
    if isinstance(value, bool):
        return int(ParameterType.PARAMETER_BOOL)
    if isinstance(value, int):
        return int(ParameterType.PARAMETER_INTEGER)
    if isinstance(value, float):
        return int(ParameterType.PARAMETER_DOUBLE)
    if isinstance(value, list | tuple):
        return int(ParameterType.PARAMETER_STRING_ARRAY)
    return int(ParameterType.PARAMETER_STRING)


def declare(node: Node) -> None:
    """Declare every node and monitor parameter with a descriptor."""
    defaults = NodeConfig()
    for f in fields(NodeConfig):
        value = getattr(defaults, f.name)
        desc = ParameterDescriptor(
            name=f.name, type=_ptype(value), description=_NODE_DOC[f.name], read_only=True
        )
        if f.name in _RANGES:
            lo, hi = _RANGES[f.name]
            desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi)]
        node.declare_parameter(f.name, value, desc)
    mon = MonitorConfig().to_dict()
    rules, docs = ranges(), descriptions()
    for name, value in mon.items():
        if isinstance(value, tuple):
            value = list(value)
        desc = ParameterDescriptor(
            name=MONITOR_PREFIX + name,
            type=_ptype(value),
            description=docs[name],
            additional_constraints=rules[name].describe() if name in rules else "",
            dynamic_typing=isinstance(value, list),
        )
        rule = rules.get(name)
        if rule is not None and rule.integer:
            desc.integer_range = [
                IntegerRange(from_value=int(rule.lo), to_value=int(rule.hi), step=1)
            ]
        elif rule is not None and math.isfinite(rule.hi):
            # inclusive in ROS: an open bound's own value passes the range and is then
            # refused by MonitorConfig's check (with its reason), like any invalid value
            desc.floating_point_range = [
                FloatingPointRange(from_value=rule.lo, to_value=rule.hi, step=0.0)
            ]
        node.declare_parameter(MONITOR_PREFIX + name, value, desc)


def node_config(node: Node) -> NodeConfig:
    return NodeConfig(**{f.name: node.get_parameter(f.name).value for f in fields(NodeConfig)})


def monitor_values(node: Node) -> dict[str, Any]:
    out = {}
    for name in MonitorConfig().to_dict():
        value = node.get_parameter(MONITOR_PREFIX + name).value
        out[name] = list(value) if isinstance(value, list | tuple) else value
    return out


def monitor_config(values: dict[str, Any]) -> MonitorConfig:
    """MonitorConfig from parameter values (raises ConfigError naming the field)."""
    if isinstance(values.get("expected_probes"), list):
        values = {**values, "expected_probes": [str(p) for p in values["expected_probes"] if p]}
    return MonitorConfig.from_dict(values)
