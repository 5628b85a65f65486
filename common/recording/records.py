"""MCAP records read one at a time, never from a short read: a torn tail and bytes that are
no record are told apart, chunks are checked (size, decompression, CRC), and a scan can
find the next readable chunk."""

from __future__ import annotations

import contextlib
import io
import os
import struct
import zlib
from typing import IO, Any

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)

_RECORD_PREFIX = 9  # opcode (1 byte) + record length (8 bytes)
FOOTER_RECORD = _RECORD_PREFIX + 8 + 8 + 4
"""Bytes of a footer record: the fixed size just before a finished file's closing magic."""
_CHUNK_COMPRESSION_AT = _RECORD_PREFIX + 8 + 8 + 8 + 4
"""Offset of a chunk record's compression string length, from the record's start."""
_CHUNK_SIGNATURES = (b"\x04\x00\x00\x00zstd", b"\x03\x00\x00\x00lz4")
"""What follows the fixed fields of a zstd or lz4 chunk: how a scan finds the next chunk."""
SCAN_BLOCK = 1 << 20
"""Bytes a scan reads at a time."""
_MAX_RECORD_BYTES = 1 << 32
"""A record claiming more is no record: garbage, not the torn tail of a killed writer."""
_MAX_CHUNK_BYTES = 1 << 30
"""A chunk claiming more than this is damaged (a repeated JSON array compresses more than
a thousandfold, so the compressed size bounds nothing)."""
_MAX_OPCODE = Opcode.DATA_END
_PRIVATE_OPCODES = 0x80


class TornRecordError(Exception):
    """A record that runs past the end of the data: the tail of an unfinished write."""


class DamagedRecordError(Exception):
    """Bytes that are no valid MCAP record."""


def file_size(fh: IO[bytes]) -> int:
    """The size of the open file now (a writer may still be appending)."""
    return os.fstat(fh.fileno()).st_size


_PARSERS: dict[int, Any] = {
    Opcode.HEADER: Header.read,
    Opcode.FOOTER: Footer.read,
    Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK: Chunk.read,
    Opcode.MESSAGE_INDEX: MessageIndex.read,
    Opcode.CHUNK_INDEX: ChunkIndex.read,
    Opcode.STATISTICS: Statistics.read,
    Opcode.DATA_END: DataEnd.read,
    Opcode.METADATA: Metadata.read,
    Opcode.METADATA_INDEX: MetadataIndex.read,
}


def read_record(fh: IO[bytes], end: int) -> tuple[int, Any]:
    """Read one whole record at the current position: ``(opcode, record or None)``.

    Raises :class:`TornRecordError` when the record runs past ``end`` (the tail of an
    unfinished write) and :class:`DamagedRecordError` when its opcode is not MCAP's or its
    fields do not fit its length.  Unlike ``mcap``'s stream reader this never
    returns a record built from a short read.
    """
    start = fh.tell()
    prefix = fh.read(_RECORD_PREFIX)
    if len(prefix) < _RECORD_PREFIX:
        raise TornRecordError()
    opcode = prefix[0]
    if opcode == 0 or _MAX_OPCODE < opcode < _PRIVATE_OPCODES:
        raise DamagedRecordError(f"no MCAP record at byte {start} (opcode 0x{opcode:02x})")
    length = int.from_bytes(prefix[1:], "little")
    if length > _MAX_RECORD_BYTES:  # no writer's torn tail: garbage (or an overwritten region)
        raise DamagedRecordError(f"no MCAP record at byte {start} (a length of {length} bytes)")
    if start + _RECORD_PREFIX + length > end:
        raise TornRecordError()
    body = fh.read(length)
    if len(body) < length:
        raise TornRecordError()
    if opcode == Opcode.MESSAGE:
        parser: Any = lambda stream: Message.read(stream, length)  # noqa: E731
    else:
        parser = _PARSERS.get(opcode)
    if parser is None:
        return opcode, None
    try:
        return opcode, parser(ReadDataStream(io.BytesIO(body)))
    except (McapError, struct.error, UnicodeDecodeError, ValueError) as err:
        name = Opcode(opcode).name.lower() if opcode <= _MAX_OPCODE else "private"
        raise DamagedRecordError(f"{name} record at byte {start} does not parse ({err})") from err


def chunk_records(chunk: Chunk) -> list[Any]:
    """The records inside one chunk; raises ``ValueError`` naming what is wrong."""
    if chunk.uncompressed_size > _MAX_CHUNK_BYTES:
        raise ValueError(f"claims an implausible size ({chunk.uncompressed_size} bytes)")
    try:
        if chunk.compression == "zstd":
            content_size = zstandard.frame_content_size(chunk.data)
            if content_size not in (-1, chunk.uncompressed_size):
                raise ValueError("holds a zstd frame of another size than its header says")
            data = zstandard.ZstdDecompressor().decompress(
                chunk.data, max_output_size=chunk.uncompressed_size
            )
        elif chunk.compression == "lz4":
            import lz4.frame  # the writer's optional codec; only needed for lz4 files

            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise ValueError(f"has an unsupported compression {chunk.compression!r}")
    except zstandard.ZstdError as err:
        raise ValueError(f"does not decompress (ZstdError: {err})") from err
    except (RuntimeError, MemoryError) as err:  # lz4.frame's errors; a size beyond memory
        raise ValueError(f"does not decompress ({type(err).__name__}: {err})") from err
    if len(data) != chunk.uncompressed_size:
        raise ValueError("does not decompress to the size its header says")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("fails its CRC check")
    stream = io.BytesIO(data)
    records = []
    while stream.tell() < len(data):
        try:
            _, record = read_record(stream, len(data))
        except (TornRecordError, DamagedRecordError) as err:
            raise ValueError("ends inside a record") from err
        if record is not None:
            records.append(record)
    return records


def chunk_at(fh: IO[bytes], offset: int, end: int) -> tuple[int, list[Any]]:
    """``(record length, inner records)`` of the chunk at ``offset``; ``ValueError`` if none."""
    fh.seek(offset)
    try:
        _, chunk = read_record(fh, end)
    except TornRecordError as err:
        raise ValueError("runs past the end of the file") from err
    except DamagedRecordError as err:
        raise ValueError(f"is no chunk record ({err})") from err
    if not isinstance(chunk, Chunk):
        raise ValueError("is no chunk record")
    return fh.tell() - offset, chunk_records(chunk)


def next_chunk(fh: IO[bytes], start: int, end: int) -> int | None:
    """The offset of the first readable chunk record at or after ``start``, if any."""
    overlap = _CHUNK_COMPRESSION_AT + 8
    position = start
    while position < end:
        fh.seek(position)
        data = fh.read(min(SCAN_BLOCK, end - position))
        candidates: set[int] = set()
        for signature in _CHUNK_SIGNATURES:
            found = data.find(signature, _CHUNK_COMPRESSION_AT)
            while found != -1:
                candidates.add(found - _CHUNK_COMPRESSION_AT)
                found = data.find(signature, found + 1)
        for candidate in sorted(candidates):
            if data[candidate] != Opcode.CHUNK:
                continue
            with contextlib.suppress(ValueError):
                chunk_at(fh, position + candidate, end)
                return position + candidate
        if position + len(data) >= end:
            return None
        position += len(data) - overlap
    return None


def message_index_counts(fh: IO[bytes], end: int) -> int | None:
    """Entries of the message index records at the current position (they follow a
    chunk), leaving the position after them; None if there are none."""
    total: int | None = None
    while fh.tell() < end:
        start = fh.tell()
        try:
            _, record = read_record(fh, end)
        except (TornRecordError, DamagedRecordError):
            fh.seek(start)
            break
        if not isinstance(record, MessageIndex):
            fh.seek(start)
            break
        total = (total or 0) + len(record.records)
    return total
