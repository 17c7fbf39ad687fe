"""The monitoring node: a thin rclpy adapter around the pure Monitor.

msg -> numpy -> Monitor.on_speed / on_probe_frame; a timer on the node's clock (so
use_sim_time replay works) calls Monitor.update(now) and publishes the Assessment as the
latched flutter status, the latched safe-speed recommendation, /diagnostics and,
optionally, the spectrum. Topics are relative: run the node in a namespace per saw.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from disk_flutter_msgs.msg import FlutterStatus, ProbeFrame, SafeSpeed, Spectrum, SpindleSpeed
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from ..errors import ConfigError, DiskFlutterError
from ..monitor import Assessment, Monitor
from ..solver.flutter_map import FlutterMap
from ..vocabulary import (
    DEFAULT_NAMESPACE,
    DIAGNOSTICS_TOPIC,
    NODE_NAME,
    PROBE_TOPIC,
    SAFE_SPEED_TOPIC,
    SPECTRUM_TOPIC,
    SPEED_RPM_TOPIC,
    SPEED_TOPIC,
    STATUS_TOPIC,
)
from . import convert, params, qos


def load_flutter_map(cfg: params.NodeConfig, log: Any = None) -> FlutterMap:
    """The map the node runs on: the map file (checked against disk_file if both are
    given), else the map of disk_file (or of the embedded default disk) computed now."""
    from ..solver.analysis import compute_map
    from ..solver.diskfile import load_disk

    if cfg.map_file:
        fmap = FlutterMap.load(cfg.map_file)
        if cfg.disk_file:
            disk = load_disk(cfg.disk_file)
            if disk != fmap.model:
                raise DiskFlutterError(
                    f"map_file {cfg.map_file} was made for another disk than disk_file "
                    f"{cfg.disk_file} ({fmap.model.name!r} vs {disk.name!r}): refusing to run"
                )
        return fmap
    model = load_disk(cfg.disk_file or None)
    if log is not None:
        log.info(f"computing the flutter map of {model.name!r} (no map_file given)")
    return compute_map(model)


class MonitorNode(Node):
    """rclpy adapter: subscriptions in, publications out, the clock for the Monitor."""

    def __init__(self, fmap: FlutterMap | None = None, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", DEFAULT_NAMESPACE)  # --ros-args -r __ns:=... overrides
        super().__init__(NODE_NAME, **kwargs)
        params.declare(self)
        self.cfg = params.node_config(self)
        self.fmap = fmap if fmap is not None else load_flutter_map(self.cfg, self.get_logger())
        self.monitor = Monitor(self.fmap, params.monitor_config(params.monitor_values(self)))
        self._last_state: str | None = None
        self._in_zone = False
        self._last_diag_ns = -(10**18)

        self.pub_status = self.create_publisher(FlutterStatus, STATUS_TOPIC, qos.LATCHED)
        self.pub_safe = self.create_publisher(SafeSpeed, SAFE_SPEED_TOPIC, qos.LATCHED)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, qos.DIAGNOSTICS)
        self.pub_spectrum = (
            self.create_publisher(Spectrum, SPECTRUM_TOPIC, qos.SENSOR)
            if self.cfg.publish_spectrum
            else None
        )
        self.create_subscription(SpindleSpeed, SPEED_TOPIC, self._on_speed, qos.SENSOR)
        self.create_subscription(ProbeFrame, PROBE_TOPIC, self._on_probe, qos.PROBES)
        if self.cfg.float64_speed:
            self.create_subscription(Float64, SPEED_RPM_TOPIC, self._on_speed_f64, qos.SENSOR)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.timer = self.create_timer(1.0 / self.cfg.update_rate_hz, self._on_timer)
        self.diag_name = f"{self.get_fully_qualified_name()}: flutter"
        self.get_logger().info(
            f"monitoring {self.fmap.model.name!r}: {len(self.fmap.zones)} zones, "
            f"{len(self.fmap.critical_speeds)} critical speeds, update "
            f"{self.cfg.update_rate_hz:g} Hz"
        )
        # Publish the initial (STALE: no data yet) status right away.
        self._on_timer()

    # -- inputs -------------------------------------------------------------------------
    def _on_speed(self, msg: SpindleSpeed) -> None:
        self._speed(convert.stamp_ns(msg.header.stamp), float(msg.speed_rpm))

    def _on_speed_f64(self, msg: Float64) -> None:
        self._speed(self.get_clock().now().nanoseconds, float(msg.data))

    def _speed(self, stamp: int, rpm: float) -> None:
        self.monitor.on_speed(stamp, rpm)
        # Entering or leaving a zone is assessed at once, not at the next timer tick.
        inside = self.fmap.zone_at(rpm) is not None if rpm == rpm else False
        if inside != self._in_zone:
            self._in_zone = inside
            self._on_timer()

    def _on_probe(self, msg: ProbeFrame) -> None:
        self.monitor.on_probe_frame(
            msg.probe_id,
            convert.stamp_ns(msg.header.stamp),
            float(msg.sample_rate_hz),
            convert.probe_samples(msg),
            float(msg.radius_m),
            float(msg.angle_rad),
        )

    # -- outputs ------------------------------------------------------------------------
    def _on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        a = self.monitor.update(now)
        self.publish(a, now)

    def publish(self, a: Assessment, now_ns: int) -> None:
        saw = self.cfg.saw_id
        self.pub_status.publish(convert.status_msg(a, saw))
        self.pub_safe.publish(convert.safe_speed_msg(a, saw))
        changed = a.state.value != self._last_state
        period = 1e9 / self.cfg.diagnostics_rate_hz
        if changed or now_ns - self._last_diag_ns >= period or now_ns < self._last_diag_ns:
            self.pub_diag.publish(convert.diagnostics_msg(a, self.diag_name, saw))
            self._last_diag_ns = now_ns
        if changed:
            self.get_logger().info(a.message)
            self._last_state = a.state.value
        if self.pub_spectrum is not None:
            spec = convert.spectrum_msg(a)
            if spec is not None:
                self.pub_spectrum.publish(spec)

    # -- run-time parameters ------------------------------------------------------------
    def _on_set_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        values = params.monitor_values(self)
        for p in changes:
            if not p.name.startswith(params.MONITOR_PREFIX):
                return SetParametersResult(successful=False, reason=f"{p.name} is read-only")
            values[p.name[len(params.MONITOR_PREFIX) :]] = p.value
        try:
            config = params.monitor_config(values)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        # A new config starts a new Monitor (buffers refill within one window).
        self.monitor = Monitor(self.fmap, config)
        return SetParametersResult(successful=True, reason="")


def run(args: Sequence[str] | None = None) -> int:
    """Entry point of ``disk-flutter monitor [--ros-args ...]``; clean exit on SIGINT/SIGTERM."""
    rclpy.init(args=list(args) if args is not None else None)
    node: MonitorNode | None = None
    code = 0
    try:
        node = MonitorNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except DiskFlutterError as exc:
        sys.stderr.write(f"disk-flutter monitor: error: {exc}\n")
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
