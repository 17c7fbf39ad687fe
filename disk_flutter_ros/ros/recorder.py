"""Bag recorder: the live topics of one saw to a rosbag2-compatible MCAP bag.

``disk-flutter record --out BAG [--namespace /saw1] [--duration S] [--ros-args ...]``

Records, in the saw's namespace, the inputs ``spindle_speed``, ``spindle_speed_rpm``,
``probes``, the outputs ``flutter_status``, ``safe_speed``, ``spectrum``, and
``/diagnostics`` and ``/clock``. As rosbag2 does, a topic is subscribed once a publisher
of it is discovered, with a QoS adapted to the publishers' offers (reliable if they all
offer reliable, transient-local if they all offer it: so the latched status of a node that
started earlier is recorded too), and the offered profiles are stored in the bag.

Messages are taken as serialized CDR (raw subscriptions: no deserialize/serialize round
trip) and written with ``BagWriter.write_raw``: log time = receive time on the node's clock
(ROS time: sim time with ``use_sim_time``), publish time = the header stamp when the type
starts with a std_msgs/Header (or a Time, as rosgraph_msgs/Clock), else the receive time.
Log time 0 is never written: with ``use_sim_time`` the clock reads 0 until the first
``/clock`` message, and a message received before it (the latched status of a node that
started earlier) takes its header stamp as log time, or, without a stamp, waits (at most
``MAX_PENDING`` of them) and is written at the first clock time (the wall clock if the
clock never starts). A first log time of 0 made a replay walk 50 years of empty time.
The chunk in progress is flushed every ``--flush-interval`` seconds, so a killed recorder
loses at most that much. SIGINT / SIGTERM (or ``--duration``) finish the bag cleanly and
print the message count per topic.
"""

from __future__ import annotations

import argparse
import json
import signal
import struct
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from .. import __version__
from ..bag import BagWriteError, BagWriter, schemas
from ..bag.errors import BagError
from ..bag.msgdef import nested
from ..vocabulary import (
    CLOCK_TOPIC,
    DEFAULT_NAMESPACE,
    DIAGNOSTICS_TOPIC,
    NS_PER_S,
    PROBE_TOPIC,
    SAFE_SPEED_TOPIC,
    SPECTRUM_TOPIC,
    SPEED_RPM_TOPIC,
    SPEED_TOPIC,
    STATUS_TOPIC,
)
from . import qos
from .record_args import add_arguments
from .types import message_class

RECORDER_NODE_NAME = "bag_recorder"

#: (topic relative to the saw namespace, or absolute), type, and the QoS to subscribe with
#: when no publisher says otherwise: the project's table (bag/qos.py: the offered profile,
#: the node's deeper input queue for the probe frames).
RECORDED_TOPICS: tuple[tuple[str, str, QoSProfile], ...] = tuple(
    (topic, type_name, qos.subscribed(topic))
    for topic, type_name in (
        (SPEED_TOPIC, "disk_flutter_msgs/msg/SpindleSpeed"),
        (SPEED_RPM_TOPIC, "std_msgs/msg/Float64"),
        (PROBE_TOPIC, "disk_flutter_msgs/msg/ProbeFrame"),
        (STATUS_TOPIC, "disk_flutter_msgs/msg/FlutterStatus"),
        (SAFE_SPEED_TOPIC, "disk_flutter_msgs/msg/SafeSpeed"),
        (SPECTRUM_TOPIC, "disk_flutter_msgs/msg/Spectrum"),
        (DIAGNOSTICS_TOPIC, "diagnostic_msgs/msg/DiagnosticArray"),
        (CLOCK_TOPIC, "rosgraph_msgs/msg/Clock"),
    )
)

_STAMP = struct.Struct("<iI")


def stamp_offset(type_name: str) -> bool:
    """True if the CDR of ``type_name`` starts with a builtin_interfaces/Time (directly, or
    as the stamp of a leading std_msgs/Header): its first 8 bytes are then the stamp."""
    d = schemas.parsed(type_name)
    fields = d.types[d.root][1]
    while fields:
        inner = nested(fields[0][1], scalar=True)
        if inner is None:
            return False
        if inner == "builtin_interfaces/msg/Time":
            return True
        fields = d.types[inner][1]
    return False


def qos_dict(p: QoSProfile) -> dict[str, Any]:
    """An rclpy QoS profile (e.g. a discovered publisher's offer) in rosbag2's form."""

    def dur(d: Any) -> dict[str, int]:
        ns = int(d.nanoseconds)
        return {"sec": ns // NS_PER_S, "nsec": ns % NS_PER_S}

    return {
        "history": p.history.short_key,
        "depth": int(p.depth),
        "reliability": p.reliability.short_key,
        "durability": p.durability.short_key,
        "deadline": dur(p.deadline),
        "lifespan": dur(p.lifespan),
        "liveliness": p.liveliness.short_key,
        "liveliness_lease_duration": dur(p.liveliness_lease_duration),
        "avoid_ros_namespace_conventions": bool(p.avoid_ros_namespace_conventions),
    }


def adapted_qos(offers: Sequence[QoSProfile], default: QoSProfile) -> QoSProfile:
    """rosbag2's subscription QoS for a set of publisher offers: reliable / transient-local
    only if every publisher offers it (so the subscription matches them all); the history
    depth is the project profile's (the table's subscription depth: 500 for the probe
    frames), at least 100 (a recorder must not drop bursts)."""
    reliable = bool(offers) and all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
    latched = bool(offers) and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(int(default.depth), 100),
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


@dataclass
class _Wanted:
    topic: str  # absolute
    type_name: str
    default_qos: QoSProfile
    has_stamp: bool
    subscribed: bool = False


class Recorder(Node):
    """Subscribes to the saw's topics as their publishers appear and writes every message
    to ``writer``. The caller owns the writer (finishes it)."""

    def __init__(
        self,
        writer: BagWriter,
        saw_namespace: str = DEFAULT_NAMESPACE,
        *,
        discovery_period_s: float = 0.1,
        flush_interval_s: float = 1.0,
        **kwargs: Any,
    ) -> None:
        super().__init__(RECORDER_NODE_NAME, namespace=saw_namespace, **kwargs)
        self.writer = writer
        ns = self.get_namespace().rstrip("/")
        self.wanted = [
            _Wanted(t if t.startswith("/") else f"{ns}/{t}", typ, q, stamp_offset(typ))
            for t, typ, q in RECORDED_TOPICS
        ]
        self.received: dict[str, int] = {}
        self.errors = 0
        #: Messages without a stamp received while the clock read 0 (sim time not started):
        #: (topic, type, data), written at the first clock time.
        self.pending: list[tuple[str, str, bytes]] = []
        #: The write error that stopped the recording (disk full), if any.
        self.failure: BagWriteError | None = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(discovery_period_s, self.discover, clock=steady)
        if flush_interval_s > 0:
            self.create_timer(flush_interval_s, self._flush, clock=steady)
        self.discover()

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher of the expected type."""
        for w in self.wanted:
            if w.subscribed:
                continue
            infos = [
                i for i in self.get_publishers_info_by_topic(w.topic) if i.topic_type == w.type_name
            ]
            if not infos:
                continue
            offers = [i.qos_profile for i in infos]
            sub_qos = adapted_qos(offers, w.default_qos)
            w.subscribed = True
            try:
                self.writer.add_topic(w.topic, w.type_name, [qos_dict(o) for o in offers])
            except BagError as exc:
                self.errors += 1
                self.get_logger().error(f"{w.topic}: not recorded: {exc}")
                continue
            self.create_subscription(
                message_class(w.type_name),
                w.topic,
                self._callback(w),
                sub_qos,
                raw=True,
            )
            self.get_logger().info(
                f"recording {w.topic} ({w.type_name}, {sub_qos.reliability.short_key}, "
                f"{sub_qos.durability.short_key})"
            )

    def _callback(self, w: _Wanted) -> Any:
        topic, type_name, has_stamp = w.topic, w.type_name, w.has_stamp
        clock = self.get_clock()
        received = self.received
        writer = self.writer

        def on_message(data: bytes) -> None:
            now = clock.now().nanoseconds
            pub = now
            if has_stamp and len(data) >= 12:
                sec, nsec = _STAMP.unpack_from(data, 4)
                if sec >= 0 and nsec < NS_PER_S:
                    pub = sec * NS_PER_S + nsec
            if now <= 0:
                # the clock has not started (sim time before the first /clock)
                if pub <= 0:
                    self._hold(topic, type_name, data)
                    return
                now = pub
            elif self.pending:
                self.write_pending(now)
            try:
                writer.write_raw(topic, type_name, data, now, pub)
            except BagWriteError as exc:  # disk full: the recording stops (run() says why)
                self.failure = self.failure or exc
                return
            except BagError as exc:
                self.errors += 1
                self.get_logger().error(f"{topic}: message not recorded: {exc}")
                return
            received[topic] = received.get(topic, 0) + 1

        return on_message

    def _flush(self) -> None:
        if self.failure is not None:
            return
        try:
            self.writer.flush()
        except BagWriteError as exc:
            self.failure = exc

    def _hold(self, topic: str, type_name: str, data: bytes) -> None:
        if len(self.pending) >= MAX_PENDING:
            self.errors += 1
            self.get_logger().error(
                f"{topic}: message not recorded: {MAX_PENDING} messages already wait for "
                "the clock to start (use_sim_time without /clock?)"
            )
            return
        self.pending.append((topic, type_name, bytes(data)))

    def write_pending(self, log_time_ns: int) -> None:
        """Write the messages that waited for the clock, at ``log_time_ns`` (> 0)."""
        pending, self.pending = self.pending, []
        for topic, type_name, data in pending:
            try:
                self.writer.write_raw(topic, type_name, data, log_time_ns, log_time_ns)
            except BagError as exc:
                self.errors += 1
                self.get_logger().error(f"{topic}: message not recorded: {exc}")
                continue
            self.received[topic] = self.received.get(topic, 0) + 1


#: Most stampless messages kept while the clock has not started.
MAX_PENDING = 10000


# -- command line --------------------------------------------------------------------------
def _parse(args: argparse.Namespace | Sequence[str] | None) -> argparse.Namespace:
    if isinstance(args, argparse.Namespace):
        return args
    p = argparse.ArgumentParser(prog="disk-flutter record", description=__doc__)
    add_arguments(p)
    argv = list(sys.argv[1:] if args is None else args)
    ns, extra = p.parse_known_args(argv)
    ns.ros_args = extra
    return ns


def run(args: argparse.Namespace | Sequence[str] | None = None) -> int:
    """Entry point of ``disk-flutter record``: records until SIGINT/SIGTERM or --duration;
    returns 0 (2 on a bag error)."""
    a = _parse(args)
    ros_args = list(getattr(a, "ros_args", None) or [])
    stop = {"flag": False}

    def on_signal(signum: int, frame: Any) -> None:
        stop["flag"] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    context = rclpy.Context()
    writer: BagWriter | None = None
    node: Recorder | None = None
    code = 0
    try:
        writer = BagWriter(
            a.out,
            overwrite=bool(getattr(a, "force", False)),
            metadata={
                "disk_flutter_ros": {
                    "recorder": f"disk_flutter_ros {__version__}",
                    "namespace": a.namespace,
                    "started_wall_time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                }
            },
        )
        rclpy.init(
            args=["disk-flutter-record", *ros_args],
            context=context,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        node = Recorder(
            writer, a.namespace, flush_interval_s=float(a.flush_interval), context=context
        )
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = None if a.duration is None else time.monotonic() + float(a.duration)
        while not stop["flag"] and context.ok() and node.failure is None:
            if deadline is not None and time.monotonic() >= deadline:
                break
            executor.spin_once(timeout_sec=0.05)
        executor.shutdown()
    except BagError as exc:
        sys.stderr.write(f"disk-flutter record: error: {exc}\n")
        code = 2
    finally:
        if writer is not None:
            try:
                if node is not None and node.pending and node.failure is None:
                    node.write_pending(time.time_ns())  # the clock never started
                writer.finish()
            except BagWriteError as exc:
                # one line, no traceback: the recording stopped, the bag stays readable
                sys.stderr.write(f"disk-flutter record: error: {exc}; recording stopped\n")
                code = 2
        if node is not None:
            node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
        for s, h in old.items():
            signal.signal(s, h)
    if writer is not None:
        counts = writer.counts
        if code == 2 and writer.mcap_path.exists():
            from ..bag import summary

            # what the file really holds (the messages of the chunk that did not fit are
            # not in it): counted by reading it
            counts = summary(writer.mcap_path, scan=True).counts
        if getattr(a, "json", False):
            out = {"bag": str(writer.path), "counts": counts, "message_count": sum(counts.values())}
            sys.stdout.write(json.dumps(out) + "\n")
        else:
            sys.stdout.write(f"recorded {sum(counts.values())} messages to {writer.path}\n")
            for topic, n in sorted(counts.items()):
                sys.stdout.write(f"  {topic:40s} {n:8d}\n")
        sys.stdout.flush()
    return code


if __name__ == "__main__":
    sys.exit(run())
