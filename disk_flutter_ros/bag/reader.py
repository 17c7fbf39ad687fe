"""Read rosbag2 MCAP bags (ours or rosbag2's) lazily, without rclpy, robust to damage.

* :func:`read_messages` / :meth:`BagReader.messages`: ``BagMessage(topic, type_name,
  log_time_ns, message)`` in file order (= write order; a recorder writes in receive order),
  decoded with the bag's own schemas (msgdef.py, cdr.py: rosbags' codecs; numeric arrays
  become numpy arrays without a per-element loop). Filters: ``topics`` (absolute names),
  ``start_ns <= log_time < end_ns`` (chunks wholly outside the window are not even
  decompressed).
* :meth:`BagReader.raw_messages`: the CDR bytes and publish time instead of a decoded object.
* :func:`read_metadata`: ``{record name: {key: value}}`` (last record of a name wins).
* :func:`summary`: message counts per topic, time range, completeness, damages.

Damage (a truncated file, a chunk failing its CRC, not decompressing or naming a compression
that cannot be read, a malformed record): every complete message before the damage is
yielded, then, with ``on_damage="raise"`` (the default), a :class:`TruncatedBagError` /
:class:`CorruptChunkError` / :class:`UnsupportedCompressionError` naming the file and the
byte offset is raised. With ``on_damage="report"`` nothing is raised: damaged chunks are
skipped when the file's framing allows it (a cut ends the file), undecodable messages are
skipped, and every problem is listed in ``BagReader.damages``; ``BagReader.counts`` holds
the messages delivered per topic, ``summary()`` those present.
"""

from __future__ import annotations

import bisect
import os
import re
import struct
import zlib
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, BinaryIO, NamedTuple

from . import _mcap as mc
from .cdr import Codec
from .errors import (
    BagError,
    BagFormatError,
    BagNotFoundError,
    CorruptChunkError,
    SchemaParseError,
    SerializationError,
    TruncatedBagError,
    UnknownSchemaError,
    UnsupportedCompressionError,
)
from .msgdef import parse_definition


class BagMessage(NamedTuple):
    """A decoded message: unpacks as ``topic, type_name, log_time_ns, message``."""

    topic: str
    type_name: str
    log_time_ns: int
    message: Any


class RawMessage(NamedTuple):
    """A message as stored: CDR bytes (with the encapsulation header)."""

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    sequence: int


@dataclass(frozen=True)
class TopicInfo:
    type_name: str
    message_count: int
    offered_qos_profiles: str = ""  # YAML, as in the channel metadata
    type_hash: str = ""


@dataclass(frozen=True)
class BagSummary:
    """What a bag holds. ``complete``: every file ends with its summary and footer and no
    damage was found; otherwise the counts are those of the readable messages."""

    path: str
    files: tuple[str, ...]
    complete: bool
    message_count: int
    topics: dict[str, TopicInfo]
    start_ns: int | None
    end_ns: int | None
    metadata_names: tuple[str, ...]
    damages: tuple[BagError, ...] = ()
    profile: str = ""
    library: str = ""

    @property
    def duration_ns(self) -> int:
        if self.start_ns is None or self.end_ns is None:
            return 0
        return self.end_ns - self.start_ns

    @property
    def counts(self) -> dict[str, int]:
        return {k: v.message_count for k, v in self.topics.items()}

    def __str__(self) -> str:
        lines = [
            f"{self.path}: {self.message_count} messages, "
            f"{self.duration_ns / 1e9:.3f} s, {'complete' if self.complete else 'INCOMPLETE'}"
        ]
        for topic, t in sorted(self.topics.items()):
            lines.append(f"  {topic:40s} {t.type_name:40s} {t.message_count:8d}")
        lines += [f"  damage: {d}" for d in self.damages]
        return "\n".join(lines)


def bag_files(path: str | Path) -> list[Path]:
    """The .mcap files of a bag: the file itself, or a bag directory's ``*.mcap`` in
    rosbag2's split order (``name_0.mcap``, ``name_1.mcap``, ...)."""
    p = Path(path)
    if p.is_file():
        return [p]
    if p.is_dir():
        files = [f for f in p.iterdir() if f.suffix == ".mcap" and f.is_file()]
        if not files:
            raise BagNotFoundError("bag directory holds no .mcap file", p)

        def key(f: Path) -> tuple[str, int, str]:
            m = re.match(r"^(.*?)(\d+)$", f.stem)
            return (m.group(1), int(m.group(2)), f.name) if m else (f.stem, -1, f.name)

        return sorted(files, key=key)
    if p.exists():
        # a FIFO, a socket, a device: reading one could block for ever or never end
        raise BagFormatError(f"not a regular file or a directory ({_file_kind(p)}): not a bag", p)
    raise BagNotFoundError("no such bag file or directory", p)


def _file_kind(p: Path) -> str:
    if p.is_fifo():
        return "a FIFO"
    if p.is_socket():
        return "a socket"
    if p.is_char_device() or p.is_block_device():
        return "a device"
    return "not a regular file"


@dataclass
class _FileState:
    path: Path
    schemas: dict[int, mc.Schema] = field(default_factory=dict)
    channels: dict[int, mc.Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    metadata_index: list[tuple[int, int, str]] = field(default_factory=list)
    statistics: mc.Statistics | None = None
    has_footer: bool = False
    indexed: bool = False  # schemas and channels known from the summary section
    profile: str = ""
    library: str = ""
    data_end: bool = False
    #: Offsets of the chunk records, from the summary's chunk index (ascending; empty when
    #: the file has no valid summary): where reading resumes after damage.
    chunk_offsets: list[int] = field(default_factory=list)


_Hit = tuple[mc.Channel, int, int, int, int, memoryview]  # channel, place, log, pub, seq, data


class BagReader:
    """Reader of one bag (a .mcap file or a rosbag2 bag directory).

    ``on_damage``: ``"raise"`` or ``"report"`` (module docstring). ``validate_crc``: check
    chunk CRCs (cheap; on by default).
    """

    def __init__(
        self, path: str | Path, *, on_damage: str = "raise", validate_crc: bool = True
    ) -> None:
        if on_damage not in ("raise", "report"):
            raise BagError(f"on_damage = {on_damage!r}: expected 'raise' or 'report'")
        self.path = Path(path)
        self.files = bag_files(self.path)
        self.on_damage = on_damage
        self.validate_crc = validate_crc
        #: Problems met so far (report mode), in order.
        self.damages: list[BagError] = []
        #: Messages delivered so far, per topic.
        self.counts: dict[str, int] = {}
        #: Messages present but not delivered because they could not be decoded, per topic.
        self.undecodable: dict[str, int] = {}
        self._decompressor = mc.Decompressor()
        self._bad_channels: set[tuple[str, int]] = set()
        self._chunk_bad = False
        self._undefined: set[tuple[str, int]] = set()

    # -- public ----------------------------------------------------------------------------
    def messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[BagMessage]:
        """Decoded messages, lazily (see the module docstring)."""
        for st in self._states():
            by_channel: dict[int, Codec | None] = {}
            for ch, place, log_t, _pub, _seq, data in self._scan(
                st, True, _topic_set(topics), start_ns, end_ns
            ):
                try:
                    codec = by_channel[ch.id]
                except KeyError:
                    codec = by_channel[ch.id] = self._codec(st, ch)
                if codec is None:
                    self.undecodable[ch.topic] = self.undecodable.get(ch.topic, 0) + 1
                    continue
                try:
                    msg = codec.decode(data)
                except SerializationError as exc:
                    self.undecodable[ch.topic] = self.undecodable.get(ch.topic, 0) + 1
                    self._damage(
                        SerializationError(
                            f"topic {ch.topic} (log time {log_t}): {exc.reason}", st.path, place
                        )
                    )
                    continue
                self.counts[ch.topic] = self.counts.get(ch.topic, 0) + 1
                yield BagMessage(ch.topic, codec.type_name, log_t, msg)

    def raw_messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[RawMessage]:
        """Messages as stored (CDR bytes), lazily; same filters and damage handling."""
        for st in self._states():
            for ch, _place, log_t, pub_t, seq, data in self._scan(
                st, True, _topic_set(topics), start_ns, end_ns
            ):
                schema = st.schemas.get(ch.schema_id)
                type_name = schema.name if schema is not None else ""
                self.counts[ch.topic] = self.counts.get(ch.topic, 0) + 1
                yield RawMessage(ch.topic, type_name, log_t, pub_t, bytes(data), seq)

    def metadata(self) -> dict[str, dict[str, str]]:
        """Every metadata record, ``{name: {key: value}}`` (the last of a name wins)."""
        out: dict[str, dict[str, str]] = {}
        for st in self._states():
            if not self._metadata_from_index(st):
                for _hit in self._scan(st, False, None, None, None):
                    break  # a scan without chunks yields no messages: it fills st.metadata
            out.update(st.metadata)
        return out

    def summary(self, scan: bool = False) -> BagSummary:
        """Counts per topic and time range: from the files' statistics when they are
        complete (fast), else (or with ``scan=True``) by reading every message. Damage found
        is listed in the summary (not in ``self.damages``); in raise mode it raises."""
        topics: dict[str, TopicInfo] = {}
        start: int | None = None
        end: int | None = None
        complete = True
        names: list[str] = []
        profile = library = ""
        n_damages = len(self.damages)
        for st in self._states():
            counts: dict[int, int] = {}
            times: list[int] = []
            if st.statistics is not None and not scan:
                counts = dict(st.statistics.channel_message_counts)
                if st.statistics.message_count:
                    times = [st.statistics.message_start_time, st.statistics.message_end_time]
                self._metadata_from_index(st)
            else:
                lo = hi = None
                for ch, _p, log_t, _pub, _s, _d in self._scan(st, True, None, None, None):
                    counts[ch.id] = counts.get(ch.id, 0) + 1
                    lo = log_t if lo is None else min(lo, log_t)
                    hi = log_t if hi is None else max(hi, log_t)
                times = [] if lo is None or hi is None else [lo, hi]
                complete = complete and st.data_end
            complete = complete and st.has_footer
            for cid, ch in st.channels.items():
                schema = st.schemas.get(ch.schema_id)
                old = topics.get(ch.topic)
                n = counts.get(cid, 0) + (old.message_count if old else 0)
                topics[ch.topic] = TopicInfo(
                    schema.name if schema else "",
                    n,
                    ch.metadata.get("offered_qos_profiles", ""),
                    ch.metadata.get("topic_type_hash", ""),
                )
            if times:
                start = times[0] if start is None else min(start, times[0])
                end = times[1] if end is None else max(end, times[1])
            names += [n for n in st.metadata if n not in names]
            names += [n for _o, _l, n in st.metadata_index if n not in names]
            profile, library = profile or st.profile, library or st.library
        # the problems found are the summary's: not added to the reader's own list
        damages = tuple(self.damages[n_damages:])
        del self.damages[n_damages:]
        return BagSummary(
            str(self.path),
            tuple(str(f) for f in self.files),
            complete and not damages,
            sum(t.message_count for t in topics.values()),
            topics,
            start,
            end,
            tuple(names),
            damages,
            profile,
            library,
        )

    # -- damage ----------------------------------------------------------------------------
    def _damage(self, err: BagError) -> None:
        if isinstance(err, CorruptChunkError | UnsupportedCompressionError):
            self._chunk_bad = True
        if self.on_damage == "raise":
            raise err
        self.damages.append(err)

    # -- per file --------------------------------------------------------------------------
    def _states(self) -> Iterator[_FileState]:
        for path in self.files:
            st = _FileState(path)
            self._read_summary(st)
            yield st

    def _read_summary(self, st: _FileState) -> None:
        """Schemas, channels, statistics and metadata index from the summary section, if the
        file ends with a valid footer (a finished bag). Leaves ``st`` empty otherwise."""
        path = str(st.path)
        with open(st.path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            self._read_header(st, f, size)
            tail = 9 + mc.FOOTER_BODY.size + 8
            if size < 8 + tail:
                return
            f.seek(size - tail)
            end = f.read(tail)
            opcode, length = mc.RECORD_HEAD.unpack_from(end, 0)
            if end[-8:] != mc.MAGIC or opcode != mc.FOOTER or length != mc.FOOTER_BODY.size:
                return
            summary_start, _offsets, crc = mc.FOOTER_BODY.unpack_from(end, 9)
            footer_at = size - tail
            if summary_start == 0:
                st.has_footer = True
                return
            if not 8 <= summary_start <= footer_at:
                return
            f.seek(summary_start)
            body = f.read(footer_at - summary_start)
        if crc != 0 and zlib.crc32(end[: 9 + 16], zlib.crc32(body)) != crc:
            # Not fatal: the data section is still read record by record.
            if self.on_damage == "report":
                self.damages.append(
                    BagFormatError("summary section fails its CRC", path, summary_start)
                )
            return
        schemas: dict[int, mc.Schema] = {}
        channels: dict[int, mc.Channel] = {}
        index: list[tuple[int, int, str]] = []
        stats: mc.Statistics | None = None
        chunk_offsets: list[int] = []
        mv = memoryview(body)
        pos = 0
        try:
            while pos < len(mv):
                opcode, length = mc.RECORD_HEAD.unpack_from(mv, pos)
                rec = mv[pos + 9 : pos + 9 + length]
                if len(rec) != length:
                    return
                if opcode == mc.SCHEMA:
                    s = mc.parse_schema(rec)
                    schemas[s.id] = s
                elif opcode == mc.CHANNEL:
                    c = mc.parse_channel(rec)
                    channels[c.id] = c
                elif opcode == mc.STATISTICS:
                    stats = mc.parse_statistics(rec)
                elif opcode == mc.CHUNK_INDEX:
                    (chunk_at,) = struct.unpack_from("<Q", rec, 16)
                    if 8 <= chunk_at < summary_start:
                        chunk_offsets.append(chunk_at)
                elif opcode == mc.METADATA_INDEX:
                    off, ln = struct.unpack_from("<QQ", rec, 0)
                    name, _ = mc.read_str(rec, 16)
                    index.append((off, ln, name))
                pos += 9 + length
        except (struct.error, ValueError, UnicodeDecodeError):
            return
        st.schemas.update(schemas)
        st.channels.update(channels)
        st.statistics = stats
        st.metadata_index = index
        st.chunk_offsets = sorted(set(chunk_offsets))
        st.has_footer = True
        st.indexed = bool(channels)

    @staticmethod
    def _read_header(st: _FileState, f: BinaryIO, size: int) -> None:
        """Profile and library from the header record (the first record after the magic)."""
        f.seek(0)
        head = f.read(8 + 9)
        if len(head) < 17 or head[:8] != mc.MAGIC:
            return
        opcode, length = mc.RECORD_HEAD.unpack_from(head, 8)
        if opcode != mc.HEADER or 17 + length > size or length > 1 << 20:
            return
        try:
            st.profile, st.library = mc.parse_header(f.read(length))
        except (struct.error, ValueError, UnicodeDecodeError):
            return

    def _metadata_from_index(self, st: _FileState) -> bool:
        if not st.has_footer:
            return False
        with open(st.path, "rb") as f:
            for off, length, _name in st.metadata_index:
                f.seek(off)
                rec = f.read(length)
                try:
                    opcode, ln = mc.RECORD_HEAD.unpack_from(rec, 0)
                    if opcode != mc.METADATA or ln + 9 != length:
                        return False
                    name, values = mc.parse_metadata(memoryview(rec)[9:])
                except (struct.error, ValueError, UnicodeDecodeError):
                    return False
                st.metadata[name] = values
        return True

    def _scan(
        self,
        st: _FileState,
        chunks: bool,
        topics: set[str] | None,
        start: int | None,
        end: int | None,
    ) -> Iterator[_Hit]:
        """Walk the data section record by record; yield the messages that pass the filters
        (``chunks=False``: skip chunks, only collect metadata, schemas, channels)."""
        path = str(st.path)
        with open(st.path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            magic = f.read(8)
            if magic != mc.MAGIC:
                if len(magic) < 8 and mc.MAGIC.startswith(magic):
                    self._damage(
                        TruncatedBagError(
                            f"file of {size} bytes ends inside the MCAP magic", path, len(magic)
                        )
                    )
                    return
                raise BagFormatError("not an MCAP file (bad magic)", path, 0)
            pos = 8
            while True:
                head = f.read(9)
                if len(head) < 9:
                    reason = (
                        "file ends without the data-end record (recording interrupted?)"
                        if not head
                        else "file ends inside a record header"
                    )
                    self._damage(TruncatedBagError(reason, path, pos))
                    return
                opcode, length = mc.RECORD_HEAD.unpack(head)
                rec_end = pos + 9 + length
                what = mc.NAMES.get(opcode, f"opcode {opcode:#04x}")
                bad = ""
                if opcode == 0:
                    bad = "invalid record opcode 0x00 (a zeroed or damaged region)"
                elif rec_end > size:
                    bad = (
                        f"{what} record declares {length} bytes, past the end of the file "
                        f"({size} bytes)"
                    )
                elif opcode == mc.CHUNK and length > mc.MAX_CHUNK_BYTES + 4096:
                    bad = (
                        f"chunk record of {length} bytes, more than this reader takes "
                        f"({mc.MAX_CHUNK_BYTES} bytes)"
                    )
                if bad:
                    nxt = self._resume(st, f, pos, size)
                    if nxt is None:
                        if rec_end > size and opcode != 0 and not st.has_footer:
                            # nothing readable after it: the file was cut inside this record
                            self._damage(
                                TruncatedBagError(
                                    f"file ends inside a {what} record ({length} bytes from "
                                    f"byte {pos}, file has {size} bytes)",
                                    path,
                                    pos,
                                )
                            )
                        else:
                            self._damage(
                                BagFormatError(f"{bad}; no intact chunk after it", path, pos)
                            )
                        return
                    self._damage(
                        BagFormatError(
                            f"{bad}: bytes {pos} to {nxt} skipped, reading resumes at the "
                            f"chunk at byte {nxt}",
                            path,
                            pos,
                        )
                    )
                    f.seek(nxt)
                    pos = nxt
                    continue
                if opcode == mc.DATA_END:
                    st.data_end = True
                    return
                if opcode == mc.FOOTER:
                    return
                if opcode not in _READ or (opcode == mc.CHUNK and not chunks):
                    f.seek(rec_end)
                    pos = rec_end
                    continue
                body = memoryview(f.read(length))
                if opcode == mc.CHUNK:
                    self._chunk_bad = False
                    yield from self._chunk(st, body, pos, topics, start, end)
                    if self._chunk_bad and st.chunk_offsets:
                        # the chunk's own framing may be what is damaged: go on at the next
                        # chunk the summary's index knows (the records between are indexes)
                        nxt = self._next_chunk(st, pos)
                        if nxt is not None and nxt != rec_end:
                            rec_end = nxt
                            f.seek(rec_end)
                elif opcode == mc.MESSAGE:
                    if chunks:
                        hit = self._message(st, body, pos, topics, start, end)
                        if hit is not None:
                            yield hit
                else:
                    try:
                        self._record(st, opcode, body)
                    except (struct.error, ValueError, UnicodeDecodeError) as exc:
                        self._damage(BagFormatError(f"malformed {what} record: {exc}", path, pos))
                pos = rec_end

    @staticmethod
    def _next_chunk(st: _FileState, pos: int) -> int | None:
        """The offset of the first chunk of the summary's index after byte ``pos``."""
        i = bisect.bisect_right(st.chunk_offsets, pos)
        return st.chunk_offsets[i] if i < len(st.chunk_offsets) else None

    def _resume(self, st: _FileState, f: BinaryIO, pos: int, size: int) -> int | None:
        """Where reading goes on after damage at byte ``pos``: the next chunk of the
        summary's chunk index, or (no summary) the next place past ``pos`` that holds a
        whole, intact chunk record (found by a scan for the chunk opcode, each candidate
        checked: a plausible header, the lengths adding up, and its records decompressing
        to the declared size with the declared CRC). None: nothing readable after it."""
        if st.chunk_offsets:
            nxt = self._next_chunk(st, pos)
            return nxt if nxt is not None and nxt < size else None
        block = 1 << 20
        at = pos + 1
        while at < size:
            f.seek(at)
            buf = f.read(block)
            if not buf:
                break
            i = buf.find(b"\x06")
            while i >= 0:
                cand = at + i
                if i + 9 <= len(buf):  # cheap first test from the buffer: the length fits
                    (length,) = struct.unpack_from("<Q", buf, i + 1)
                    plausible = cand + 9 + length <= size and length <= mc.MAX_CHUNK_BYTES + 4096
                else:
                    plausible = True
                if plausible and self._intact_chunk_at(st, f, cand, size):
                    return cand
                i = buf.find(b"\x06", i + 1)
            at += len(buf)
        return None

    def _intact_chunk_at(self, st: _FileState, f: BinaryIO, at: int, size: int) -> bool:
        f.seek(at)
        head = f.read(9 + mc.CHUNK_HEAD.size + 4 + 8 + 8)
        if len(head) < 9 + mc.CHUNK_HEAD.size + 4:
            return False
        opcode, length = mc.RECORD_HEAD.unpack_from(head, 0)
        if opcode != mc.CHUNK or at + 9 + length > size or length > mc.MAX_CHUNK_BYTES + 4096:
            return False
        try:
            ch = mc.parse_chunk_head(memoryview(head)[9:])
        except (struct.error, ValueError, UnicodeDecodeError):
            return False
        if (
            ch.compression not in ("", "zstd", "lz4")
            or ch.crc == 0
            or ch.records_offset + ch.records_length != length
            or ch.start > ch.end
        ):
            return False
        f.seek(at + 9)
        body = f.read(length)
        try:
            self._decompressor.chunk_records(
                str(st.path), at, ch, memoryview(body)[ch.records_offset :], True
            )
        except BagError:
            return False
        return True

    @staticmethod
    def _record(st: _FileState, opcode: int, body: memoryview) -> None:
        if opcode == mc.SCHEMA:
            s = mc.parse_schema(body)
            st.schemas[s.id] = s
        elif opcode == mc.CHANNEL:
            c = mc.parse_channel(body)
            st.channels[c.id] = c
        elif opcode == mc.METADATA:
            name, values = mc.parse_metadata(body)
            st.metadata[name] = values
        elif opcode == mc.HEADER:
            st.profile, st.library = mc.parse_header(body)

    def _message(
        self,
        st: _FileState,
        rec: memoryview,
        place: int,
        topics: set[str] | None,
        start: int | None,
        end: int | None,
    ) -> _Hit | None:
        if len(rec) < mc.MESSAGE_HEAD.size:
            self._damage(BagFormatError("message record too short", str(st.path), place))
            return None
        cid, seq, log_t, pub_t = mc.MESSAGE_HEAD.unpack_from(rec, 0)
        if (start is not None and log_t < start) or (end is not None and log_t >= end):
            return None
        ch = st.channels.get(cid)
        if ch is None:
            self._damage(
                BagFormatError(
                    f"message on channel {cid}, which is not defined", str(st.path), place
                )
            )
            return None
        if topics is not None and ch.topic not in topics:
            return None
        return ch, place, log_t, pub_t, seq, rec[mc.MESSAGE_HEAD.size :]

    def _chunk(
        self,
        st: _FileState,
        body: memoryview,
        place: int,
        topics: set[str] | None,
        start: int | None,
        end: int | None,
    ) -> Iterator[_Hit]:
        path = str(st.path)
        try:
            head = mc.parse_chunk_head(body)
            if head.records_offset + head.records_length != len(body):
                raise ValueError(
                    f"records of {head.records_length} bytes do not fill the chunk record"
                )
        except (struct.error, ValueError, UnicodeDecodeError) as exc:
            self._damage(CorruptChunkError(f"malformed chunk header: {exc}", path, place))
            return
        outside = (start is not None and head.end < start) or (
            end is not None and head.start >= end
        )
        if outside and st.indexed:
            # no message of it is wanted, and the summary already gave the schemas and
            # channels it may define: not even decompressed
            return
        try:
            records = self._decompressor.chunk_records(
                path,
                place,
                head,
                body[head.records_offset :],
                self.validate_crc,
            )
        except (CorruptChunkError, UnsupportedCompressionError) as exc:
            # an unknown compression is damage of this chunk only: the record framing
            # around it is intact, so report mode skips it and reads on
            self._damage(exc)
            return
        mv = memoryview(records)
        n = len(mv)
        p = 0
        unpack_head = mc.RECORD_HEAD.unpack_from
        unpack_msg = mc.MESSAGE_HEAD.unpack_from
        msg_head = mc.MESSAGE_HEAD.size
        channels = st.channels
        while p < n:
            if p + 9 > n:
                self._damage(
                    CorruptChunkError(
                        f"record header at chunk byte {p} overruns the chunk", path, place
                    )
                )
                return
            opcode, length = unpack_head(mv, p)
            if opcode == 0:
                self._damage(
                    CorruptChunkError(
                        f"invalid record opcode 0x00 at chunk byte {p} (zeroed data)", path, place
                    )
                )
                return
            q = p + 9
            e = q + length
            if e > n:
                self._damage(
                    CorruptChunkError(
                        f"record of {length} bytes at chunk byte {p} overruns the chunk",
                        path,
                        place,
                    )
                )
                return
            if opcode == mc.MESSAGE:
                if length < msg_head:
                    self._damage(CorruptChunkError(f"short message at chunk byte {p}", path, place))
                    return
                cid, seq, log_t, pub_t = unpack_msg(mv, q)
                p = e
                if (start is not None and log_t < start) or (end is not None and log_t >= end):
                    continue
                ch = channels.get(cid)
                if ch is None:
                    if (path, cid) not in self._undefined:  # once per channel, not per message
                        self._undefined.add((path, cid))
                        self._damage(
                            CorruptChunkError(
                                f"message on channel {cid}, which is not defined (its "
                                "definition may be in a damaged part): messages of it skipped",
                                path,
                                place,
                            )
                        )
                    continue
                if topics is not None and ch.topic not in topics:
                    continue
                yield ch, place, log_t, pub_t, seq, mv[q + msg_head : e]
                continue
            if opcode in (mc.SCHEMA, mc.CHANNEL):
                try:
                    self._record(st, opcode, mv[q:e])
                except (struct.error, ValueError, UnicodeDecodeError) as exc:
                    self._damage(
                        CorruptChunkError(f"malformed record at chunk byte {p}: {exc}", path, place)
                    )
                    return
            p = e

    def _codec(self, st: _FileState, ch: mc.Channel) -> Codec | None:
        schema = st.schemas.get(ch.schema_id)
        key_bad = (str(st.path), ch.id)
        if key_bad in self._bad_channels:
            return None
        try:
            if schema is None:
                raise UnknownSchemaError(
                    f"topic {ch.topic}: its channel refers to schema {ch.schema_id}, which the "
                    "file does not define",
                    st.path,
                )
            if ch.message_encoding != "cdr":
                raise UnknownSchemaError(
                    f"topic {ch.topic}: message encoding {ch.message_encoding!r} (only cdr)",
                    st.path,
                )
            if schema.encoding != "ros2msg":
                raise UnknownSchemaError(
                    f"topic {ch.topic}: schema {schema.name} has encoding {schema.encoding!r} "
                    "(only ros2msg)",
                    st.path,
                )
            try:
                return _schema_codec(schema.name, bytes(schema.data))
            except (SchemaParseError, UnknownSchemaError, UnicodeDecodeError) as exc:
                reason = exc.reason if isinstance(exc, BagError) else str(exc)
                raise UnknownSchemaError(
                    f"topic {ch.topic}: schema {schema.name} cannot be used: {reason}",
                    st.path,
                ) from exc
        except UnknownSchemaError as exc:
            self._bad_channels.add(key_bad)
            self._damage(exc)
            return None


@lru_cache(maxsize=32)
def _schema_codec(name: str, data: bytes) -> Codec:
    """The codec of a bag schema, shared by the readers of a process (the bags of a saw
    carry the same schemas). Building one is rosbags' parser and code generation: about
    40 ms a type, 0.3 s for the 8 types of a recorded bag (measured; 6 ms with the
    hand-written parser and codec it replaced), so once per process, not per bag."""
    return Codec(parse_definition(name, data.decode("utf-8")))


_READ = frozenset({mc.HEADER, mc.SCHEMA, mc.CHANNEL, mc.MESSAGE, mc.CHUNK, mc.METADATA})


def _topic_set(topics: Collection[str] | str | None) -> set[str] | None:
    if topics is None:
        return None
    if isinstance(topics, str):
        return {topics}
    return set(topics)


# -- functions -----------------------------------------------------------------------------
def read_messages(
    path: str | Path,
    topics: Collection[str] | None = None,
    start_ns: int | None = None,
    end_ns: int | None = None,
    *,
    on_damage: str = "raise",
) -> Iterator[BagMessage]:
    """Decoded messages of a bag, lazily: ``for topic, type_name, t_ns, msg in ...``."""
    yield from BagReader(path, on_damage=on_damage).messages(topics, start_ns, end_ns)


def read_raw_messages(
    path: str | Path,
    topics: Collection[str] | None = None,
    start_ns: int | None = None,
    end_ns: int | None = None,
    *,
    on_damage: str = "raise",
) -> Iterator[RawMessage]:
    """Stored messages (CDR bytes) of a bag, lazily."""
    yield from BagReader(path, on_damage=on_damage).raw_messages(topics, start_ns, end_ns)


def read_metadata(path: str | Path, *, on_damage: str = "raise") -> dict[str, dict[str, str]]:
    """The bag's metadata records ``{name: {key: value}}`` (``rosbag2``, project records)."""
    return BagReader(path, on_damage=on_damage).metadata()


def summary(path: str | Path, *, scan: bool = False) -> BagSummary:
    """Counts per topic, time range, completeness; never raises on damage (it is listed)."""
    return BagReader(path, on_damage="report").summary(scan=scan)
