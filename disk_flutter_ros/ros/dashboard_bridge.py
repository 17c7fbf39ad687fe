"""The dashboard's rclpy side: one node, in its own context, spun in a background thread.

Per saw namespace it subscribes to ``flutter_status`` and ``safe_speed`` (reliable +
transient-local, so a restarted monitor's latched status comes straight back), to
``calibration`` (the live calibration's latched JSON status: nominal and calibrated zones), to
``spectrum`` and ``spindle_speed`` (sensor-data QoS), and once to ``/diagnostics``.
Callbacks copy the message fields into plain dicts and hand them to the
:class:`~disk_flutter_ros.dashboard.viewmodel.DashboardHub` with the receive time
(monotonic); the web server only ever reads the hub. rclpy's signal handlers are off: the
process' asyncio loop owns SIGINT/SIGTERM and stops this thread cleanly.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from disk_flutter_msgs.msg import FlutterStatus, SafeSpeed, Spectrum, SpindleSpeed
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String

from ..dashboard.viewmodel import SAFE_SPEED_FIELDS, STATUS_FIELDS, DashboardHub
from ..vocabulary import (
    CALIBRATION_TOPIC,
    DIAGNOSTICS_TOPIC,
    SAFE_SPEED_TOPIC,
    SPECTRUM_TOPIC,
    SPEED_TOPIC,
    STATUS_TOPIC,
)
from . import qos

NODE_NAME = "flutter_dashboard"


def fields_of(msg: Any, names: Sequence[str]) -> dict[str, Any]:
    """The named fields of a message as a plain dict (missing fields are None)."""
    return {n: getattr(msg, n, None) for n in names}


def _floats(data: Any) -> np.ndarray:
    try:
        return np.frombuffer(memoryview(data), dtype=np.float32).astype(np.float64)
    except (TypeError, ValueError):
        return np.asarray(data, dtype=np.float64)


class RosBridge:
    """Subscriptions of every saw namespace, feeding ``hub``; ``start()`` / ``stop()``."""

    def __init__(
        self,
        hub: DashboardHub,
        ros_args: Sequence[str] = (),
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.hub = hub
        self.ros_args = list(ros_args)
        self.clock = clock
        self.context: Any = None
        self.node: Any = None
        self.executor: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.error: BaseException | None = None

    def start(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(
            args=["disk-flutter-dashboard", *self.ros_args],
            context=self.context,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        try:
            self.node = rclpy.create_node(NODE_NAME, context=self.context)
            for ns in self.hub.namespaces:
                self._subscribe(ns)
            self.node.create_subscription(
                DiagnosticArray, DIAGNOSTICS_TOPIC, self._on_diagnostics, qos.DIAGNOSTICS
            )
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except BaseException:
            self._shutdown()
            raise
        self._thread = threading.Thread(target=self._spin, name="ros-dashboard", daemon=True)
        self._thread.start()
        names = ", ".join(self.hub.namespaces)
        self.node.get_logger().info(f"dashboard subscribed to the saws {names}")

    def _subscribe(self, ns: str) -> None:
        base = ns.rstrip("/")
        hub, clock, node = self.hub, self.clock, self.node

        def on_status(m: FlutterStatus) -> None:
            hub.on_status(ns, fields_of(m, STATUS_FIELDS), clock())

        def on_safe(m: SafeSpeed) -> None:
            hub.on_safe_speed(ns, fields_of(m, SAFE_SPEED_FIELDS), clock())

        def on_speed(m: SpindleSpeed) -> None:
            hub.on_speed(ns, m.speed_rpm, clock())

        def on_spectrum(m: Spectrum) -> None:
            hub.on_spectrum(ns, m.speed_rpm, _floats(m.freq_hz), _floats(m.amplitude_m), clock())

        node.create_subscription(FlutterStatus, f"{base}/{STATUS_TOPIC}", on_status, qos.LATCHED)
        node.create_subscription(SafeSpeed, f"{base}/{SAFE_SPEED_TOPIC}", on_safe, qos.LATCHED)
        node.create_subscription(SpindleSpeed, f"{base}/{SPEED_TOPIC}", on_speed, qos.SENSOR)
        node.create_subscription(Spectrum, f"{base}/{SPECTRUM_TOPIC}", on_spectrum, qos.SENSOR)

        def on_calibration(m: String) -> None:
            hub.on_calibration(ns, m.data, clock())

        node.create_subscription(String, f"{base}/{CALIBRATION_TOPIC}", on_calibration, qos.LATCHED)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = self.clock()
        for st in msg.status:
            self.hub.on_diagnostic(st.level, st.name, st.message, now)

    def _spin(self) -> None:
        try:
            while not self._stop.is_set() and self.context.ok():
                self.executor.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass
        except BaseException as exc:  # reported by the server's health endpoint
            self.error = exc

    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._shutdown()

    def _shutdown(self) -> None:
        if self.executor is not None:
            self.executor.shutdown()
            self.executor = None
        if self.node is not None:
            self.node.destroy_node()
            self.node = None
        if self.context is not None:
            rclpy.try_shutdown(context=self.context)
            self.context = None
