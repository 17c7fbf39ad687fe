"""Test helpers for CDR bytes: where the padding is, and decoded messages as plain data."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from disk_flutter_ros.bag.cdr import Codec


def padding_mask(codec: Codec, msg: Any) -> bytes:
    """One byte per encoded byte: 0 where the encoding of ``msg`` is alignment padding, 1
    elsewhere (other serializers leave padding uninitialized). rosbags' serializer writes
    every data byte and skips the padding: the padding is where a buffer filled with 0x00
    and one filled with 0xFF still differ after serializing into both."""
    obj = codec.to_message(msg)
    store = codec.typestore
    md = store.get_msgdef(codec.type_name)
    size = md.getsize_cdr(0, obj, store)
    bufs = []
    for fill in (0x00, 0xFF):
        buf = bytearray([fill]) * size
        assert md.serialize_cdr_le(memoryview(buf), 0, obj, store) == size
        bufs.append(buf)
    assert bytes(bufs[0]) == codec.encode(msg)[4:]
    return b"\x01" * 4 + bytes(int(a == b) for a, b in zip(*bufs, strict=True))


def plain(v: Any) -> Any:
    """A decoded (rosbags) message as plain data: nested dicts, numpy arrays as lists.

    The message's fields are the dataclass fields without a default: rosbags' classes also
    have the constants and ``__msgtype__`` as fields with defaults, and the placeholder
    field of an empty type (default 0)."""
    if dataclasses.is_dataclass(v):
        return {
            f.name: plain(getattr(v, f.name))
            for f in dataclasses.fields(v)
            if f.default is dataclasses.MISSING
        }
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, list):
        return [plain(x) for x in v]
    return v
