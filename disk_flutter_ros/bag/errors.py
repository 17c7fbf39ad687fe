"""Errors of the bag layer: one root (``BagError``), specific subclasses.

Every error names the file (or the message type) and, where there is one, the place: the
byte offset in the file, the topic, the field.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import DiskFlutterError


def _where(path: str | Path | None, offset: int | None) -> str:
    if path is None:
        return ""
    return f"{path}" + (f" at byte {offset}" if offset is not None else "") + ": "


class BagError(DiskFlutterError):
    """Root of every error raised on purpose by disk_flutter_ros.bag.

    ``path`` is the bag file concerned (or None), ``offset`` the byte offset in it (or None).
    """

    def __init__(
        self, reason: str, path: str | Path | None = None, offset: int | None = None
    ) -> None:
        self.reason = reason
        self.path = None if path is None else str(path)
        self.offset = offset
        super().__init__(_where(path, offset) + reason)

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.reason, self.path, self.offset))


class BagNotFoundError(BagError, FileNotFoundError):
    """The bag file or directory does not exist (or a directory holds no .mcap file)."""


class BagExistsError(BagError, FileExistsError):
    """The output bag exists already (overwrite=True replaces a bare .mcap file)."""


class BagFormatError(BagError, ValueError):
    """The file is not an MCAP file of the ros2 profile, or a record is malformed."""


class TruncatedBagError(BagFormatError):
    """The file ends inside a record or without its data-end record (a recording that was
    killed, a partial copy). Every complete message before ``offset`` is readable."""


class CorruptChunkError(BagFormatError):
    """A chunk fails its CRC, does not decompress, or holds malformed records.

    ``offset`` is the file offset of the chunk record."""


class UnsupportedCompressionError(BagFormatError):
    """A chunk names a compression that cannot be read: unknown (a damaged name, such as
    ``'zstx'``) or whose Python module is not installed (lz4 / zstandard).

    ``offset`` is the file offset of the chunk record. In report mode it is damage of that
    chunk only: the chunk is skipped and the reading goes on."""


class UnknownSchemaError(BagError, LookupError):
    """A message type has no definition: no .msg file found (writing), or the bag's schema is
    missing or not ``ros2msg`` (reading)."""


class SchemaParseError(BagError, ValueError):
    """A .msg definition text cannot be parsed (the message names the type and the line)."""


class SerializationError(BagError, ValueError):
    """A message cannot be encoded to or decoded from CDR with its schema (names the type and
    the field)."""


class BagWriteError(BagError, OSError):
    """The bag file cannot be written (disk full, file size limit, I/O error).

    ``offset`` is where the file now ends: it is cut back to the end of the last record
    written whole, so everything before it stays readable."""


class BagClosedError(BagError, ValueError):
    """A write on a bag writer that has already been finished."""
