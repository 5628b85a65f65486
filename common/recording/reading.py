"""Reading (:func:`inspect_recording`, :func:`iter_recorded`): through the index of a finished
file, linearly otherwise; damage is reported, never raised."""

from __future__ import annotations

import contextlib
import heapq
import logging
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, NamedTuple

from mcap.records import Channel, Header, Message, Schema

from common.recording.damage import RecordingDamage
from common.recording.errors import RecordingError
from common.recording.file_index import FileIndex, checked_chunk
from common.recording.locking import is_being_written
from common.recording.mcap_format import MCAP_MAGIC
from common.recording.records import DamagedRecordError, TornRecordError, file_size, read_record
from common.recording.scan import Scan
from common.recording.summary import (
    ChannelSummary,
    RecordingSummary,
    channel_summary,
    extend_times,
    summary_from_channels,
)

log = logging.getLogger("antnav.recording")


class RecordedMessage(NamedTuple):
    """One recorded message, as :func:`iter_recorded` yields it."""

    key: str
    schema_name: str
    payload: bytes
    log_time_ns: int
    publish_time_ns: int


def inspect_recording(path: str | os.PathLike[str]) -> RecordingSummary:
    """Summarise an MCAP file: channels, schemas, counts, time span, completeness, damage.

    A finished file is summarised from its summary section and message
    indexes, each chunk checked (it decompresses, its CRC matches); a file
    without a summary is read linearly.  Damage is reported in the result's
    ``damage``, never raised.
    """
    path = Path(path)
    with _open_mcap(path) as fh:
        damage = RecordingDamage()
        header = _read_header(fh, path, damage)
        index = FileIndex.read(fh)
        if index is not None and index.chunk_indexes:
            result = _summarise_indexed(fh, path, index, damage)
        else:
            result = _summarise_scan(fh, path, damage, index)
        result.library, result.profile = header.library, header.profile
        result.damage = damage
        result.truncated = damage.truncated
        result.being_written = is_being_written(path)
        return result


def iter_recorded(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    *,
    damage: RecordingDamage | None = None,
) -> Iterator[RecordedMessage]:
    """Yield the recorded messages (optionally only on ``topics``).

    Log-time order when the file has its index; file order (receive order)
    for a file whose writer did not finish, up to its last complete record.
    What had to be skipped is added to ``damage`` when given; otherwise it is
    logged as one warning at the end.
    """
    path = Path(path)
    wanted = None if topics is None else set(topics)
    found = RecordingDamage() if damage is None else damage
    count = 0
    with _open_mcap(path) as fh:
        _read_header(fh, path, found)
        index = FileIndex.read(fh)
        if index is not None and index.chunk_indexes:
            messages = _indexed_messages(fh, index, wanted, found)
        else:
            scan = Scan(fh, found, index)
            messages = (
                (schema, channel, message)
                for schema, channel, message in scan.messages()
                if wanted is None or channel.topic in wanted
            )
        for schema, channel, message in messages:
            count += 1
            yield RecordedMessage(
                channel.topic,
                schema.name if schema is not None else "",
                message.data,
                message.log_time,
                message.publish_time,
            )
    if damage is None:
        line = found.describe(path, count)
        if line is not None:
            log.warning("%s", line)


def _open_mcap(path: Path) -> IO[bytes]:
    try:
        return open(path, "rb")
    except OSError as err:
        raise RecordingError(f"cannot read {path}: {err.strerror}") from err


def _read_header(fh: IO[bytes], path: Path, damage: RecordingDamage) -> Header:
    """Check the magic bytes; the header record (an empty one if it is torn or damaged)."""
    magic = fh.read(len(MCAP_MAGIC))
    if magic != MCAP_MAGIC:
        if not magic:
            raise RecordingError(f"{path} is empty, not an MCAP file")
        raise RecordingError(f"{path} is not an MCAP file (bad magic bytes)")
    with contextlib.suppress(TornRecordError, DamagedRecordError):
        _, record = read_record(fh, file_size(fh))
        if isinstance(record, Header):
            return record
        damage.add(
            f"no header record at byte {len(MCAP_MAGIC)}", skipped_bytes=0, messages=0, chunk=False
        )
    return Header(profile="", library="")


def _summarise_indexed(
    fh: IO[bytes], path: Path, index: FileIndex, damage: RecordingDamage
) -> RecordingSummary:
    """A finished, chunked file: every chunk checked and its messages counted (the
    counts and times are those of the readable messages, whatever the indexes say)."""
    end = file_size(fh)
    channels = {
        channel_id: channel_summary(channel, index.schemas.get(channel.schema_id))
        for channel_id, channel in index.channels.items()
    }
    readable_chunks = 0
    for chunk_index in sorted(index.chunk_indexes, key=lambda c: c.chunk_start_offset):
        records = checked_chunk(fh, chunk_index, end, damage)
        if records is None:
            continue
        readable_chunks += 1
        for record in records:
            if isinstance(record, Message):
                summary = channels.get(record.channel_id)
                if summary is None:
                    damage.add(
                        f"message on channel {record.channel_id}, which no record defines",
                        skipped_bytes=0,
                        messages=1,
                        chunk=False,
                    )
                    continue
                summary.message_count += 1
                extend_times(summary, record.log_time, record.log_time)
    result = summary_from_channels(path, channels, has_footer=True, has_summary=True)
    result.metadata = index.metadata(fh)
    result.chunk_count = readable_chunks
    return result


def _summarise_scan(
    fh: IO[bytes], path: Path, damage: RecordingDamage, index: FileIndex | None
) -> RecordingSummary:
    """A file without chunk indexes (unfinished, or unchunked): counted by a linear scan."""
    scan = Scan(fh, damage, index)
    channels: dict[int, ChannelSummary] = {}
    for schema, channel, message in scan.messages():
        summary = channels.get(channel.id)
        if summary is None:
            summary = channels[channel.id] = channel_summary(channel, schema)
        summary.message_count += 1
        extend_times(summary, message.log_time, message.log_time)
    for channel_id, channel in scan.channels.items():
        if channel_id not in channels:
            channels[channel_id] = channel_summary(channel, scan.schemas.get(channel.schema_id))
    finished = index is not None
    result = summary_from_channels(
        path, channels, has_footer=finished or scan.footer is not None, has_summary=finished
    )
    if not finished:
        result.recovered_messages = result.message_count
    result.chunk_count = scan.chunk_count
    result.metadata = scan.metadata if index is None else index.metadata(fh)
    return result


def _indexed_messages(
    fh: IO[bytes], index: FileIndex, wanted: set[str] | None, damage: RecordingDamage
) -> Iterator[tuple[Schema | None, Channel, Message]]:
    """A finished file's messages in log-time order, merged across chunks (as ``mcap``'s
    reader does), skipping damaged chunks; equal times keep their file order."""
    end = file_size(fh)
    wanted_ids = None
    if wanted is not None:
        wanted_ids = {cid for cid, channel in index.channels.items() if channel.topic in wanted}
    chunks = sorted(index.chunk_indexes, key=lambda c: (c.message_start_time, c.chunk_start_offset))
    heap: list[tuple[int, int, int, Message]] = []
    next_chunk = 0
    while next_chunk < len(chunks) or heap:
        while next_chunk < len(chunks) and (
            not heap or chunks[next_chunk].message_start_time <= heap[0][0]
        ):
            chunk_index = chunks[next_chunk]
            next_chunk += 1
            offsets = chunk_index.message_index_offsets
            if wanted_ids is not None and offsets and not wanted_ids & offsets.keys():
                continue
            records = checked_chunk(fh, chunk_index, end, damage)
            for position, record in enumerate(records or ()):
                if not isinstance(record, Message):
                    continue
                if wanted_ids is not None and record.channel_id not in wanted_ids:
                    continue
                if record.channel_id not in index.channels:
                    damage.add(
                        f"message on channel {record.channel_id}, which no record defines",
                        skipped_bytes=0,
                        messages=1,
                        chunk=False,
                    )
                    continue
                heapq.heappush(
                    heap, (record.log_time, chunk_index.chunk_start_offset, position, record)
                )
        if heap:
            message = heapq.heappop(heap)[3]
            channel = index.channels[message.channel_id]
            yield index.schemas.get(channel.schema_id), channel, message
