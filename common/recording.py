"""MCAP recording: write what crossed the bus, byte for byte, and read it back.

Writing (:class:`McapRecorder`)
    One MCAP channel per bus key, message encoding ``json``, schema encoding
    ``jsonschema`` (the schema data is the JSON Schema's UTF-8 bytes), so
    Foxglove opens the file as it is.  Payloads are stored exactly as they
    arrived: the recorder never re-encodes a message.

One writer per file
    The recorder opens its file without truncating it, takes an exclusive
    advisory lock on it (``flock(LOCK_EX | LOCK_NB)``) for as long as it is open,
    and only then empties it.  A second writer of the same file (another
    recorder, a second ``antnav up``) gets :class:`RecordingBusyError` and never
    touches the bytes of the first.  ``create_new=True`` also refuses a file that
    already exists (``O_EXCL``).

Bounded loss on a crash
    The file is chunked (zstd, ``chunk_size`` bytes at most) and a background
    thread calls :meth:`McapRecorder.flush` on a fixed 0.25 s grid
    (``flush_interval_s``): it closes the chunk in progress
    (``mcap.writer.Writer.flush``), hands the bytes to the operating system and
    ``fsync``-s them.  Everything received before a flush started is in the
    file as complete records once it ends, so a writer killed with SIGKILL
    loses at most what arrived since the last completed flush began: one
    interval plus one flush's duration, inside the 0.5 s bound
    (:data:`LOSS_BOUND_S`) with room to spare.  Such a file has no footer and no
    summary; the readers below read it linearly and stop at the torn tail.
    :meth:`McapRecorder.close` (what the recorder service calls on SIGINT or
    SIGTERM) writes the summary, the chunk and message indexes and the footer.

Disk full and other write errors
    The first ``OSError`` while writing (``ENOSPC``, ``EIO``, ...) ends the
    recording: :class:`RecordingWriteError` names the file and the error and
    says how many messages reached the disk whole (those of the last completed
    flush) and up to which time.  Nothing more is written, the file is closed
    as it is, and the readers recover exactly those messages.

Reading (:func:`inspect_recording`, :func:`iter_recorded`)
    A finished file is read through its summary and indexes (messages in
    log-time order); a file without a summary is scanned in file order, which
    for this recorder is receive order.  Damage never raises: every chunk is
    checked (it decompresses, its CRC matches), a damaged chunk is skipped and
    counted (how many messages it held comes from its message index when that
    is readable), bytes that are no MCAP record are skipped up to the next
    readable chunk, and a torn tail (a writer that did not finish) ends the
    scan.  :class:`RecordingDamage` says what was skipped, in one line
    (:meth:`RecordingDamage.describe`).  Only a file that is missing or not
    MCAP at all raises :class:`RecordingError`, with a one-line reason.  (In a
    file two writers overwrote in turns — what the lock now prevents — the
    scan keeps every whole chunk of both, but a message is attributed by its
    channel id, which each writer numbers from 1.)
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import heapq
import io
import json
import logging
import os
import struct
import threading
import time
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, NamedTuple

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
from mcap.writer import CompressionType, Writer

MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The eight bytes every MCAP file starts (and, when finished, ends) with."""

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"

LOSS_BOUND_S = 0.5
"""Most a killed recorder may lose: messages received in its last half second."""

DEFAULT_FLUSH_INTERVAL_S = 0.25
"""Flush period; half the loss bound, so a flush's own duration fits in the rest."""

DEFAULT_CHUNK_SIZE = 256 * 1024
"""Chunk size bound; a busy bus fills a chunk before the flush timer closes it."""

LIBRARY = "antnav-recorder"

RECORDER_METADATA = "antnav.recorder"
"""Name of the metadata record the recorder service writes at close: per-key counts
``received:<key>``, ``dropped:<key>``, ``missed:<key>``, ``recorded:<key>`` (decimal
strings) and ``state`` (see :func:`recorder_counts`)."""

_RECORD_PREFIX = 9  # opcode (1 byte) + record length (8 bytes)
_FOOTER_RECORD = _RECORD_PREFIX + 8 + 8 + 4
_CHUNK_COMPRESSION_AT = _RECORD_PREFIX + 8 + 8 + 8 + 4
"""Offset of a chunk record's compression string length, from the record's start."""
_CHUNK_SIGNATURES = (b"\x04\x00\x00\x00zstd", b"\x03\x00\x00\x00lz4")
"""What follows the fixed fields of a zstd or lz4 chunk: how a scan finds the next chunk."""
_SCAN_BLOCK = 1 << 20
_MAX_RECORD_BYTES = 1 << 32
"""A record claiming more is no record: garbage, not the torn tail of a killed writer."""
_MAX_CHUNK_BYTES = 1 << 30
"""A chunk claiming more than this is damaged (a repeated JSON array compresses more than
a thousandfold, so the compressed size bounds nothing)."""
_MAX_OPCODE = Opcode.DATA_END
_PRIVATE_OPCODES = 0x80

log = logging.getLogger("antnav.recording")


class RecordingError(Exception):
    """A recording that cannot be written or read (missing, not MCAP, unusable)."""


class RecordingBusyError(RecordingError):
    """The file is held by another writer (its lock is taken) or, with
    ``create_new``, exists already."""


class RecordingWriteError(RecordingError):
    """Writing failed (disk full, I/O error): the recording ended there.

    ``kept_messages`` reached the disk as whole records (those of the last
    completed flush: the file may hold more, a chunk written since); ``kept_span_s``
    is how much of the recording they cover, from its first message.
    """

    def __init__(
        self, path: Path, error: OSError, kept_messages: int, kept_span_s: float | None
    ) -> None:
        self.path = path
        self.error = error
        self.errno_name = errno.errorcode.get(error.errno or 0, "")
        self.kept_messages = kept_messages
        self.kept_span_s = kept_span_s
        reason = error.strerror or str(error)
        code = f" ({self.errno_name})" if self.errno_name else ""
        if kept_messages and kept_span_s is not None:
            kept = f"kept at least {kept_messages} messages, up to t={kept_span_s:.1f} s"
        else:
            kept = "kept no messages"
        super().__init__(
            f"cannot write {path}: {reason}{code}; {kept}; the file up to there is readable"
        )


# --------------------------------------------------------------------------- writing


class McapRecorder:
    """Write bus messages to an MCAP file with a bounded crash-loss window.

    Thread-safe: :meth:`add_topic` and :meth:`write` may be called from any
    thread while the flush thread runs.

    ``flush_interval_s`` ``None`` disables the flush thread (the caller then
    calls :meth:`flush` itself); ``fsync`` ``False`` only hands the data to the
    operating system (enough to survive the process being killed, not a power
    cut).  ``create_new`` refuses an existing file.  ``stream`` replaces the
    file (tests inject one whose writes fail); the path then only names it.

    Raises :class:`RecordingBusyError` when another process holds the file's
    lock, :class:`RecordingError` when it cannot be opened.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        flush_interval_s: float | None = DEFAULT_FLUSH_INTERVAL_S,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: CompressionType = CompressionType.ZSTD,
        fsync: bool = True,
        metadata: dict[str, str] | None = None,
        create_new: bool = False,
        stream: IO[bytes] | None = None,
    ) -> None:
        self.path = Path(path)
        self._file: IO[bytes] = (
            stream if stream is not None else _open_locked(self.path, create_new)
        )
        self._fsync = fsync and stream is None
        self._lock = threading.Lock()
        self._fsync_lock = threading.Lock()  # keeps close() from closing the fd mid-fsync
        self._schema_ids: dict[tuple[str, bytes], int] = {}
        self._channels: dict[str, int] = {}
        self._schema_names: dict[str, str] = {}
        self._counts: dict[str, int] = {}
        self._total = 0
        self._first_log_ns: int | None = None
        self._last_log_ns: int | None = None
        self._kept = (0, None)  # (messages, last log time) on disk as whole records
        self._closed = False
        self._failure: RecordingWriteError | None = None
        self._stop = threading.Event()
        self._flush_thread: threading.Thread | None = None
        try:
            # Writer.flush (close the open chunk on demand) exists in mcap >= 1.6; older
            # writers record unchunked, where a stream flush alone puts everything on disk.
            self._chunked = hasattr(Writer, "flush")
            self._writer = Writer(
                self._file,
                chunk_size=chunk_size,
                compression=compression,
                use_chunking=self._chunked,
            )
            self._writer.start(profile="", library=LIBRARY)
            if metadata:
                self._writer.add_metadata("antnav", dict(metadata))
            self._file.flush()  # a file killed before its first flush is still MCAP
        except OSError as err:
            with contextlib.suppress(OSError):
                self._file.close()
            reason = err.strerror or str(err)
            raise RecordingError(f"cannot write {self.path}: {reason}") from err
        if flush_interval_s is not None:
            if flush_interval_s <= 0:
                raise ValueError("flush_interval_s must be positive")
            self._flush_thread = threading.Thread(
                target=self._flush_loop,
                args=(flush_interval_s,),
                name=f"mcap-flush:{self.path.name}",
                daemon=True,
            )
            self._flush_thread.start()

    # -- topics and messages

    def add_topic(
        self,
        key: str,
        schema_name: str,
        json_schema: dict[str, Any],
        *,
        metadata: dict[str, str] | None = None,
    ) -> int:
        """Register ``key`` as a channel with a JSON Schema; return its channel id.

        Registering a key again with the same schema name returns the same id;
        with another schema name it raises :class:`ValueError`.  Identical
        schemas (same name and bytes) are stored once and shared.
        """
        with self._lock:
            self._require_open()
            if key in self._channels:
                if self._schema_names[key] != schema_name:
                    raise ValueError(
                        f"{key} is already recorded with schema {self._schema_names[key]}, "
                        f"not {schema_name}"
                    )
                return self._channels[key]
            data = json.dumps(json_schema, separators=(",", ":")).encode()
            try:
                schema_id = self._schema_ids.get((schema_name, data))
                if schema_id is None:
                    schema_id = self._writer.register_schema(
                        name=schema_name, encoding=SCHEMA_ENCODING, data=data
                    )
                    self._schema_ids[(schema_name, data)] = schema_id
                channel_id = self._writer.register_channel(
                    topic=key,
                    message_encoding=MESSAGE_ENCODING,
                    schema_id=schema_id,
                    metadata=dict(metadata or {}),
                )
            except OSError as err:
                raise self._fail(err) from err
            self._channels[key] = channel_id
            self._schema_names[key] = schema_name
            self._counts[key] = 0
            return channel_id

    def has_topic(self, key: str) -> bool:
        """Whether ``key`` has been registered with :meth:`add_topic`."""
        with self._lock:
            return key in self._channels

    def write(
        self,
        key: str,
        payload: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        *,
        sequence: int = 0,
    ) -> None:
        """Append one message on a registered key; ``payload`` is stored unchanged.

        ``log_time_ns`` is when the recorder received it, ``publish_time_ns``
        when its sender stamped it (defaults to ``log_time_ns``).  Raises
        :class:`RecordingWriteError` once writing has failed.
        """
        log_time_ns = int(log_time_ns)
        with self._lock:
            self._require_open()
            channel_id = self._channels.get(key)
            if channel_id is None:
                raise KeyError(f"{key} is not a recorded topic: call add_topic first")
            try:
                self._writer.add_message(
                    channel_id=channel_id,
                    log_time=log_time_ns,
                    data=bytes(payload),
                    publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                    sequence=sequence,
                )
            except OSError as err:
                raise self._fail(err) from err
            self._counts[key] += 1
            self._total += 1
            if self._first_log_ns is None:
                self._first_log_ns = log_time_ns
            self._last_log_ns = log_time_ns

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write a metadata record (``name`` → string pairs), e.g. counts at close."""
        with self._lock:
            self._require_open()
            try:
                self._writer.add_metadata(name, dict(data))
            except OSError as err:
                raise self._fail(err) from err

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far, per key (a copy)."""
        with self._lock:
            return dict(self._counts)

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def failure(self) -> RecordingWriteError | None:
        """The write error that ended the recording, if one did."""
        return self._failure

    # -- durability

    def flush(self) -> None:
        """Put every message written so far on disk as complete MCAP records.

        Raises :class:`RecordingWriteError` if that fails (and from then on).
        """
        with self._lock:
            if self._closed:
                return
            self._require_open()
            snapshot = (self._total, self._last_log_ns)
            try:
                if self._chunked:
                    self._writer.flush()
                self._file.flush()
            except OSError as err:
                raise self._fail(err) from err
            fd = self._file.fileno() if self._fsync else None
        if fd is not None:
            # Outside the write lock, so the writers keep appending while the disk
            # syncs; close() takes the fsync lock before it closes the file.
            with self._fsync_lock:
                if self._closed:
                    return
                try:
                    os.fsync(fd)
                except OSError as err:
                    with self._lock:
                        raise self._fail(err) from err
        with self._lock:
            self._kept = max(self._kept, snapshot, key=lambda kept: kept[0])

    def _flush_loop(self, interval_s: float) -> None:
        # Fixed-rate: flushes start on a grid of interval_s whatever a flush costs.
        deadline = time.monotonic()
        while True:
            deadline += interval_s
            if self._stop.wait(max(0.0, deadline - time.monotonic())):
                return
            try:
                self.flush()
            except RecordingError:  # disk full: the failure is kept; writers see it
                return

    def close(self) -> None:
        """Finish the file: last chunk, summary, indexes, footer.  Idempotent.

        After a write failure the file is closed as it is (nothing more is
        written) and the failure is raised again.
        """
        self._stop.set()
        if self._flush_thread is not None and self._flush_thread is not threading.current_thread():
            self._flush_thread.join()
        with self._fsync_lock, self._lock:
            if self._closed:
                return
            try:
                if self._failure is None:
                    try:
                        self._writer.finish()
                        self._file.flush()
                        if self._fsync:
                            os.fsync(self._file.fileno())
                        self._kept = (self._total, self._last_log_ns)
                    except OSError as err:
                        self._fail(err)
            finally:
                self._closed = True
                with contextlib.suppress(OSError):  # the buffer may not fit on the disk
                    self._file.close()
        if self._failure is not None:
            raise self._failure

    def _fail(self, err: OSError) -> RecordingWriteError:
        """Record the first write error (call with the write lock held)."""
        if self._failure is None:
            kept, last_ns = self._kept
            span_s = None
            if kept and last_ns is not None and self._first_log_ns is not None:
                span_s = (last_ns - self._first_log_ns) / 1e9
            self._failure = RecordingWriteError(self.path, err, kept, span_s)
        return self._failure

    def _require_open(self) -> None:
        if self._failure is not None:
            raise self._failure
        if self._closed:
            raise RecordingError(f"{self.path} is closed")

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _open_locked(path: Path, create_new: bool) -> IO[bytes]:
    """``path`` opened for writing, exclusively locked, and only then emptied."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        flags = os.O_WRONLY | os.O_CREAT | os.O_CLOEXEC | (os.O_EXCL if create_new else 0)
        fd = os.open(path, flags, 0o644)
    except FileExistsError as err:
        raise RecordingBusyError(f"cannot record to {path}: the file exists") from err
    except OSError as err:
        raise RecordingError(f"cannot write {path}: {err.strerror or err}") from err
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError as err:
        os.close(fd)
        raise RecordingBusyError(
            f"cannot record to {path}: another process is writing it (it holds the file's lock)"
        ) from err
    except OSError:
        pass  # a file system without flock: record unlocked
    try:
        os.ftruncate(fd, 0)
        return open(fd, "wb", closefd=True)  # closed in McapRecorder.close()
    except OSError as err:
        os.close(fd)
        raise RecordingError(f"cannot write {path}: {err.strerror or err}") from err


def is_being_written(path: str | os.PathLike[str]) -> bool:
    """Whether a writer holds ``path``'s lock right now (a recorder is writing it)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    finally:
        os.close(fd)  # closing drops a shared lock taken here
    return False


# --------------------------------------------------------------------------- reading


class RecordedMessage(NamedTuple):
    """One recorded message, as :func:`iter_recorded` yields it."""

    key: str
    schema_name: str
    payload: bytes
    log_time_ns: int
    publish_time_ns: int


@dataclass
class RecordingDamage:
    """What a reader had to skip in one file; empty for a sound file.

    ``problems`` are short phrases, the first damage first (``"chunk at byte
    4096 does not decompress (ZstdError: ...)"``).  ``skipped_messages`` counts
    the messages known to be lost (from the message indexes of damaged chunks,
    and messages whose channel definition was lost); ``unknown_loss`` is set
    when some skipped region's message count could not be known.  A torn tail
    (``torn_tail_bytes``: the end of a file whose writer did not finish) is
    not damage: it is what a killed writer leaves.
    """

    problems: list[str] = field(default_factory=list)
    skipped_chunks: int = 0
    skipped_bytes: int = 0
    skipped_messages: int = 0
    unknown_loss: bool = False
    torn_tail_at: int | None = None
    torn_tail_bytes: int = 0

    @property
    def damaged(self) -> bool:
        """Whether anything but a torn tail was skipped."""
        return bool(self.problems)

    @property
    def truncated(self) -> bool:
        """Whether the file ends inside a record (a writer that did not finish)."""
        return self.torn_tail_at is not None

    def add(self, problem: str, *, skipped_bytes: int, messages: int | None, chunk: bool) -> None:
        self.problems.append(problem)
        self.skipped_bytes += skipped_bytes
        self.skipped_chunks += int(chunk)
        if messages is None:
            self.unknown_loss = True
        else:
            self.skipped_messages += messages

    def torn_tail(self, offset: int, size: int) -> None:
        self.torn_tail_at, self.torn_tail_bytes = offset, size

    def explain(self) -> str | None:
        """What is wrong and what was skipped, in one phrase; None if nothing is."""
        if self.damaged:
            more = len(self.problems) - 1
            what = f"damaged MCAP file: {self.problems[0]}"
            if more:
                what += f" (and {more} more damaged {'region' if more == 1 else 'regions'})"
            parts = []
            if self.skipped_chunks:
                plural = "s" if self.skipped_chunks > 1 else ""
                parts.append(f"{self.skipped_chunks} chunk{plural}")
            if self.skipped_bytes:
                parts.append(f"{self.skipped_bytes} bytes")
            if self.unknown_loss:
                known = (
                    f"{self.skipped_messages}+" if self.skipped_messages else "an unknown number of"
                )
                parts.append(f"{known} messages")
            elif self.skipped_messages:
                parts.append(f"{self.skipped_messages} messages")
            text = f"{what}; skipped {', '.join(parts) or 'nothing readable'}"
            if self.truncated:
                text += f", and a torn tail of {self.torn_tail_bytes} bytes"
            return text
        if self.truncated:
            return (
                f"ends inside a record at byte {self.torn_tail_at} (its writer did not finish); "
                f"skipped the last {self.torn_tail_bytes} bytes"
            )
        return None

    def describe(self, path: str | os.PathLike[str], recovered: int) -> str | None:
        """One line naming the file, what is wrong and what was kept; None if nothing is."""
        text = self.explain()
        return None if text is None else f"{path}: {text}; recovered {recovered} messages"

    def as_dict(self) -> dict[str, Any]:
        """The fields as plain JSON-able values (``antnav inspect --json``)."""
        return {
            "damaged": self.damaged,
            "problems": list(self.problems),
            "skipped_chunks": self.skipped_chunks,
            "skipped_bytes": self.skipped_bytes,
            "skipped_messages": self.skipped_messages,
            "unknown_loss": self.unknown_loss,
            "torn_tail_at": self.torn_tail_at,
            "torn_tail_bytes": self.torn_tail_bytes,
        }


@dataclass
class ChannelSummary:
    """One channel of a recording."""

    channel_id: int
    topic: str
    schema_name: str
    schema_encoding: str
    message_encoding: str
    message_count: int = 0
    first_log_time_ns: int | None = None
    last_log_time_ns: int | None = None


@dataclass
class RecordingSummary:
    """What :func:`inspect_recording` reports about one MCAP file.

    ``has_summary`` is ``False`` for a file whose writer did not finish (killed
    mid-write): its messages were then counted by a linear scan, and
    ``recovered_messages`` says how many were readable; ``truncated`` tells
    whether the scan stopped at a torn record rather than at a clean end.
    ``damage`` says what had to be skipped (damaged chunks, bytes that are no
    MCAP record); counts and times are those of the readable messages.
    ``metadata`` holds the file's metadata records by name (the recorder
    service writes ``"antnav"``: ``{"namespace": ...}``, and at close
    :data:`RECORDER_METADATA`, read by :func:`recorder_counts`).
    ``being_written`` is true while a writer holds the file's lock.
    """

    path: Path
    has_footer: bool
    has_summary: bool
    channels: list[ChannelSummary] = field(default_factory=list)
    message_count: int = 0
    start_time_ns: int | None = None
    end_time_ns: int | None = None
    library: str = ""
    profile: str = ""
    truncated: bool = False
    recovered_messages: int | None = None
    chunk_count: int = 0
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    damage: RecordingDamage = field(default_factory=RecordingDamage)
    being_written: bool = False

    @property
    def duration_s(self) -> float:
        """Log-time span from the first to the last message, in seconds."""
        if self.start_time_ns is None or self.end_time_ns is None:
            return 0.0
        return (self.end_time_ns - self.start_time_ns) / 1e9

    @property
    def damaged(self) -> bool:
        """Whether something other than a torn tail had to be skipped."""
        return self.damage.damaged

    def problem(self) -> str | None:
        """The one line describing what was skipped, or None for a sound file."""
        return self.damage.describe(self.path, self.message_count)

    def channel(self, topic: str) -> ChannelSummary:
        """The channel recorded on ``topic`` (``KeyError`` if none)."""
        for channel in self.channels:
            if channel.topic == topic:
                return channel
        raise KeyError(topic)

    def counts(self) -> dict[str, int]:
        """Message count per topic."""
        return {channel.topic: channel.message_count for channel in self.channels}


def recorder_counts(summary: RecordingSummary) -> dict[str, dict[str, int]] | None:
    """The recorder's per-key counts (``received``, ``dropped``, ``missed``, ``recorded``)
    from its :data:`RECORDER_METADATA` record; None when the file has none (a recorder
    that did not finish, or another writer)."""
    entries = summary.metadata.get(RECORDER_METADATA)
    if entries is None:
        return None
    counts: dict[str, dict[str, int]] = {}
    for name, value in entries.items():
        kind, sep, key = name.partition(":")
        if not sep or kind not in ("received", "dropped", "missed", "recorded"):
            continue
        with contextlib.suppress(ValueError):
            counts.setdefault(key, {})[kind] = int(value)
    return counts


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
        index = _FileIndex.read(fh)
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
        index = _FileIndex.read(fh)
        if index is not None and index.chunk_indexes:
            messages = _indexed_messages(fh, index, wanted, found)
        else:
            scan = _Scan(fh, found, index)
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


# --------------------------------------------------------------------------- internals


class _TornRecordError(Exception):
    """A record that runs past the end of the data: the tail of an unfinished write."""


class _DamagedRecordError(Exception):
    """Bytes that are no valid MCAP record."""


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
    with contextlib.suppress(_TornRecordError, _DamagedRecordError):
        _, record = _read_record(fh, _file_size(fh))
        if isinstance(record, Header):
            return record
        damage.add(
            f"no header record at byte {len(MCAP_MAGIC)}", skipped_bytes=0, messages=0, chunk=False
        )
    return Header(profile="", library="")


def _file_size(fh: IO[bytes]) -> int:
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


def _read_record(fh: IO[bytes], end: int) -> tuple[int, Any]:
    """Read one whole record at the current position: ``(opcode, record or None)``.

    Raises :class:`_TornRecordError` when the record runs past ``end`` (the tail of an
    unfinished write) and :class:`_DamagedRecordError` when its opcode is not MCAP's or its
    fields do not fit its length.  Unlike ``mcap``'s stream reader this never
    returns a record built from a short read.
    """
    start = fh.tell()
    prefix = fh.read(_RECORD_PREFIX)
    if len(prefix) < _RECORD_PREFIX:
        raise _TornRecordError()
    opcode = prefix[0]
    if opcode == 0 or _MAX_OPCODE < opcode < _PRIVATE_OPCODES:
        raise _DamagedRecordError(f"no MCAP record at byte {start} (opcode 0x{opcode:02x})")
    length = int.from_bytes(prefix[1:], "little")
    if length > _MAX_RECORD_BYTES:  # no writer's torn tail: garbage (or an overwritten region)
        raise _DamagedRecordError(f"no MCAP record at byte {start} (a length of {length} bytes)")
    if start + _RECORD_PREFIX + length > end:
        raise _TornRecordError()
    body = fh.read(length)
    if len(body) < length:
        raise _TornRecordError()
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
        raise _DamagedRecordError(f"{name} record at byte {start} does not parse ({err})") from err


def _chunk_records(chunk: Chunk) -> list[Any]:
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
            _, record = _read_record(stream, len(data))
        except (_TornRecordError, _DamagedRecordError) as err:
            raise ValueError("ends inside a record") from err
        if record is not None:
            records.append(record)
    return records


def _chunk_at(fh: IO[bytes], offset: int, end: int) -> tuple[int, list[Any]]:
    """``(record length, inner records)`` of the chunk at ``offset``; ``ValueError`` if none."""
    fh.seek(offset)
    try:
        _, chunk = _read_record(fh, end)
    except _TornRecordError as err:
        raise ValueError("runs past the end of the file") from err
    except _DamagedRecordError as err:
        raise ValueError(f"is no chunk record ({err})") from err
    if not isinstance(chunk, Chunk):
        raise ValueError("is no chunk record")
    return fh.tell() - offset, _chunk_records(chunk)


def _next_chunk(fh: IO[bytes], start: int, end: int) -> int | None:
    """The offset of the first readable chunk record at or after ``start``, if any."""
    overlap = _CHUNK_COMPRESSION_AT + 8
    position = start
    while position < end:
        fh.seek(position)
        data = fh.read(min(_SCAN_BLOCK, end - position))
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
                _chunk_at(fh, position + candidate, end)
                return position + candidate
        if position + len(data) >= end:
            return None
        position += len(data) - overlap
    return None


def _message_index_counts(fh: IO[bytes], end: int) -> int | None:
    """Entries of the message index records at the current position (they follow a
    chunk), leaving the position after them; None if there are none."""
    total: int | None = None
    while fh.tell() < end:
        start = fh.tell()
        try:
            _, record = _read_record(fh, end)
        except (_TornRecordError, _DamagedRecordError):
            fh.seek(start)
            break
        if not isinstance(record, MessageIndex):
            fh.seek(start)
            break
        total = (total or 0) + len(record.records)
    return total


class _FileIndex:
    """The summary section of a finished file (schemas, channels, statistics, indexes)."""

    def __init__(self) -> None:
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.statistics: Statistics | None = None
        self.chunk_indexes: list[ChunkIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []

    @classmethod
    def read(cls, fh: IO[bytes]) -> _FileIndex | None:
        """The summary of a finished file, or None when it has no usable one."""
        size = _file_size(fh)
        if size < 2 * len(MCAP_MAGIC) + _FOOTER_RECORD:
            return None
        fh.seek(size - len(MCAP_MAGIC))
        if fh.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            return None
        fh.seek(size - len(MCAP_MAGIC) - _FOOTER_RECORD)
        try:
            _, footer = _read_record(fh, size)
        except (_TornRecordError, _DamagedRecordError):
            return None
        if not isinstance(footer, Footer) or footer.summary_start == 0:
            return None
        end = footer.summary_offset_start or (size - len(MCAP_MAGIC) - _FOOTER_RECORD)
        if not len(MCAP_MAGIC) < footer.summary_start <= end <= size:
            return None
        fh.seek(footer.summary_start)
        index = cls()
        while fh.tell() < end:
            try:
                _, value = _read_record(fh, end)
            except (_TornRecordError, _DamagedRecordError):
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
        size = _file_size(fh)
        found: dict[str, dict[str, str]] = {}
        for entry in self.metadata_indexes:
            fh.seek(entry.offset)
            with contextlib.suppress(_TornRecordError, _DamagedRecordError):
                _, record = _read_record(fh, size)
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
            _, record = _read_record(fh, end)
        except (_TornRecordError, _DamagedRecordError):
            return None
        if not isinstance(record, MessageIndex):
            return None
        times[channel_id] = [log_time for log_time, _ in record.records]
    return times


def _checked_chunk(
    fh: IO[bytes], chunk_index: ChunkIndex, end: int, damage: RecordingDamage
) -> list[Any] | None:
    """The records of an indexed chunk, or None (counted in ``damage``) if it is damaged."""
    offset = chunk_index.chunk_start_offset
    try:
        length, records = _chunk_at(fh, offset, end)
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


def _summarise_indexed(
    fh: IO[bytes], path: Path, index: _FileIndex, damage: RecordingDamage
) -> RecordingSummary:
    """A finished, chunked file: every chunk checked and its messages counted (the
    counts and times are those of the readable messages, whatever the indexes say)."""
    end = _file_size(fh)
    channels = {
        channel_id: _channel_summary(channel, index.schemas.get(channel.schema_id))
        for channel_id, channel in index.channels.items()
    }
    readable_chunks = 0
    for chunk_index in sorted(index.chunk_indexes, key=lambda c: c.chunk_start_offset):
        records = _checked_chunk(fh, chunk_index, end, damage)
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
                _extend_times(summary, record.log_time, record.log_time)
    result = _summary_from_channels(path, channels, has_footer=True, has_summary=True)
    result.metadata = index.metadata(fh)
    result.chunk_count = readable_chunks
    return result


def _summarise_scan(
    fh: IO[bytes], path: Path, damage: RecordingDamage, index: _FileIndex | None
) -> RecordingSummary:
    """A file without chunk indexes (unfinished, or unchunked): counted by a linear scan."""
    scan = _Scan(fh, damage, index)
    channels: dict[int, ChannelSummary] = {}
    for schema, channel, message in scan.messages():
        summary = channels.get(channel.id)
        if summary is None:
            summary = channels[channel.id] = _channel_summary(channel, schema)
        summary.message_count += 1
        _extend_times(summary, message.log_time, message.log_time)
    for channel_id, channel in scan.channels.items():
        if channel_id not in channels:
            channels[channel_id] = _channel_summary(channel, scan.schemas.get(channel.schema_id))
    finished = index is not None
    result = _summary_from_channels(
        path, channels, has_footer=finished or scan.footer is not None, has_summary=finished
    )
    if not finished:
        result.recovered_messages = result.message_count
    result.chunk_count = scan.chunk_count
    result.metadata = scan.metadata if index is None else index.metadata(fh)
    return result


def _indexed_messages(
    fh: IO[bytes], index: _FileIndex, wanted: set[str] | None, damage: RecordingDamage
) -> Iterator[tuple[Schema | None, Channel, Message]]:
    """A finished file's messages in log-time order, merged across chunks (as ``mcap``'s
    reader does), skipping damaged chunks; equal times keep their file order."""
    end = _file_size(fh)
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
            records = _checked_chunk(fh, chunk_index, end, damage)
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


class _Scan:
    """Read an MCAP file front to back: skip damaged chunks and bytes that are no record
    (up to the next readable chunk), stop at a torn tail or the footer."""

    def __init__(self, fh: IO[bytes], damage: RecordingDamage, index: _FileIndex | None) -> None:
        self._fh = fh
        self._damage = damage
        self.schemas: dict[int, Schema] = dict(index.schemas) if index else {}
        self.channels: dict[int, Channel] = dict(index.channels) if index else {}
        self.footer: Footer | None = None
        self.chunk_count = 0
        self.metadata: dict[str, dict[str, str]] = {}

    def messages(self) -> Iterator[tuple[Schema | None, Channel, Message]]:
        fh, damage = self._fh, self._damage
        end = _file_size(fh)
        fh.seek(len(MCAP_MAGIC))
        while fh.tell() < end:  # reaching the end here: a clean cut, but no footer
            start = fh.tell()
            try:
                _, value = _read_record(fh, end)
            except (_TornRecordError, _DamagedRecordError) as problem:
                resume = _next_chunk(fh, start + 1, end)
                if resume is None:
                    if isinstance(problem, _TornRecordError) or _all_zero(fh, start, end):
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
                    inner = _chunk_records(value)
                except ValueError as err:
                    damage.add(
                        f"chunk at byte {start} {err}",
                        skipped_bytes=after - start,
                        messages=_message_index_counts(fh, end),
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
        block = fh.read(min(_SCAN_BLOCK, remaining))
        if not block:
            return True
        if block.count(0) != len(block):
            return False
        remaining -= len(block)
    return True


def _channel_summary(channel: Channel, schema: Schema | None) -> ChannelSummary:
    return ChannelSummary(
        channel_id=channel.id,
        topic=channel.topic,
        schema_name=schema.name if schema is not None else "",
        schema_encoding=schema.encoding if schema is not None else "",
        message_encoding=channel.message_encoding,
    )


def _extend_times(summary: ChannelSummary, first_ns: int, last_ns: int) -> None:
    if summary.first_log_time_ns is None or first_ns < summary.first_log_time_ns:
        summary.first_log_time_ns = first_ns
    if summary.last_log_time_ns is None or last_ns > summary.last_log_time_ns:
        summary.last_log_time_ns = last_ns


def _summary_from_channels(
    path: Path, channels: dict[int, ChannelSummary], *, has_footer: bool, has_summary: bool
) -> RecordingSummary:
    ordered = [channels[channel_id] for channel_id in sorted(channels)]
    firsts = [c.first_log_time_ns for c in ordered if c.first_log_time_ns is not None]
    lasts = [c.last_log_time_ns for c in ordered if c.last_log_time_ns is not None]
    return RecordingSummary(
        path=path,
        has_footer=has_footer,
        has_summary=has_summary,
        channels=ordered,
        message_count=sum(c.message_count for c in ordered),
        start_time_ns=min(firsts) if firsts else None,
        end_time_ns=max(lasts) if lasts else None,
    )


__all__ = [
    "DEFAULT_FLUSH_INTERVAL_S",
    "LOSS_BOUND_S",
    "MESSAGE_ENCODING",
    "RECORDER_METADATA",
    "SCHEMA_ENCODING",
    "ChannelSummary",
    "McapRecorder",
    "RecordedMessage",
    "RecordingBusyError",
    "RecordingDamage",
    "RecordingError",
    "RecordingSummary",
    "RecordingWriteError",
    "inspect_recording",
    "is_being_written",
    "iter_recorded",
    "recorder_counts",
]
