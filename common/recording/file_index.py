"""The summary section of a finished file, and its chunks checked through their indexes."""

from __future__ import annotations

import contextlib
from typing import IO, Any

from mcap.records import (
    Channel,
    ChunkIndex,
    Footer,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)

from common.recording.damage import RecordingDamage
from common.recording.mcap_format import MCAP_MAGIC
from common.recording.records import (
    FOOTER_RECORD,
    DamagedRecordError,
    TornRecordError,
    chunk_at,
    file_size,
    read_record,
)


class FileIndex:
    """The summary section of a finished file (schemas, channels, statistics, indexes)."""

    def __init__(self) -> None:
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.statistics: Statistics | None = None
        self.chunk_indexes: list[ChunkIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []

    @classmethod
    def read(cls, fh: IO[bytes]) -> FileIndex | None:
        """The summary of a finished file, or None when it has no usable one."""
        size = file_size(fh)
        if size < 2 * len(MCAP_MAGIC) + FOOTER_RECORD:
            return None
        fh.seek(size - len(MCAP_MAGIC))
        if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            return None
        fh.seek(size - len(MCAP_MAGIC) - FOOTER_RECORD)
        try:
            _, footer = read_record(fh, size)
        except (TornRecordError, DamagedRecordError):
            return None
        if not isinstance(footer, Footer) or footer.summary_start == 0:
            return None
        end = footer.summary_offset_start or (size - len(MCAP_MAGIC) - FOOTER_RECORD)
        if not len(MCAP_MAGIC) < footer.summary_start <= end <= size:
            return None
        fh.seek(footer.summary_start)
        index = cls()
        while fh.tell() < end:
            try:
                _, value = read_record(fh, end)
            except (TornRecordError, DamagedRecordError):
                return None
            if isinstance(value, Schema):
                index.schemas[value.id] = value
            elif isinstance(value, Channel):
                index.channels[value.id] = value
            elif isinstance(value, Statistics):
                index.statistics = value
            elif isinstance(value, ChunkIndex):
                index.chunk_indexes.append(value)
            elif isinstance(value, MetadataIndex):
                index.metadata_indexes.append(value)
        if index.statistics is None or not index.channels:
            return None
        size_ok = all(
            len(MCAP_MAGIC) <= c.chunk_start_offset < footer.summary_start
            for c in index.chunk_indexes
        )
        return index if size_ok else None

    def metadata(self, fh: IO[bytes]) -> dict[str, dict[str, str]]:
        size = file_size(fh)
        found: dict[str, dict[str, str]] = {}
        for entry in self.metadata_indexes:
            fh.seek(entry.offset)
            with contextlib.suppress(TornRecordError, DamagedRecordError):
                _, record = read_record(fh, size)
                if isinstance(record, Metadata):
                    found[record.name] = dict(record.metadata)
        return found


def _message_index_times(
    fh: IO[bytes], chunk_index: ChunkIndex, end: int
) -> dict[int, list[int]] | None:
    """Log times per channel from one chunk's message indexes; None if unreadable."""
    if not chunk_index.message_index_offsets:
        return None
    times: dict[int, list[int]] = {}
    for channel_id, offset in chunk_index.message_index_offsets.items():
        fh.seek(offset)
        try:
            _, record = read_record(fh, end)
        except (TornRecordError, DamagedRecordError):
            return None
        if not isinstance(record, MessageIndex):
            return None
        times[channel_id] = [log_time for log_time, _ in record.records]
    return times


def checked_chunk(
    fh: IO[bytes], chunk_index: ChunkIndex, end: int, damage: RecordingDamage
) -> list[Any] | None:
    """The records of an indexed chunk, or None (counted in ``damage``) if it is damaged."""
    offset = chunk_index.chunk_start_offset
    try:
        length, records = chunk_at(fh, offset, end)
        if length != chunk_index.chunk_length:
            raise ValueError("does not have the length its index says")
    except ValueError as err:
        times = _message_index_times(fh, chunk_index, end)
        lost = None if times is None else sum(len(t) for t in times.values())
        damage.add(
            f"chunk at byte {offset} {err}",
            skipped_bytes=chunk_index.chunk_length,
            messages=lost,
            chunk=True,
        )
        return None
    return records
