"""The monitoring node: a thin rclpy adapter around the pure Monitor.

msg -> numpy -> Monitor.on_speed / on_probe_frame; a timer on the node's clock (so
use_sim_time replay works) calls Monitor.update(now) and publishes the Assessment as the
latched flutter status, the latched safe-speed recommendation, /diagnostics and,
optionally, the spectrum. Topics are relative: run the node in a namespace per saw.

The node also watches its own input (what the pure Monitor cannot see): how late probe
frames are taken in (node clock minus the frame's last-sample time), probe frames missing
from the stamp sequence (lost on the way, or dropped from the bounded input queue when the
node cannot keep up), messages the middleware reports lost, late timer ticks and the time
an update takes. They go to /diagnostics as ``input_*`` / ``update_*`` keys; while the
node is behind by more than one update period or drops data, the diagnostic says so in
words (``input_status``, also appended to its message) and is at least WARN.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, KeyValue
from disk_flutter_msgs.msg import FlutterStatus, ProbeFrame, SafeSpeed, Spectrum, SpindleSpeed
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError
from rclpy.exceptions import ParameterException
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
    Level,
)
from . import convert, params, qos

NS_PER_S = 1_000_000_000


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


#: Per-probe stamp bookkeeping kept for at most this many probe ids (bounded memory).
MAX_TRACKED_PROBES = 64
#: A stamp jump longer than this is a pause of the stream, not missing frames.
MAX_MISSING_SPAN_NS = 5 * NS_PER_S


@dataclass
class InputHealth:
    """Transport health of the node: frames taken in late or missing, lost messages, late
    updates, errors caught in callbacks.

    Totals since the start, and the worst value / counts since the last /diagnostics (the
    window, ``w_*``). ``period_ns`` is one update period: a probe frame that waited longer
    than that in the node's input queue (from the middleware's receipt to the node taking
    it in, both on the system clock), or a timer tick more than that after it was due,
    means the node is behind. Missing frames are counted per probe id from the frame
    stamps (a frame that starts a frame or more after the newest one ended): frames lost
    on the way or dropped from the node's bounded input queue.
    """

    period_ns: int
    frames: int = 0
    late_frames: int = 0
    missing_frames: int = 0
    lost: int = 0
    late_updates: int = 0
    errors: int = 0
    last_error: str = ""
    w_max_lag_ns: int | None = None
    w_max_queue_ns: int | None = None
    w_late: int = 0
    w_missing: int = 0
    w_lost: int = 0
    w_late_updates: int = 0
    w_max_update_s: float = 0.0
    w_errors: int = 0
    last_tick_ns: int | None = None
    _next: dict[str, tuple[int, int]] = field(default_factory=dict)

    def frame(
        self,
        probe_id: str,
        stamp_ns: int,
        duration_ns: int | None,
        now_ns: int,
        queue_delay_ns: int | None,
    ) -> None:
        """A probe frame whose first sample is at ``stamp_ns``, taken in at ``now_ns`` (node
        clock) after waiting ``queue_delay_ns`` in the input queue (None: unknown)."""
        self.frames += 1
        if queue_delay_ns is not None:
            if self.w_max_queue_ns is None or queue_delay_ns > self.w_max_queue_ns:
                self.w_max_queue_ns = queue_delay_ns
            if queue_delay_ns > self.period_ns:
                self.late_frames += 1
                self.w_late += 1
        if stamp_ns < 0 or duration_ns is None or duration_ns <= 0:
            return
        lag = now_ns - stamp_ns - duration_ns
        if self.w_max_lag_ns is None or lag > self.w_max_lag_ns:
            self.w_max_lag_ns = lag
        expected = self._next.get(probe_id)
        skipped = 0
        if expected is not None:
            newest_end, newest_duration = expected
            skipped = stamp_ns - newest_end
            if 2 * skipped >= newest_duration and skipped <= MAX_MISSING_SPAN_NS:
                n = round(skipped / newest_duration)
                self.missing_frames += n
                self.w_missing += n
        elif len(self._next) >= MAX_TRACKED_PROBES:
            self._next.clear()
        # Follow the newest frame (a late or repeated one does not move it back), unless
        # the stamps jumped far back: the stream started again.
        if (
            expected is None
            or stamp_ns + duration_ns > expected[0]
            or (skipped < -MAX_MISSING_SPAN_NS)
        ):
            self._next[probe_id] = (stamp_ns + duration_ns, duration_ns)

    def lost_messages(self, count: int) -> None:
        self.lost += count
        self.w_lost += count

    def tick(self, now_ns: int, update_s: float, check_late: bool = True) -> None:
        """A timer update at ``now_ns`` that took ``update_s`` (wall s). ``check_late``:
        False on simulated time (a paused /clock is not the node falling behind)."""
        last = self.last_tick_ns
        if check_late and last is not None and now_ns - last > 2 * self.period_ns:
            self.late_updates += 1
            self.w_late_updates += 1
        self.last_tick_ns = now_ns
        self.w_max_update_s = max(self.w_max_update_s, update_s)

    def error(self, where: str, exc: BaseException) -> None:
        self.errors += 1
        self.w_errors += 1
        self.last_error = f"{where}: {type(exc).__name__}: {exc}"[:200]

    def problems(self) -> str:
        """What went wrong in the current window, in words ("" if nothing)."""
        period = f"{self.period_ns / NS_PER_S:g} s"
        why = []
        if self.w_late:
            why.append(
                f"behind: {self.w_late} probe frames waited more than {period} in the input queue"
            )
        if self.w_late_updates:
            why.append(f"behind: {self.w_late_updates} updates more than {period} late")
        if self.w_missing:
            why.append(
                f"dropping data: {self.w_missing} probe frames missing (lost on the way or "
                "dropped from the full input queue)"
            )
        if self.w_lost:
            why.append(f"dropping data: {self.w_lost} messages lost by the middleware")
        if self.w_errors:
            why.append(f"{self.w_errors} errors in the node ({self.last_error})")
        return "; ".join(why)

    def values(self) -> dict[str, str]:
        """The /diagnostics key/values of this window; starts a new window."""

        def secs(ns: int | None) -> str:
            return "nan" if ns is None else f"{ns / NS_PER_S:.4f}"

        out = {
            "input_status": self.problems() or "ok",
            "input_frames": str(self.frames),
            "input_late_frames": str(self.late_frames),
            "input_missing_frames": str(self.missing_frames),
            "input_lost_messages": str(self.lost),
            "input_max_queue_delay_s": secs(self.w_max_queue_ns),
            "input_max_lag_s": secs(self.w_max_lag_ns),
            "update_late": str(self.late_updates),
            "update_max_time_s": f"{self.w_max_update_s:.4f}",
            "node_errors": str(self.errors),
        }
        self.w_max_lag_ns = self.w_max_queue_ns = None
        self.w_late = self.w_missing = self.w_lost = self.w_late_updates = self.w_errors = 0
        self.w_max_update_s = 0.0
        return out


class MonitorNode(Node):
    """rclpy adapter: subscriptions in, publications out, the clock for the Monitor."""

    def __init__(self, fmap: FlutterMap | None = None, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", DEFAULT_NAMESPACE)  # --ros-args -r __ns:=... overrides
        super().__init__(NODE_NAME, **kwargs)
        params.declare(self)
        self.cfg = params.node_config(self)
        # Validate the monitor settings before the (possibly slow) map is loaded.
        monitor_cfg = params.monitor_config(params.monitor_values(self))
        self.fmap = fmap if fmap is not None else load_flutter_map(self.cfg, self.get_logger())
        self.monitor = Monitor(self.fmap, monitor_cfg)
        self._last_state: str | None = None
        self._in_zone = False
        self._last_diag_ns = -(10**18)
        self.health = InputHealth(round(NS_PER_S / self.cfg.update_rate_hz))

        self.pub_status = self.create_publisher(FlutterStatus, STATUS_TOPIC, qos.LATCHED)
        self.pub_safe = self.create_publisher(SafeSpeed, SAFE_SPEED_TOPIC, qos.LATCHED)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, qos.DIAGNOSTICS)
        self.pub_spectrum = (
            self.create_publisher(Spectrum, SPECTRUM_TOPIC, qos.SENSOR)
            if self.cfg.publish_spectrum
            else None
        )
        self._subscribe(SpindleSpeed, SPEED_TOPIC, self._on_speed, qos.SENSOR)
        self._subscribe(ProbeFrame, PROBE_TOPIC, self._on_probe, qos.PROBES)
        if self.cfg.float64_speed:
            self._subscribe(Float64, SPEED_RPM_TOPIC, self._on_speed_f64, qos.SENSOR)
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

    def _subscribe(self, msg_type: Any, topic: str, callback: Any, profile: Any) -> None:
        """A subscription whose callback never takes the node down, counting lost messages.

        The callback gets the message and its info (rclpy passes the info, with the
        middleware's receipt time, to a callback of two arguments)."""

        def with_info(msg: Any, info: Any) -> None:
            try:
                callback(msg, info)
            except Exception as exc:  # a bad message must not stop the node
                self._error(f"{topic} callback", exc)

        guarded: Any = with_info

        def lost(status: Any) -> None:
            self.health.lost_messages(int(status.total_count_change))

        try:
            self.create_subscription(
                msg_type,
                topic,
                guarded,
                profile,
                event_callbacks=SubscriptionEventCallbacks(message_lost=lost),
            )
        except UnsupportedEventTypeError:  # an rmw without the message-lost event
            self.create_subscription(msg_type, topic, guarded, profile)

    def _error(self, where: str, exc: Exception) -> None:
        self.health.error(where, exc)
        self.get_logger().error(f"{where}: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0)

    # -- inputs -------------------------------------------------------------------------
    def _on_speed(self, msg: SpindleSpeed, _info: Any = None) -> None:
        self._speed(convert.stamp_ns(msg.header.stamp), float(msg.speed_rpm))

    def _on_speed_f64(self, msg: Float64, _info: Any = None) -> None:
        self._speed(self.get_clock().now().nanoseconds, float(msg.data))

    def _speed(self, stamp: int, rpm: float) -> None:
        self.monitor.on_speed(stamp, rpm)
        # Entering or leaving a zone is assessed at once, not at the next timer tick.
        inside = self.fmap.zone_at(rpm) is not None if rpm == rpm else False
        if inside != self._in_zone:
            self._in_zone = inside
            self._on_timer()

    def _on_probe(self, msg: ProbeFrame, info: Any = None) -> None:
        stamp = convert.stamp_ns(msg.header.stamp)
        fs = float(msg.sample_rate_hz)
        samples = convert.probe_samples(msg)
        self.monitor.on_probe_frame(
            msg.probe_id, stamp, fs, samples, float(msg.radius_m), float(msg.angle_rad)
        )
        duration = round(samples.size * NS_PER_S / fs) if 0 < fs < float("inf") else None
        received = info.get("received_timestamp") if isinstance(info, dict) else None
        queued = time.time_ns() - received if isinstance(received, int) and received > 0 else None
        now = self.get_clock().now().nanoseconds
        self.health.frame(str(msg.probe_id), stamp, duration, now, queued)

    # -- outputs ------------------------------------------------------------------------
    def _on_timer(self) -> None:
        t0 = time.perf_counter()
        now = self.get_clock().now().nanoseconds
        try:
            a = self.monitor.update(now)
            self.publish(a, now)
        except Exception as exc:  # never let a publication error stop the node
            self._error("update", exc)
        sim_time = bool(getattr(self.get_clock(), "ros_time_is_active", False))
        self.health.tick(now, time.perf_counter() - t0, check_late=not sim_time)

    def publish(self, a: Assessment, now_ns: int) -> None:
        saw = self.cfg.saw_id
        self.pub_status.publish(convert.status_msg(a, saw))
        self.pub_safe.publish(convert.safe_speed_msg(a, saw))
        changed = a.state.value != self._last_state
        period = 1e9 / self.cfg.diagnostics_rate_hz
        if changed or now_ns - self._last_diag_ns >= period or now_ns < self._last_diag_ns:
            self.pub_diag.publish(self.diagnostics(a))
            self._last_diag_ns = now_ns
        if changed:
            self.get_logger().info(a.message)
            self._last_state = a.state.value
        if self.pub_spectrum is not None:
            spec = convert.spectrum_msg(a)
            if spec is not None:
                self.pub_spectrum.publish(spec)

    def diagnostics(self, a: Assessment) -> DiagnosticArray:
        """The Assessment's /diagnostics with the node's input health added: at least WARN,
        and the reason appended to the message, while the node is behind or drops data."""
        arr = convert.diagnostics_msg(a, self.diag_name, self.cfg.saw_id)
        st = arr.status[0]
        health = self.health.values()
        if health["input_status"] != "ok":
            st.message = f"{st.message} Node input: {health['input_status']}."
            if int(a.level) < int(Level.WARN):
                st.level = bytes([int(Level.WARN)])
            self.get_logger().warning(
                f"node input: {health['input_status']}", throttle_duration_sec=5.0
            )
        st.values = [*st.values, *(KeyValue(key=k, value=v) for k, v in health.items())]
        return arr

    # -- run-time parameters ------------------------------------------------------------
    def _on_set_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        values = params.monitor_values(self)
        for p in changes:
            if not p.name.startswith(params.MONITOR_PREFIX):
                return SetParametersResult(successful=False, reason=f"{p.name} is read-only")
            values[p.name[len(params.MONITOR_PREFIX) :]] = p.value
        try:
            config = params.monitor_config(values)
            # A new config starts a new Monitor (buffers refill within one window).
            monitor = Monitor(self.fmap, config)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except Exception as exc:  # a rejected value must never take the node down
            return SetParametersResult(
                successful=False, reason=f"rejected: {type(exc).__name__}: {exc}"
            )
        self.monitor = monitor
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
    except ParameterException as exc:  # a parameter of the wrong type or out of its range
        sys.stderr.write(
            f"disk-flutter monitor: error: parameter {exc} (floating-point parameters need a "
            "decimal point, e.g. update_rate_hz:=10.0)\n"
        )
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
