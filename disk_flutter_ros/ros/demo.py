"""The end-to-end demo (``disk-flutter demo``, ``make demo``).

Separate processes over real DDS on loopback: the monitoring node, the recorder and the
simulated saw (a named scenario on the disk's own map); this process listens to the
node's status and safe speed and prints one line per change. At the end it replays the
recorded bag through the same Monitor and writes the report folder. Ctrl-C (or SIGTERM)
stops every child; no process is left behind.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, TextIO

import rclpy
from disk_flutter_msgs.msg import FlutterStatus, SafeSpeed
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ..vocabulary import DEFAULT_NAMESPACE, SAFE_SPEED_TOPIC, STATUS_TOPIC
from . import qos

DIRECTION = {-1: "below", 0: "stay", 1: "above"}


class _Children:
    """Child processes in their own process groups, stopped on exit (SIGINT, then KILL)."""

    def __init__(self, env: dict[str, str], logs: Path) -> None:
        self.env, self.logs = env, logs
        self.procs: list[tuple[str, subprocess.Popen[bytes]]] = []

    def start(self, name: str, *args: str) -> subprocess.Popen[bytes]:
        log = (self.logs / f"{name}.log").open("wb")
        p = subprocess.Popen(
            [sys.executable, "-m", "disk_flutter_ros.cli", *args],
            env=self.env,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self.procs.append((name, p))
        return p

    def stop(self, name: str | None = None, timeout_s: float = 10.0) -> None:
        chosen = [(n, p) for n, p in self.procs if name is None or n == name]
        for _, p in chosen:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        for _, p in chosen:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def _line(out: TextIO, t0: float, status: Any, safe: Any) -> None:
    rpm = status.speed_rpm
    speed = f"{rpm:7.1f} rpm" if math.isfinite(rpm) else "    --- rpm"
    rec = ""
    if safe is not None:
        if safe.stop_recommended:
            rec = "-> STOP the saw"
        elif math.isfinite(safe.recommended_rpm):
            rec = f"-> safe {safe.recommended_rpm:.0f} rpm ({DIRECTION.get(safe.direction, '?')})"
    out.write(
        f"  {time.monotonic() - t0:6.1f} s  {speed}  {status.state:12s} {rec}\n"
        f"           {status.message}\n"
    )
    out.flush()


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def run_demo(scenario: str, disk: str | None, out_dir: Path, out: TextIO = sys.stdout) -> int:
    """Run the demo; returns the exit code (130 when interrupted)."""
    from ..plots.report import write_report
    from ..replay import replay
    from ..solver.analysis import compute_map
    from ..solver.diskfile import load_disk

    out_dir.mkdir(parents=True, exist_ok=True)
    logs = out_dir / "logs"
    logs.mkdir(exist_ok=True)
    model = load_disk(disk)
    t_map = time.perf_counter()
    fmap = compute_map(model)
    out.write(fmap.summary(time.perf_counter() - t_map))
    map_file = out_dir / "map.json"
    fmap.save(map_file)
    bag = out_dir / "run.mcap"
    if bag.exists():
        bag.unlink()
    domain = os.environ.get("ROS_DOMAIN_ID", "42")
    env = dict(os.environ)
    env.update(
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=domain,
        ROS_LOG_DIR=os.environ.get("ROS_LOG_DIR") or tempfile.mkdtemp(prefix="demo_ros_log_"),
        OPENBLAS_NUM_THREADS="1",
    )
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    children = _Children(env, logs)
    ctx = rclpy.Context()
    # This process keeps Python's own SIGINT handling (KeyboardInterrupt) to stop children.
    rclpy.init(context=ctx, domain_id=int(domain), signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("demo_console", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    latest: dict[str, Any] = {"status": None, "safe": None}
    shown: list[tuple[str, int, float | None] | None] = [None]

    def key() -> tuple[str, int, float | None]:
        """What a line is printed for: the state, and a recommendation to move."""
        safe, status = latest["safe"], latest["status"]
        if safe is None or safe.direction == 0 or not math.isfinite(safe.recommended_rpm):
            return status.state, 0, None
        return status.state, int(safe.direction), round(safe.recommended_rpm / 5.0) * 5.0

    def on_status(m: FlutterStatus) -> None:
        latest["status"] = m

    def on_safe(m: SafeSpeed) -> None:
        latest["safe"] = m

    ns = DEFAULT_NAMESPACE
    node.create_subscription(FlutterStatus, f"{ns}/{STATUS_TOPIC}", on_status, qos.LATCHED)
    node.create_subscription(SafeSpeed, f"{ns}/{SAFE_SPEED_TOPIC}", on_safe, qos.LATCHED)

    def spin_for(seconds: float, until: Any = None) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
            if latest["status"] is not None and key() != shown[0]:
                shown[0] = key()
                _line(out, t0, latest["status"], latest["safe"])
            if until is not None and until():
                return

    interrupted = False
    # Ctrl-C is KeyboardInterrupt here even if this process was started with SIGINT
    # ignored (a background job of a script, nohup: Python then installs no handler).
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    previous_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    t0 = time.monotonic()
    try:
        out.write(
            f"\nlive run ({scenario}): monitor node, recorder and simulated saw as "
            f"separate processes (ROS_DOMAIN_ID={domain}, loopback only)\n"
        )
        children.start("monitor", "monitor", "--ros-args", "-p", f"map_file:={map_file}")
        children.start("recorder", "record", "--out", str(bag), "--namespace", DEFAULT_NAMESPACE)
        spin_for(60.0, until=lambda: latest["status"] is not None)
        if latest["status"] is None:
            raise RuntimeError(f"the monitor node did not come up; see {logs / 'monitor.log'}")
        # Start the run once the monitor and the recorder both hear the saw's topics.
        sim = children.start(
            "sim",
            "sim",
            "--ros",
            "--wait-for-subscribers",
            "2",
            "--scenario",
            scenario,
            "--map",
            str(map_file),
            *(["--disk", disk] if disk else []),
        )
        spin_for(300.0, until=lambda: sim.poll() is not None)
        spin_for(2.5)  # the node notices the data stopped (STALE)
        children.stop("recorder")
        children.stop("monitor")
        if sim.returncode != 0:
            raise RuntimeError(f"the simulator failed; see {logs / 'sim.log'}")
        out.write(f"\nrecorded {bag}; replaying it through the same Monitor ...\n")
        result = replay([bag], fmap, map_source=f"map file {map_file}")
        page = write_report(result, fmap, out_dir / "report")
        for e in result.events:
            rpm = "" if e.speed_rpm is None else f"{e.speed_rpm:7.1f} rpm"
            out.write(f"  {e.t_s:7.2f} s {rpm:>12s}  {e.state.value}\n")
        counts = ", ".join(
            f"{t}: {c['analysed']}/{c['present']}" for t, c in sorted(result.message_counts.items())
        )
        out.write(f"messages analysed/present: {counts}\n")
        out.write(f"\nreport: {page}\n")
        return 0
    except KeyboardInterrupt:
        interrupted = True
        out.write("\ninterrupted: stopping every process ...\n")
        return 130
    except RuntimeError as exc:
        out.write(f"demo failed: {exc}\n")
        return 1
    finally:
        signal.signal(signal.SIGTERM, previous)
        signal.signal(signal.SIGINT, previous_int)
        children.stop()
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        if interrupted:
            out.flush()
