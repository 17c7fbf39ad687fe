"""Low-level MCAP reading: records with their byte offsets, for a reader that must survive
truncated files and corrupt chunks (the ``mcap`` package's readers give no offsets and stop
at the first problem). Format: https://mcap.dev/spec.

Every record is ``opcode:uint8 length:uint64 body``; integers little endian; a string is a
uint32 byte count + UTF-8; a map is a uint32 byte count + entries.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from typing import Any

from .errors import BagFormatError, CorruptChunkError, UnsupportedCompressionError

MAGIC = b"\x89MCAP0\r\n"

HEADER = 0x01
FOOTER = 0x02
SCHEMA = 0x03
CHANNEL = 0x04
MESSAGE = 0x05
CHUNK = 0x06
MESSAGE_INDEX = 0x07
CHUNK_INDEX = 0x08
ATTACHMENT = 0x09
ATTACHMENT_INDEX = 0x0A
STATISTICS = 0x0B
METADATA = 0x0C
METADATA_INDEX = 0x0D
SUMMARY_OFFSET = 0x0E
DATA_END = 0x0F

NAMES = {
    HEADER: "header",
    FOOTER: "footer",
    SCHEMA: "schema",
    CHANNEL: "channel",
    MESSAGE: "message",
    CHUNK: "chunk",
    MESSAGE_INDEX: "message index",
    CHUNK_INDEX: "chunk index",
    ATTACHMENT: "attachment",
    ATTACHMENT_INDEX: "attachment index",
    STATISTICS: "statistics",
    METADATA: "metadata",
    METADATA_INDEX: "metadata index",
    SUMMARY_OFFSET: "summary offset",
    DATA_END: "data end",
}

RECORD_HEAD = struct.Struct("<BQ")  # opcode, length
MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
FOOTER_BODY = struct.Struct("<QQI")  # summary start, summary offset start, summary crc
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")

try:
    import zstandard as _zstd
except ImportError:  # pragma: no cover - installed with mcap
    _zstd = None  # type: ignore[assignment]
try:
    import lz4.frame as _lz4
except ImportError:  # pragma: no cover - installed with mcap
    _lz4 = None


@dataclass(frozen=True)
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Statistics:
    message_count: int
    schema_count: int
    channel_count: int
    attachment_count: int
    metadata_count: int
    chunk_count: int
    message_start_time: int
    message_end_time: int
    channel_message_counts: dict[int, int]


def read_str(b: memoryview | bytes, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(b, pos)
    pos += 4
    if pos + n > len(b):
        raise ValueError(f"string of {n} bytes overruns the record")
    return str(b[pos : pos + n], "utf-8"), pos + n


def read_bytes32(b: memoryview | bytes, pos: int) -> tuple[bytes, int]:
    (n,) = _U32.unpack_from(b, pos)
    pos += 4
    if pos + n > len(b):
        raise ValueError(f"byte array of {n} bytes overruns the record")
    return bytes(b[pos : pos + n]), pos + n


def read_str_map(b: memoryview | bytes, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(b, pos)
    pos += 4
    end = pos + n
    if end > len(b):
        raise ValueError(f"map of {n} bytes overruns the record")
    out: dict[str, str] = {}
    while pos < end:
        k, pos = read_str(b, pos)
        v, pos = read_str(b, pos)
        out[k] = v
    if pos != end:
        raise ValueError("map entries overrun the map")
    return out, pos


def parse_schema(b: memoryview | bytes) -> Schema:
    (sid,) = _U16.unpack_from(b, 0)
    name, pos = read_str(b, 2)
    encoding, pos = read_str(b, pos)
    data, pos = read_bytes32(b, pos)
    return Schema(sid, name, encoding, data)


def parse_channel(b: memoryview | bytes) -> Channel:
    cid, schema_id = struct.unpack_from("<HH", b, 0)
    topic, pos = read_str(b, 4)
    enc, pos = read_str(b, pos)
    meta, pos = read_str_map(b, pos)
    return Channel(cid, schema_id, topic, enc, meta)


def parse_metadata(b: memoryview | bytes) -> tuple[str, dict[str, str]]:
    name, pos = read_str(b, 0)
    meta, _ = read_str_map(b, pos)
    return name, meta


def parse_header(b: memoryview | bytes) -> tuple[str, str]:
    profile, pos = read_str(b, 0)
    library, _ = read_str(b, pos)
    return profile, library


def parse_statistics(b: memoryview | bytes) -> Statistics:
    mc, sc, cc, ac, mdc, chc, t0, t1 = struct.unpack_from("<QHIIIIQQ", b, 0)
    pos = struct.calcsize("<QHIIIIQQ")
    (n,) = _U32.unpack_from(b, pos)
    pos += 4
    counts: dict[int, int] = {}
    for _ in range(n // 10):
        cid, count = struct.unpack_from("<HQ", b, pos)
        counts[cid] = count
        pos += 10
    return Statistics(mc, sc, cc, ac, mdc, chc, t0, t1, counts)


@dataclass(frozen=True)
class ChunkHead:
    start: int
    end: int
    uncompressed_size: int
    crc: int
    compression: str
    records_offset: int  # offset of the compressed records inside the chunk body
    records_length: int


def parse_chunk_head(b: memoryview | bytes) -> ChunkHead:
    start, end, usize, crc = CHUNK_HEAD.unpack_from(b, 0)
    compression, pos = read_str(b, CHUNK_HEAD.size)
    (n,) = _U64.unpack_from(b, pos)
    pos += 8
    return ChunkHead(start, end, usize, crc, compression, pos, n)


#: Largest chunk (uncompressed records, and the chunk record itself) the reader takes:
#: writers close a chunk at 1-4 MiB (rosbag2, mcap, ours: 1 MiB), and a chunk holding one
#: big message is as large as it. A bigger declared size is refused as damage before any
#: byte is decompressed, so a decompression bomb costs at most this much memory.
MAX_CHUNK_BYTES = 256 * 1024 * 1024
#: Output is produced in pieces of at most this size (a lying header cannot make one
#: allocation larger than the declared size plus this).
_PIECE = 8 * 1024 * 1024


class Decompressor:
    """Chunk decompression (zstd, lz4, none) with the CRC check, bounded: never more than
    the chunk's declared uncompressed size (itself at most ``MAX_CHUNK_BYTES``) plus one
    byte is produced, whatever the compressed data would expand to."""

    def __init__(self) -> None:
        self._zstd: Any = _zstd.ZstdDecompressor() if _zstd is not None else None

    def chunk_records(
        self, path: str, offset: int, head: ChunkHead, data: bytes | memoryview, validate_crc: bool
    ) -> bytes:
        """The uncompressed records of a chunk; raises CorruptChunkError (the data do not
        decompress or fail the CRC) or UnsupportedCompressionError (an unknown compression
        name, or its module missing), naming the file and the chunk's offset."""
        comp = head.compression
        usize = head.uncompressed_size
        if usize > MAX_CHUNK_BYTES:
            raise CorruptChunkError(
                f"chunk declares {usize} bytes uncompressed, more than this reader takes "
                f"({MAX_CHUNK_BYTES} bytes): not decompressed",
                path,
                offset,
            )
        try:
            if comp == "":
                out = bytes(data)
            elif comp == "zstd":
                if self._zstd is None:
                    raise UnsupportedCompressionError(
                        "chunk is zstd-compressed: install zstandard", path, offset
                    )
                out = self._zstd_bounded(data, usize)
            elif comp == "lz4":
                if _lz4 is None:
                    raise UnsupportedCompressionError(
                        "chunk is lz4-compressed: install lz4", path, offset
                    )
                out = _lz4_bounded(data, usize)
            else:
                raise UnsupportedCompressionError(
                    f"unknown chunk compression {comp!r} (expected zstd, lz4 or none)",
                    path,
                    offset,
                )
        except UnsupportedCompressionError:
            raise
        except Exception as exc:  # zstd.ZstdError, RuntimeError (lz4): corrupt data
            raise CorruptChunkError(
                f"chunk ({comp}) does not decompress: {exc}", path, offset
            ) from exc
        if len(out) != usize:
            got = f"more than {usize}" if len(out) > usize else str(len(out))
            raise CorruptChunkError(
                f"chunk decompresses to {got} bytes, its header says {usize}", path, offset
            )
        if validate_crc and head.crc != 0:
            crc = zlib.crc32(out)
            if crc != head.crc:
                raise CorruptChunkError(
                    f"chunk CRC mismatch (stored {head.crc:#010x}, computed {crc:#010x})",
                    path,
                    offset,
                )
        return out

    def _zstd_bounded(self, data: bytes | memoryview, usize: int) -> bytes:
        """At most ``usize + 1`` bytes of a zstd stream (streaming: the frame's own content
        size, which may lie, is never used to allocate)."""
        pieces: list[bytes] = []
        total = 0
        with self._zstd.stream_reader(data, read_across_frames=True) as r:
            while total <= usize:
                piece = r.read(min(usize + 1 - total, _PIECE))
                if not piece:
                    break
                pieces.append(piece)
                total += len(piece)
        return pieces[0] if len(pieces) == 1 else b"".join(pieces)


def _lz4_bounded(data: bytes | memoryview, usize: int) -> bytes:
    """At most ``usize + 1`` bytes of an lz4 frame (the frame's content size is not used)."""
    assert _lz4 is not None
    d = _lz4.LZ4FrameDecompressor()
    out = d.decompress(bytes(data), max_length=usize + 1)
    if len(out) <= usize and not d.eof:
        raise ValueError("the lz4 frame ends early")
    return out


def format_error(path: str, offset: int, what: str, exc: Exception) -> BagFormatError:
    return BagFormatError(f"malformed {what} record: {exc}", path, offset)
