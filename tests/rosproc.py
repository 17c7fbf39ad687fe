"""Helpers for tests over real DDS: process environments, process cleanup, a listener."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent


def ros_env(domain_id: int, log_dir: Path) -> dict[str, str]:
    """Environment of a ROS child process: loopback discovery, own domain, own log dir."""
    env = dict(os.environ)
    env.update(
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=str(domain_id),
        ROS_LOG_DIR=str(log_dir),
        OPENBLAS_NUM_THREADS="1",
        PYTHONUNBUFFERED="1",
    )
    return env


@contextmanager
def processes() -> Iterator[Callable[..., subprocess.Popen[str]]]:
    """Start child processes; on exit SIGINT them, then SIGKILL stragglers (no leaks)."""
    started: list[subprocess.Popen[str]] = []

    def start(args: Sequence[str], env: dict[str, str], log: Path) -> subprocess.Popen[str]:
        fh = log.open("w")
        p = subprocess.Popen(
            [sys.executable, *args],
            env=env,
            stdout=fh,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=REPO,
            start_new_session=True,
        )
        started.append(p)
        return p

    try:
        yield start
    finally:
        for p in started:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        deadline = time.monotonic() + 10
        for p in started:
            try:
                p.wait(timeout=max(deadline - time.monotonic(), 0.1))
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def monitor_args(params: Mapping[str, object], ns: str | None = None) -> list[str]:
    """Arguments after ``python`` that start the monitoring node with the ROS parameters
    ``params`` (``name:=value``, values as written on a command line), in namespace ``ns``
    (the default /saw1 if None)."""
    args = ["-m", "disk_flutter_ros.cli", "monitor", "--ros-args"]
    if ns is not None:
        args += ["-r", f"__ns:={ns}"]
    for name, value in params.items():
        args += ["-p", f"{name}:={value}"]
    return args


class Listener:
    """An rclpy node in its own context, collecting messages per topic with receive times."""

    def __init__(self, domain_id: int, name: str = "test_listener") -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[tuple[float, Any]]] = {}

    def subscribe(self, msg_type: Any, topic: str, qos: Any) -> None:
        box = self.received.setdefault(topic, [])
        self.node.create_subscription(
            msg_type, topic, lambda m: box.append((time.monotonic(), m)), qos
        )

    def spin_until(self, done: Callable[[], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)
            if done():
                return True
        return done()

    def wait_for_first(self, topic: str, timeout_s: float, log: Path | None = None) -> Any:
        """Spin until a message arrives on ``topic`` (subscribed before) and return the
        first one. On a node's latched status this waits until the node is up: it
        publishes its first status (STALE: no data yet) at start-up, and a late subscriber
        gets the last one at once. Fails with the node's ``log`` if nothing comes."""
        box = self.received.setdefault(topic, [])
        if not self.spin_until(lambda: bool(box), timeout_s):
            text = log.read_text() if log is not None and log.exists() else ""
            raise AssertionError(f"nothing on {topic} within {timeout_s:g} s\n{text}")
        return box[0][1]

    def states(self, topic: str, start: int = 0) -> list[tuple[float, str]]:
        """(receive time on time.monotonic(), state) of every status received on
        ``topic`` (FlutterStatus), from the ``start``-th on."""
        return [(t, m.state) for t, m in self.received.get(topic, [])[start:]]

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)
