"""Writing (:class:`McapRecorder`): bus payloads byte for byte, chunked, flushed and
``fsync``-ed on a fixed grid so a killed writer loses at most :data:`LOSS_BOUND_S`."""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from common.recording.errors import RecordingError, RecordingWriteError
from common.recording.locking import open_locked
from common.recording.mcap_format import MESSAGE_ENCODING, SCHEMA_ENCODING

LOSS_BOUND_S = 0.5
"""Most a killed recorder may lose: messages received in its last half second."""

DEFAULT_FLUSH_INTERVAL_S = 0.25
"""Flush period; half the loss bound, so a flush's own duration fits in the rest."""

DEFAULT_CHUNK_SIZE = 256 * 1024
"""Chunk size bound; a busy bus fills a chunk before the flush timer closes it."""

LIBRARY = "antnav-recorder"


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
        self._file: IO[bytes] = stream if stream is not None else open_locked(self.path, create_new)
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
        self._kept: tuple[int, int | None] = (0, None)
        """(messages, last log time) on disk as whole records."""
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
