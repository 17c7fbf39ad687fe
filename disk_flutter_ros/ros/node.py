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
words (``input_status``, also appended to its message) and is at least WARN. The
bookkeeping is ros/input_health.py (pure); this module only feeds it.

The probe input queue (qos.PROBE_INPUT, 500 frames) holds 0.625 s of the 10x burst, and
queued frames are taken in batches (PROBE_BATCH), so a slow update or a short hiccup
delays frames without dropping them.
"""

from __future__ import annotations

import gc
import math
import sys
import time
from collections.abc import Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, KeyValue
from disk_flutter_msgs.msg import FlutterStatus, ProbeFrame, SafeSpeed, Spectrum, SpindleSpeed
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from ..errors import ConfigError, DiskFlutterError
from ..monitor import Assessment, Monitor
from ..monitor.feed import MonitorFeed
from ..solver.flutter_map import FlutterMap
from ..vocabulary import (
    DEFAULT_NAMESPACE,
    DIAGNOSTICS_TOPIC,
    NODE_NAME,
    NS_PER_S,
    PROBE_TOPIC,
    SAFE_SPEED_TOPIC,
    SPECTRUM_TOPIC,
    SPEED_RPM_TOPIC,
    SPEED_TOPIC,
    STATUS_TOPIC,
    Level,
    map_id,
)
from . import convert, params, qos
from .calibration_hook import CalibrationHook
from .input_health import InputHealth
from .shutdown import STOPPING, is_shutdown


def load_flutter_map(cfg: params.NodeConfig, log: Any = None) -> FlutterMap:
    """The map the node runs on: the map file (checked against disk_file if both are
    given), else the map of disk_file (or of the embedded default disk) computed now."""
    from ..solver.diskfile import load_disk
    from ..solver.resolve import DEFAULT_DISK_SOURCE, resolve_map

    disk = load_disk(cfg.disk_file) if cfg.disk_file else None
    return resolve_map(
        cfg.map_file or None,
        disk,
        model_source=f"disk_file {cfg.disk_file}" if cfg.disk_file else DEFAULT_DISK_SOURCE,
        flag="map_file",
        hint="refusing to run",
        announce=None if log is None else log.info,
    ).flutter_map


#: Fewest seconds between two early updates (a zone entered or left between timer ticks).
EARLY_UPDATE_MIN_S = 1.0

#: Probe frames taken from the input queue per subscription callback, at most. rclpy's
#: executor takes one message per wait of its wait set, and each wait costs several
#: times the frame itself (about 0.5 ms of Python per message in all, 0.08 ms of it the
#: frame): after an update the queued frames are taken in one go, so the node catches up
#: sooner (10x burst with a CPU-bound process beside it: 0 of 8000 frames dropped, 817
#: without batches). The executor gets its turn back after each batch (a few ms), so
#: timers and the other topics are not held up.
PROBE_BATCH = 50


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
        self.feed = MonitorFeed(self.monitor)
        self.map_id = map_id(self.fmap.model_sha256)
        self._last_state: str | None = None
        self._in_zone = False
        self._last_diag_ns = -(10**18)
        self._last_publish = -math.inf  # time.monotonic() of the last status publication
        self._last_early = -math.inf  # ... of the last early (zone change) update
        self._graph_checked_at = -math.inf
        self._other_publishers = ""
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
        self._subscribe(ProbeFrame, PROBE_TOPIC, self._on_probe, qos.PROBE_INPUT, batch=PROBE_BATCH)
        if self.cfg.float64_speed:
            self._subscribe(Float64, SPEED_RPM_TOPIC, self._on_speed_f64, qos.SENSOR)
        self.calibration = CalibrationHook(self, monitor_cfg)  # calibrate:=true (issue 12)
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

    def _subscribe(
        self, msg_type: Any, topic: str, callback: Any, profile: Any, batch: int = 1
    ) -> None:
        """A subscription whose callback never takes the node down, counting lost messages.

        The callback gets the message and its info (rclpy passes the info, with the
        middleware's receipt time, to a callback of two arguments). With ``batch`` > 1,
        each call also takes up to ``batch - 1`` more messages already waiting in the
        input queue (see PROBE_BATCH)."""

        def with_info(msg: Any, info: Any) -> None:
            try:
                callback(msg, info)
            except Exception as exc:  # a bad message must not stop the node
                self._error(f"{topic} callback", exc)

        subscription: list[Any] = []

        def batched(msg: Any, info: Any) -> None:
            with_info(msg, info)
            for _ in range(batch - 1):
                if not subscription:
                    return
                try:
                    sub = subscription[0]
                    # What rclpy's executor does to take one message (Executor.
                    # _take_subscription): the message and its info, or None if empty.
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, sub.raw)
                except Exception as exc:  # the subscription is gone, or another rclpy
                    subscription.clear()  # -> one message per callback from now on
                    self.get_logger().warning(
                        f"{topic}: taking queued messages in batches failed ({exc!r}): "
                        "one per callback from now on"
                    )
                    return
                if taken is None:
                    return
                with_info(*taken)

        guarded: Any = batched if batch > 1 else with_info

        def lost(status: Any) -> None:
            self.health.lost_messages(int(status.total_count_change))

        try:
            sub = self.create_subscription(
                msg_type,
                topic,
                guarded,
                profile,
                event_callbacks=SubscriptionEventCallbacks(message_lost=lost),
            )
        except UnsupportedEventTypeError:  # an rmw without the message-lost event
            sub = self.create_subscription(msg_type, topic, guarded, profile)
        subscription.append(sub)

    def _error(self, where: str, exc: Exception) -> None:
        self.health.error(where, exc)
        self.get_logger().error(f"{where}: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0)

    # -- inputs -------------------------------------------------------------------------
    def _on_speed(self, msg: SpindleSpeed, _info: Any = None) -> None:
        self._speed(self.feed.speed(msg)[1])

    def _on_speed_f64(self, msg: Float64, _info: Any = None) -> None:
        rpm = float(msg.data)
        self.feed.speed_value(rpm, self.get_clock().now().nanoseconds)
        self._speed(rpm)

    def _speed(self, rpm: float) -> None:
        # Entering or leaving a zone is assessed at once, not at the next timer tick; at
        # most once per EARLY_UPDATE_MIN_S and never within half an update period of the
        # last publication (a speed dithering at a zone edge at 1 kHz published about 440
        # statuses/s): the status rate stays at most update_rate_hz + 1/EARLY_UPDATE_MIN_S.
        inside = self.fmap.zone_at(rpm) is not None if rpm == rpm else False
        if inside != self._in_zone:
            self._in_zone = inside
            t = time.monotonic()
            if (
                t - self._last_early >= EARLY_UPDATE_MIN_S
                and t - self._last_publish >= 0.5 / self.cfg.update_rate_hz
            ):
                self._last_early = t
                self._on_timer()
                self.timer.reset()  # the next regular update one period after this one

    def _on_probe(self, msg: ProbeFrame, info: Any = None) -> None:
        stamp, fs, samples = self.feed.probe(msg)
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
            self.calibration.step(a, now)
        except Exception as exc:  # never let a publication error stop the node
            self._error("update", exc)
        sim_time = bool(getattr(self.get_clock(), "ros_time_is_active", False))
        self.health.tick(now, time.perf_counter() - t0, check_late=not sim_time)

    def publish(self, a: Assessment, now_ns: int) -> None:
        self._last_publish = time.monotonic()
        saw = self.cfg.saw_id
        self.pub_status.publish(convert.status_msg(a, saw, map_id=self.map_id))
        self.pub_safe.publish(convert.safe_speed_msg(a, saw))
        changed = a.state.value != self._last_state
        period = 1e9 / self.cfg.diagnostics_rate_hz
        if changed or now_ns - self._last_diag_ns >= period or now_ns < self._last_diag_ns:
            self.pub_diag.publish(self.diagnostics(a))
            self._last_diag_ns = now_ns
        if changed:
            # FLUTTER, LOCKED_IN, SENSOR_FAULT at ERROR, APPROACHING / RESONANCE at WARN.
            log = self.get_logger()
            level = int(a.level)
            if level == int(Level.ERROR):
                log.error(a.message)
            elif level == int(Level.WARN) or level == int(Level.STALE):
                log.warning(a.message)
            else:
                log.info(a.message)
            self._last_state = a.state.value
        if self.pub_spectrum is not None:
            spec = convert.spectrum_msg(a)
            if spec is not None:
                self.pub_spectrum.publish(spec)

    def diagnostics(self, a: Assessment) -> DiagnosticArray:
        """The Assessment's /diagnostics with the node's input health added: at least WARN,
        and the reason appended to the message, while the node is behind or drops data."""
        arr = convert.diagnostics_msg(a, self.diag_name, self.cfg.saw_id, self.map_id)
        st = arr.status[0]
        health = self.health.values()
        if health["input_status"] != "ok":
            st.message = f"{st.message} Node input: {health['input_status']}."
            if int(a.level) < int(Level.WARN):
                st.level = bytes([int(Level.WARN)])
            self.get_logger().warning(
                f"node input: {health['input_status']}", throttle_duration_sec=5.0
            )
        others = self._other_status_publishers()
        if others:
            st.message = (
                f"{st.message} Another publisher of {self.pub_status.topic_name}: {others}: "
                "two monitors in one namespace contradict each other on the latched status."
            )
            if int(a.level) < int(Level.WARN):
                st.level = bytes([int(Level.WARN)])
            self.get_logger().warning(
                f"another publisher of {self.pub_status.topic_name}: {others}",
                throttle_duration_sec=5.0,
            )
        extra = {**health, "other_status_publishers": others or "none"}
        extra.update(self.calibration.key_values())
        st.values = [*st.values, *(KeyValue(key=k, value=v) for k, v in extra.items())]
        return arr

    def _other_status_publishers(self) -> str:
        """The other publishers of this node's flutter_status topic ("" if none), from the
        ROS graph (looked up at most once a second)."""
        t = time.monotonic()
        if t - self._graph_checked_at < 1.0:
            return self._other_publishers
        self._graph_checked_at = t
        try:
            infos = self.get_publishers_info_by_topic(self.pub_status.topic_name)
        except Exception as exc:  # a graph query must never take the node down
            self._error("graph query", exc)
            return self._other_publishers
        if len(infos) <= 1:  # this node's own publisher
            self._other_publishers = ""
        else:
            names = sorted(f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in infos)
            self._other_publishers = f"{len(infos)} publishers ({', '.join(names)})"
        return self._other_publishers

    def destroy_node(self) -> None:
        self.calibration.close()
        super().destroy_node()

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
        self.feed = MonitorFeed(monitor)
        return SetParametersResult(successful=True, reason="")


def run(args: Sequence[str] | None = None) -> int:
    """Entry point of ``disk-flutter monitor [--ros-args ...]``; clean exit on SIGINT/SIGTERM."""
    rclpy.init(args=list(args) if args is not None else None)
    node: MonitorNode | None = None
    code = 0
    try:
        node = MonitorNode()
        # The start-up objects (the map, the monitor, rclpy's) live as long as the node:
        # kept out of the cyclic garbage collector, a full collection no longer walks them
        # (about 20 ms each, a pause that delays the input).
        gc.collect()
        gc.freeze()
        rclpy.spin(node)
    except DiskFlutterError as exc:
        sys.stderr.write(f"disk-flutter monitor: error: {exc}\n")
        code = 2
    except ParameterException as exc:  # a parameter of the wrong type or out of its range
        hint = (
            " (floating-point parameters need a decimal point, e.g. update_rate_hz:=10.0)"
            if isinstance(exc, InvalidParameterTypeException)
            else ""
        )
        sys.stderr.write(f"disk-flutter monitor: error: parameter {exc}{hint}\n")
        code = 2
    except (*STOPPING, RuntimeError) as exc:  # RuntimeError: rclpy's, shut down under spin
        if not is_shutdown(exc, rclpy.get_default_context()):
            raise
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code
