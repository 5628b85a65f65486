"""The attachment rmw_zenoh puts on every sample: sequence number, source time, publisher GID.

33 bytes, as Zenoh's serializer writes the three fields: the sequence number (int64,
little-endian), the source timestamp in nanoseconds (int64, little-endian), then the
16-byte GID as a byte array (its length 16 as a one-byte varint, 0x10, then the bytes).
Early Jazzy builds sent a key/value attachment instead; :func:`decode_attachment`
refuses it (and any other size) with a :class:`ValueError` that says what came.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

GID_SIZE = 16
ATTACHMENT_SIZE = 8 + 8 + 1 + GID_SIZE
_LAYOUT = struct.Struct(f"<qqB{GID_SIZE}s")


class Attachment(NamedTuple):
    """One sample's attachment."""

    sequence: int
    source_time_ns: int
    gid: bytes


def encode_attachment(sequence: int, source_time_ns: int, gid: bytes) -> bytes:
    """The 33 bytes for one sample of the publisher ``gid`` (16 bytes)."""
    if len(gid) != GID_SIZE:
        raise ValueError(f"a GID is {GID_SIZE} bytes, got {len(gid)}")
    return _LAYOUT.pack(sequence, source_time_ns, GID_SIZE, gid)


def decode_attachment(data: bytes) -> Attachment:
    """The attachment in ``data``; ValueError when it is not rmw_zenoh's 33-byte layout."""
    if len(data) != ATTACHMENT_SIZE:
        raise ValueError(f"an rmw_zenoh attachment is {ATTACHMENT_SIZE} bytes, got {len(data)}")
    sequence, stamp, size, gid = _LAYOUT.unpack(data)
    if size != GID_SIZE:
        raise ValueError(f"the attachment's GID length byte is {size}, not {GID_SIZE}")
    return Attachment(sequence, stamp, gid)


__all__ = ["ATTACHMENT_SIZE", "GID_SIZE", "Attachment", "decode_attachment", "encode_attachment"]
