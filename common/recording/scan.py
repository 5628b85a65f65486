"""A file read front to back (one whose writer did not finish, or that has no index)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import IO

from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema

from common.recording.damage import RecordingDamage
from common.recording.file_index import FileIndex
from common.recording.mcap_format import MCAP_MAGIC
from common.recording.records import (
    SCAN_BLOCK,
    DamagedRecordError,
    TornRecordError,
    chunk_records,
    file_size,
    message_index_counts,
    next_chunk,
    read_record,
)


class Scan:
    """Read an MCAP file front to back: skip damaged chunks and bytes that are no record
    (up to the next readable chunk), stop at a torn tail or the footer."""

    def __init__(self, fh: IO[bytes], damage: RecordingDamage, index: FileIndex | None) -> None:
        self._fh = fh
        self._damage = damage
        self.schemas: dict[int, Schema] = dict(index.schemas) if index else {}
        self.channels: dict[int, Channel] = dict(index.channels) if index else {}
        self.footer: Footer | None = None
        self.chunk_count = 0
        self.metadata: dict[str, dict[str, str]] = {}

    def messages(self) -> Iterator[tuple[Schema | None, Channel, Message]]:
        fh, damage = self._fh, self._damage
        end = file_size(fh)
        fh.seek(len(MCAP_MAGIC))
        while fh.tell() < end:  # reaching the end here: a clean cut, but no footer
            start = fh.tell()
            try:
                _, value = read_record(fh, end)
            except (TornRecordError, DamagedRecordError) as problem:
                resume = next_chunk(fh, start + 1, end)
                if resume is None:
                    if isinstance(problem, TornRecordError) or _all_zero(fh, start, end):
                        damage.torn_tail(start, end - start)
                    else:
                        damage.add(
                            str(problem), skipped_bytes=end - start, messages=None, chunk=False
                        )
                    return
                reason = str(problem) or f"a record at byte {start} runs past the end of the file"
                damage.add(
                    f"{reason}; the next chunk is at byte {resume}",
                    skipped_bytes=resume - start,
                    messages=None,
                    chunk=False,
                )
                fh.seek(resume)
                continue
            if isinstance(value, Footer):
                self.footer = value
                return
            if isinstance(value, Metadata):
                self.metadata[value.name] = dict(value.metadata)
            inner = [value]
            if isinstance(value, Chunk):
                after = fh.tell()
                try:
                    inner = chunk_records(value)
                except ValueError as err:
                    damage.add(
                        f"chunk at byte {start} {err}",
                        skipped_bytes=after - start,
                        messages=message_index_counts(fh, end),
                        chunk=True,
                    )
                    continue
                self.chunk_count += 1
            for item in inner:
                if isinstance(item, Schema):
                    self.schemas[item.id] = item
                elif isinstance(item, Channel):
                    self.channels[item.id] = item
                elif isinstance(item, Message):
                    channel = self.channels.get(item.channel_id)
                    if channel is None:  # its channel record was in a skipped region
                        damage.add(
                            f"message on channel {item.channel_id}, which no readable record "
                            "defines",
                            skipped_bytes=0,
                            messages=1,
                            chunk=False,
                        )
                        continue
                    yield self.schemas.get(channel.schema_id), channel, item


def _all_zero(fh: IO[bytes], start: int, end: int) -> bool:
    """Whether ``[start, end)`` holds only zero bytes (space a crash left unwritten)."""
    fh.seek(start)
    remaining = end - start
    while remaining > 0:
        block = fh.read(min(SCAN_BLOCK, remaining))
        if not block:
            return True
        if block.count(0) != len(block):
            return False
        remaining -= len(block)
    return True
