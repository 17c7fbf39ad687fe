"""The node's live calibration (``calibrate:=true``): parameters, the worker process and the
latched calibration topic, around the pure :class:`~disk_flutter_ros.monitor.
live_calibration.LiveCalibration`.

Parameters (read-only): ``calibrate`` (bool, default false), ``calibrate_fit`` (names as
``disk-flutter calibrate --fit``, comma-separated; default ``rim_temperature_rise_k``),
``calibrate_window_s`` (peaks of the last seconds fitted), ``calibrate_interval_s``
(seconds between fits). The fits and the maps of fitted disks run in one worker process
(``spawn``: no fork of a process with DDS threads; niced, so it yields the CPU to the
node), so the update loop only hands over
plain data and takes results when they are done: it never waits for them. When a fit
moved, the zones move at once to first order (from the sensitivities of the exact map in
use, computed in the worker beforehand), and to the exact map of the fitted disk when the
worker has it.

Out: ``calibration`` (std_msgs/String, JSON of the status; reliable, transient local:
latched), published when the status changes (at most once per update), and the
``calibration_*`` keys of /diagnostics. The status's ``map_id`` stays the configured
map's (the map the node was given); the calibration topic names the disk in use.
"""

from __future__ import annotations

import json
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from std_msgs.msg import String

from ..monitor import Assessment, MonitorConfig
from ..monitor.live_calibration import CalibrationSettings, LiveCalibration, parse_fit
from ..vocabulary import CALIBRATION_TOPIC
from . import qos

_DEFAULTS = CalibrationSettings()
#: The worker's niceness increment: its fits and maps yield the CPU to the node itself.
WORKER_NICENESS = 5
PARAMETERS: dict[str, tuple[Any, str]] = {
    "calibrate": (False, "Calibrate the disk model in the background and move the zones"),
    "calibrate_fit": (
        ",".join(_DEFAULTS.fit),
        "Parameters to fit, comma-separated: rim_temperature_rise_k, tensioning_eigenstrain, "
        "youngs_modulus_pa, thickness_m",
    ),
    "calibrate_window_s": (_DEFAULTS.window_s, "Peaks of the last this many seconds are fitted"),
    "calibrate_interval_s": (_DEFAULTS.interval_s, "Fewest seconds between two fits"),
}


def _declare(node: Any) -> dict[str, Any]:
    out = {}
    for name, (value, doc) in PARAMETERS.items():
        ptype = (
            ParameterType.PARAMETER_BOOL
            if isinstance(value, bool)
            else ParameterType.PARAMETER_DOUBLE
            if isinstance(value, float)
            else ParameterType.PARAMETER_STRING
        )
        desc = ParameterDescriptor(name=name, type=int(ptype), description=doc, read_only=True)
        out[name] = node.declare_parameter(name, value, desc).value
    return out


class CalibrationHook:
    """What the node calls: :meth:`step` after each update, :meth:`key_values` for
    /diagnostics, :meth:`close` at the end. Does nothing with ``calibrate:=false``.

    Raises
    ------
    ConfigError
        A bad ``calibrate_*`` value, or a parameter the disk lacks (refused at start-up).
    """

    def __init__(self, node: Any, monitor_config: MonitorConfig) -> None:
        self._node = node
        values = _declare(node)
        self.calibration: LiveCalibration | None = None
        self._pool: ProcessPoolExecutor | None = None
        self._last_text = ""
        if not values["calibrate"]:
            return
        settings = CalibrationSettings(
            fit=parse_fit(values["calibrate_fit"]),
            window_s=float(values["calibrate_window_s"]),
            interval_s=float(values["calibrate_interval_s"]),
            spectrum_window_s=monitor_config.window_s,
        )
        self._pool = ProcessPoolExecutor(
            max_workers=1,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=os.nice,  # the update loop comes first
            initargs=(WORKER_NICENESS,),
        )
        self.calibration = LiveCalibration(node.fmap, settings, self._pool.submit)
        self._pub = node.create_publisher(String, CALIBRATION_TOPIC, qos.LATCHED)
        node.get_logger().info(
            f"live calibration of {', '.join(settings.fit)} (window {settings.window_s:g} s, "
            f"a fit at most every {settings.interval_s:g} s) on {self._pub.topic_name}"
        )
        self._publish()

    def step(self, a: Assessment, now_ns: int) -> None:
        """Feed the Assessment; swap in a calibrated map when one is ready (between two
        updates: the Monitor keeps its buffers and alarm state)."""
        cal = self.calibration
        if cal is None:
            return
        cal.observe(a)
        new = cal.poll(now_ns)
        if new is not None:
            node = self._node
            node.fmap = new
            node.monitor.use_map(new)
            zones = ", ".join(f"{z.start_rpm:.0f}-{z.end_rpm:.0f}" for z in new.flutter_zones)
            est = cal.status().estimates
            node.get_logger().info(
                "calibrated: "
                + ", ".join(f"{k} {v['value']:.4g} +- {v['std']:.2g}" for k, v in est.items())
                + f"; flutter zones now {zones or 'none'} rpm"
            )
        self._publish()

    def _publish(self) -> None:
        cal = self.calibration
        if cal is None:
            return
        d = cal.status().to_dict()
        d["saw_id"] = self._node.cfg.saw_id
        # published when something but the count of peaks at hand changed
        key = json.dumps({k: v for k, v in d.items() if k != "peaks_at_hand"}, sort_keys=True)
        if key != self._last_text:
            self._last_text = key
            self._pub.publish(String(data=json.dumps(d, sort_keys=True)))

    def key_values(self) -> dict[str, str]:
        cal = self.calibration
        return {} if cal is None else cal.status().key_values()

    def close(self) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # the worker may be in the middle of a fit: stop it rather than wait for it
        workers = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in workers:
            if proc.is_alive():
                proc.terminate()
        for proc in workers:
            proc.join(timeout=2.0)
