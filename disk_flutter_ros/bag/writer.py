"""rosbag2-compatible MCAP writer (the low-level ``mcap`` writer, no rclpy).

What it writes, as rosbag2 (Jazzy) does: profile ``ros2``; one schema per message type,
encoding ``ros2msg``, named ``pkg/msg/Type``, holding the full definition (schemas.py);
one channel per topic, message encoding ``cdr``, channel metadata ``offered_qos_profiles``
(YAML) and ``topic_type_hash`` (RIHS01); at the end a ``rosbag2`` metadata record whose
``serialized_metadata`` is the bag metadata YAML (version 9). Differences from rosbag2's
defaults, all within the format: chunks are zstd-compressed (lz4 or none if zstandard is
missing) and carry CRCs.

Layout: a path ending in ``.mcap`` is written as that bare file; any other path is a
rosbag2 bag *directory* ``<path>/<name>_0.mcap`` + ``<path>/metadata.yaml`` (written at
finish, as rosbag2 does).

Crash safety: the file is written without a user-space buffer, and every finished chunk
(``chunk_size``, default 1 MiB, or an explicit :meth:`BagWriter.flush`) goes to the OS in
one write; a process killed mid-recording leaves a file whose complete chunks are readable
(reader.py reports the cut). Metadata records given at construction are written first.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import threading
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType
from mcap.writer import Writer as McapWriter

from .. import __version__
from . import qos, schemas
from .errors import BagClosedError, BagError, BagExistsError, BagWriteError, SerializationError
from .msgdef import full_name

ROSBAG2_METADATA = "rosbag2"
#: Name of the project's metadata record (disk model JSON, scenario ground truth, ...).
PROJECT_METADATA = "disk_flutter_ros"
METADATA_VERSION = 9
DEFAULT_ROS_DISTRO = "jazzy"
_U64_MAX = 2**64 - 1


class _UnbufferedSink:
    """A file without a user-space buffer that the mcap writer does not re-wrap (it wraps
    RawIOBase objects in a BufferedWriter): each write reaches the OS whole."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._raw = io.FileIO(path, "wb")
        self._pos = 0
        #: The first write error (then nothing more is written).
        self.failure: BagWriteError | None = None

    def write(self, data: bytes | bytearray | memoryview) -> int:
        if self.failure is not None:
            raise self.failure
        view = memoryview(data)
        total = len(view)
        try:
            while view:
                n = self._raw.write(view)
                if n is None:  # pragma: no cover - blocking file
                    continue
                view = view[n:]
        except OSError as exc:
            # Cut the file back to the end of the last whole write (a record or a chunk):
            # what was written before stays readable, nothing half-written follows it.
            with contextlib.suppress(OSError):
                self._raw.truncate(self._pos)
                self._raw.seek(self._pos)
            self.failure = BagWriteError(
                f"{_write_problem(exc)}: nothing more is written; the bag is readable up to "
                f"byte {self._pos}",
                self.path,
                self._pos,
            )
            raise self.failure from exc
        self._pos += total
        return total

    def write_ending(self) -> bool:
        """After a write error: try to end the file with a data-end record and an empty
        footer (50 bytes) so that readers see a finished data section. False if even that
        does not fit (the file then ends at its last whole record)."""
        ending = (
            b"\x0f"
            + (4).to_bytes(8, "little")
            + bytes(4)  # data end, no CRC
            + b"\x02"
            + (20).to_bytes(8, "little")
            + bytes(20)  # footer, no summary
            + b"\x89MCAP0\r\n"
        )
        try:
            self._raw.write(ending)
            os.fsync(self._raw.fileno())
        except OSError:
            with contextlib.suppress(OSError):
                self._raw.truncate(self._pos)
            return False
        self._pos += len(ending)
        return True

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._raw.fileno())

    def close(self) -> None:
        self._raw.close()


def _write_problem(exc: OSError) -> str:
    if exc.errno == errno.ENOSPC:
        return "disk full (No space left on device)"
    if exc.errno == errno.EFBIG:
        return "file size limit reached (File too large)"
    if exc.errno == errno.EDQUOT:
        return "disk quota exceeded"
    return f"cannot write ({exc.strerror or exc})"


def _compression(name: str) -> CompressionType:
    name = name.lower()
    if name == "auto":
        try:
            import zstandard  # noqa: F401

            return CompressionType.ZSTD
        except ImportError:  # pragma: no cover
            try:
                import lz4.frame  # noqa: F401

                return CompressionType.LZ4
            except ImportError:
                return CompressionType.NONE
    table = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
    if name not in table:
        raise BagError(f"compression = {name!r}: expected auto, zstd, lz4 or none")
    return table[name]


def _check_str_dict(what: str, data: Mapping[str, str]) -> dict[str, str]:
    if not isinstance(data, Mapping):
        raise SerializationError(f"{what}: expected a dict of str to str, got {type(data)}")
    for k, v in data.items():
        if not isinstance(k, str) or not isinstance(v, str):
            raise SerializationError(
                f"{what}: keys and values must be str (json.dumps other data), got "
                f"{k!r}: {type(v).__name__}"
            )
    return dict(data)


class _Topic:
    __slots__ = ("channel_id", "count", "qos", "type_hash", "type_name")

    def __init__(
        self, channel_id: int, type_name: str, qos_profiles: list[dict[str, Any]], thash: str
    ) -> None:
        self.channel_id = channel_id
        self.type_name = type_name
        self.qos = qos_profiles
        self.type_hash = thash
        self.count = 0


class BagWriter:
    """Write a rosbag2-compatible MCAP bag.

    ``path``: ``x.mcap`` (bare file) or a bag directory (see the module docstring).
    ``metadata``: metadata records ``{name: {key: str value}}`` written right away (e.g.
    ``{"disk_flutter_ros": {"disk_model": json.dumps(...)}}``).
    ``custom_data``: str -> str pairs for the rosbag2 metadata's ``custom_data``.

    Use as a context manager, or call :meth:`finish` (idempotent; :meth:`close` is the
    same). Thread-safe.
    """

    def __init__(
        self,
        path: str | Path,
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        *,
        chunk_size: int = 1024 * 1024,
        compression: str = "auto",
        custom_data: Mapping[str, str] | None = None,
        overwrite: bool = False,
        ros_distro: str | None = None,
    ) -> None:
        p = Path(path)
        if p.suffix == ".mcap":
            self.bag_dir: Path | None = None
            self.mcap_path = p
            if p.exists() and not overwrite:
                raise BagExistsError("exists already (--force replaces it)", p)
            if p.parent and not p.parent.exists():
                p.parent.mkdir(parents=True)
        else:
            if p.exists() and (not p.is_dir() or any(p.iterdir())):
                raise BagExistsError("bag directory exists already and is not empty", p)
            p.mkdir(parents=True, exist_ok=True)
            self.bag_dir = p
            self.mcap_path = p / f"{p.name}_0.mcap"
        self.path = p
        self._custom = _check_str_dict("custom_data", custom_data or {})
        self._distro = ros_distro or os.environ.get("ROS_DISTRO") or DEFAULT_ROS_DISTRO
        self._lock = threading.RLock()
        self._topics: dict[str, _Topic] = {}
        self._schema_ids: dict[str, int] = {}
        self._t_min: int | None = None
        self._t_max: int | None = None
        self._finished = False
        self._sink = _UnbufferedSink(self.mcap_path)
        try:
            self._mcap = McapWriter(
                self._sink,  # type: ignore[arg-type]
                chunk_size=int(chunk_size),
                compression=_compression(compression),
                enable_crcs=True,
            )
            self._mcap.start(
                profile="ros2", library=f"disk_flutter_ros/{__version__} {LIBRARY_IDENTIFIER}"
            )
            for name, data in (metadata or {}).items():
                self.add_metadata(name, data)
        except BaseException:
            self._sink.close()
            raise

    # -- context manager -------------------------------------------------------------------
    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.finish()  # what was written is valid: finish the bag even on an exception

    # -- topics ----------------------------------------------------------------------------
    def add_topic(
        self,
        topic: str,
        type_name: str,
        qos_profiles: Sequence[Mapping[str, Any]] | None = None,
    ) -> None:
        """Declare a topic (optional: write() declares topics on first use).

        ``qos_profiles``: the offered QoS profiles to record (qos.profile() dicts); default:
        the project's profile for that topic name (qos.for_topic).
        """
        with self._lock:
            self._topic(topic, type_name, qos_profiles)

    def _topic(
        self, topic: str, type_name: str, qos_profiles: Sequence[Mapping[str, Any]] | None
    ) -> _Topic:
        self._check_open()
        name = full_name(type_name)
        t = self._topics.get(topic)
        if t is not None:
            if t.type_name != name:
                raise BagError(
                    f"topic {topic} has type {t.type_name}; cannot write a {name} to it",
                    self.mcap_path,
                )
            return t
        if not topic.startswith("/"):
            raise BagError(f"topic {topic!r} must be an absolute name (/ns/topic)")
        schema_id = self._schema_ids.get(name)
        if schema_id is None:
            text = schemas.definition(name)
            schema_id = self._mcap.register_schema(name, "ros2msg", text.encode("utf-8"))
            self._schema_ids[name] = schema_id
        profiles = [dict(p) for p in (qos_profiles or [qos.for_topic(topic)])]
        thash = schemas.type_hash(name)
        channel_id = self._mcap.register_channel(
            topic,
            "cdr",
            schema_id,
            {"offered_qos_profiles": qos.to_yaml(profiles), "topic_type_hash": thash},
        )
        t = self._topics[topic] = _Topic(channel_id, name, profiles, thash)
        return t

    # -- messages --------------------------------------------------------------------------
    def write(
        self,
        topic: str,
        type_name: str,
        message: Any,
        log_time_ns: int,
        publish_time_ns: int | None = None,
    ) -> None:
        """Serialize ``message`` (an rclpy message, a decoded bag message or a dict) with the
        type's schema and write it. ``log_time_ns``: receive/record time; ``publish_time_ns``:
        e.g. the header stamp (default: log_time_ns)."""
        data = schemas.codec(type_name).encode(message)
        self.write_raw(topic, type_name, data, log_time_ns, publish_time_ns)

    def write_raw(
        self,
        topic: str,
        type_name: str,
        data: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Write an already CDR-serialized message (e.g. rclpy.serialization output)."""
        log_t = self._time("log_time_ns", log_time_ns)
        pub_t = log_t if publish_time_ns is None else self._time("publish_time_ns", publish_time_ns)
        raw = bytes(data)
        if len(raw) < 4 or raw[0] != 0 or raw[1] not in (0, 1):
            raise SerializationError(
                f"{topic}: {len(raw)} bytes do not start with a CDR encapsulation header"
            )
        with self._lock:
            t = self._topic(topic, type_name, None)
            self._mcap.add_message(t.channel_id, log_t, raw, pub_t, sequence)
            t.count += 1
            self._t_min = log_t if self._t_min is None else min(self._t_min, log_t)
            self._t_max = log_t if self._t_max is None else max(self._t_max, log_t)

    @staticmethod
    def _time(what: str, value: int) -> int:
        try:
            v = int(value)
        except (TypeError, ValueError):
            raise SerializationError(f"{what} = {value!r}: expected an integer (ns)") from None
        if v != value or not 0 <= v <= _U64_MAX:
            raise SerializationError(f"{what} = {value!r}: expected an integer in [0, 2**64)")
        return v

    # -- metadata --------------------------------------------------------------------------
    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record now (str keys and values; json.dumps structured data).
        The ``rosbag2`` record is the writer's own and is written at finish."""
        if name == ROSBAG2_METADATA:
            raise BagError("the 'rosbag2' metadata record is written by the writer at finish")
        values = _check_str_dict(f"metadata {name!r}", data)
        with self._lock:
            self._check_open()
            self._mcap.add_metadata(name, values)

    # -- state -----------------------------------------------------------------------------
    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        with self._lock:
            return {k: t.count for k, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        with self._lock:
            return sum(t.count for t in self._topics.values())

    @property
    def finished(self) -> bool:
        return self._finished

    def _check_open(self) -> None:
        if self._finished:
            raise BagClosedError("the bag writer is finished", self.mcap_path)

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS (a recorder calls this
        periodically so that a kill loses at most that period)."""
        with self._lock:
            if not self._finished:
                self._mcap.flush()

    def bag_metadata(self) -> dict[str, Any]:
        """The rosbag2 bag metadata (version 9) of what has been written so far."""
        with self._lock:
            t0 = self._t_min or 0
            duration = (self._t_max - t0) if self._t_max is not None else 0
            rel = self.mcap_path.name
            count = self.message_count
            return {
                "version": METADATA_VERSION,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": t0},
                "message_count": count,
                "topics_with_message_count": [
                    {
                        "topic_metadata": {
                            "name": topic,
                            "type": t.type_name,
                            "serialization_format": "cdr",
                            "offered_qos_profiles": t.qos,
                            "type_description_hash": t.type_hash,
                        },
                        "message_count": t.count,
                    }
                    for topic, t in self._topics.items()
                ],
                "compression_format": "",
                "compression_mode": "",
                "relative_file_paths": [rel],
                "files": [
                    {
                        "path": rel,
                        "starting_time": {"nanoseconds_since_epoch": t0},
                        "duration": {"nanoseconds": duration},
                        "message_count": count,
                    }
                ],
                "custom_data": dict(self._custom) or None,
                "ros_distro": self._distro,
            }

    def finish(self) -> None:
        """Write the rosbag2 metadata record, the summary and footer, close the file and (bag
        directory) write metadata.yaml. Idempotent."""
        with self._lock:
            if self._finished:
                return
            self._finished = True
            failure = self._sink.failure
            try:
                meta = self.bag_metadata()
                if failure is None:
                    try:
                        self._mcap.add_metadata(
                            ROSBAG2_METADATA, {"serialized_metadata": qos.yaml_text(meta)}
                        )
                        self._mcap.finish()
                        self._sink.fsync()
                    except BagWriteError as exc:
                        failure = exc
                if failure is not None:
                    # the summary cannot be written: end the data section if 50 bytes fit
                    ended = self._sink.write_ending()
                    raise BagWriteError(
                        f"{failure.reason}; the bag was "
                        + ("ended with a data-end record" if ended else "left as it is")
                        + " (no summary: readers count its messages by reading it)",
                        self.mcap_path,
                        failure.offset,
                    ) from None
            finally:
                self._sink.close()
            if self.bag_dir is not None:
                text = qos.yaml_text({"rosbag2_bagfile_information": meta})
                tmp = self.bag_dir / "metadata.yaml.tmp"
                tmp.write_text(text, encoding="utf-8")
                tmp.replace(self.bag_dir / "metadata.yaml")

    close = finish
