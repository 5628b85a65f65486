"""A recording that cannot be written or read, held by another writer, or cut short by a
write error (disk full)."""

from __future__ import annotations

import errno
from pathlib import Path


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
