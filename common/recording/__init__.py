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

The package, one job per module: :mod:`~common.recording.mcap_format` (the
encodings), :mod:`~common.recording.errors`, :mod:`~common.recording.locking`
(one writer per file), :mod:`~common.recording.writer`
(:class:`McapRecorder`), and for reading :mod:`~common.recording.records`
(one record at a time, chunks checked), :mod:`~common.recording.file_index`
(a finished file's summary section), :mod:`~common.recording.scan` (a file
front to back), :mod:`~common.recording.damage` (what was skipped),
:mod:`~common.recording.summary` (what :func:`inspect_recording` reports) and
:mod:`~common.recording.reading` (:func:`inspect_recording`,
:func:`iter_recorded`).  Every name is importable from ``common.recording``
itself.
"""

from __future__ import annotations

from common.recording.damage import RecordingDamage
from common.recording.errors import RecordingBusyError, RecordingError, RecordingWriteError
from common.recording.locking import is_being_written
from common.recording.mcap_format import (
    MCAP_MAGIC,
    MESSAGE_ENCODING,
    RECORDER_METADATA,
    SCHEMA_ENCODING,
)
from common.recording.reading import RecordedMessage, inspect_recording, iter_recorded
from common.recording.summary import ChannelSummary, RecordingSummary, recorder_counts
from common.recording.writer import (
    DEFAULT_CHUNK_SIZE,
    DEFAULT_FLUSH_INTERVAL_S,
    LIBRARY,
    LOSS_BOUND_S,
    McapRecorder,
)

__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "DEFAULT_FLUSH_INTERVAL_S",
    "LIBRARY",
    "LOSS_BOUND_S",
    "MCAP_MAGIC",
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
