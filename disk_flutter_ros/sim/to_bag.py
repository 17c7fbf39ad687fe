"""Write a simulator run straight into a rosbag2-compatible MCAP bag (no ROS needed).

The bag carries, besides the speed and probe topics of the saw's namespace, a
``disk_flutter_ros`` metadata record with the disk model, the scenario's ground truth and
the simulator settings (JSON), so replay can rebuild the map and check the truth.

Serialisation: the messages of one probe (or of the speed topic) differ only in their
stamp, their samples and the speed, so each is serialised once with the bag's CDR codec
as a template and the rest is patched into a copy of it (the same bytes as the codec's,
checked against the codec on the first message of every template; a template that does
not match is not used).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..bag import PROJECT_METADATA, BagWriter
from ..bag.schemas import codec
from ..solver.model import DiskModel
from ..vocabulary import NS_PER_S, PROBE_TOPIC, SPEED_TOPIC, stamp_fields
from . import ProbeFrameData, SimConfig, SimEvent, SpeedSample

SPEED_TYPE = "disk_flutter_msgs/msg/SpindleSpeed"
PROBE_TYPE = "disk_flutter_msgs/msg/ProbeFrame"

#: std_msgs/Header's stamp (int32 sec, uint32 nanosec), right after the 4-byte CDR header.
_STAMP = struct.Struct("<iI")
_STAMP_AT = 4
_F64 = struct.Struct("<d")
_U32 = struct.Struct("<I")
_F32 = np.dtype("<f4")


def topic(namespace: str, name: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def speed_message(ev: SpeedSample, saw_id: str) -> dict[str, Any]:
    """The SpindleSpeed message (a dict for the bag's codec) of a speed sample."""
    return {
        "header": {"stamp": stamp_fields(ev.stamp_ns), "frame_id": ""},
        "saw_id": saw_id,
        "speed_rpm": float(ev.speed_rpm),
    }


def probe_message(ev: ProbeFrameData) -> dict[str, Any]:
    """The ProbeFrame message (a dict for the bag's codec) of a probe frame."""
    return {
        "header": {"stamp": stamp_fields(ev.stamp_ns), "frame_id": ""},
        "probe_id": ev.probe_id,
        "sample_rate_hz": float(ev.sample_rate_hz),
        "radius_m": float(ev.radius_m),
        "angle_rad": float(ev.angle_rad),
        "samples_m": ev.samples_m,
    }


class _Templates:
    """CDR bytes of the run's messages from per-message-kind templates (see the module doc).

    ``speed`` / ``frame`` return the serialised message, or None when the template does
    not reproduce the codec (or a value does not fit): the caller then uses the codec.
    """

    def __init__(self, saw_id: str) -> None:
        self._saw_id = saw_id
        self._speed: list[bytes | None] = []  # [template] once built
        self._frames: dict[tuple[str, float, float, float], bytes | None] = {}

    def speed(self, ev: SpeedSample) -> bytes | None:
        if not self._speed:
            template: bytes | None = codec(SPEED_TYPE).encode(
                speed_message(SpeedSample(0, 0.0), self._saw_id)
            )
            want = codec(SPEED_TYPE).encode(speed_message(ev, self._saw_id))
            if template is not None and self._patch_speed(template, ev) != want:
                template = None
            self._speed.append(template)
        template = self._speed[0]
        return None if template is None else self._patch_speed(template, ev)

    def frame(self, ev: ProbeFrameData) -> bytes | None:
        if not (isinstance(ev.samples_m, np.ndarray) and ev.samples_m.dtype == _F32):
            return None
        key = (ev.probe_id, float(ev.sample_rate_hz), float(ev.radius_m), float(ev.angle_rad))
        if key not in self._frames:
            empty = ProbeFrameData(ev.probe_id, 0, *key[1:], np.zeros(0, dtype=np.float32))
            template: bytes | None = codec(PROBE_TYPE).encode(probe_message(empty))
            want = codec(PROBE_TYPE).encode(probe_message(ev))
            if template is not None and self._patch_frame(template, ev) != want:
                template = None
            self._frames[key] = template
        template = self._frames[key]
        return None if template is None else self._patch_frame(template, ev)

    @staticmethod
    def _patch_speed(template: bytes, ev: SpeedSample) -> bytes | None:
        out = bytearray(template)
        try:
            _STAMP.pack_into(out, _STAMP_AT, ev.stamp_ns // NS_PER_S, ev.stamp_ns % NS_PER_S)
            _F64.pack_into(out, len(out) - 8, float(ev.speed_rpm))
        except (struct.error, TypeError):
            return None
        return bytes(out)

    @staticmethod
    def _patch_frame(template: bytes, ev: ProbeFrameData) -> bytes | None:
        # the template ends with the samples' count (0); the float32 data follow it
        samples = ev.samples_m
        if samples.ndim != 1:
            return None
        out = bytearray(template)
        try:
            _STAMP.pack_into(out, _STAMP_AT, ev.stamp_ns // NS_PER_S, ev.stamp_ns % NS_PER_S)
            _U32.pack_into(out, len(out) - 4, samples.shape[0])
        except (struct.error, TypeError):
            return None
        out += samples.tobytes()
        return bytes(out)


def run_metadata(
    model: DiskModel,
    scenario: str,
    config: SimConfig,
    seed: int,
    ground_truth: Mapping[str, Any],
) -> dict[str, Any]:
    """The project metadata of a simulated run, as replay reads it: the disk model (the
    map is rebuilt from it), the scenario's name, the simulator settings, the seed and the
    ground truth (for a plain profile: ``{"profile": text}``)."""
    return {
        "disk_model": model.to_dict(),
        "scenario": scenario,
        "sim_config": config.to_dict(),
        "seed": seed,
        "ground_truth": dict(ground_truth),
    }


def write_sim_bag(
    path: str | Path,
    events: Iterable[SimEvent],
    namespace: str,
    saw_id: str,
    metadata: Callable[[], Mapping[str, Any]],
    overwrite: bool = False,
) -> dict[str, int]:
    """Write ``events`` to a bag at ``path``.

    ``metadata`` is called once the events are exhausted (so the ground truth can be the
    one the simulation achieved); its values are stored as JSON in the project's metadata
    record. Returns the message count per topic.
    """
    speed_topic, probe_topic = topic(namespace, SPEED_TOPIC), topic(namespace, PROBE_TOPIC)
    templates = _Templates(saw_id)
    with BagWriter(path, overwrite=overwrite) as bag:
        bag.add_topic(speed_topic, SPEED_TYPE)
        bag.add_topic(probe_topic, PROBE_TYPE)
        for ev in events:
            if isinstance(ev, ProbeFrameData):
                data = templates.frame(ev)
                if data is None:
                    bag.write(probe_topic, PROBE_TYPE, probe_message(ev), ev.stamp_ns)
                else:
                    bag.write_raw(probe_topic, PROBE_TYPE, data, ev.stamp_ns)
            elif isinstance(ev, SpeedSample):
                data = templates.speed(ev)
                if data is None:
                    bag.write(speed_topic, SPEED_TYPE, speed_message(ev, saw_id), ev.stamp_ns)
                else:
                    bag.write_raw(speed_topic, SPEED_TYPE, data, ev.stamp_ns)
        record = {k: json.dumps(v, sort_keys=True) for k, v in metadata().items()}
        bag.add_metadata(PROJECT_METADATA, record)
        return bag.counts
