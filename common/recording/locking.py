"""One writer per file: open for writing without truncating, lock, and only then empty it."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from typing import IO

from common.recording.errors import RecordingBusyError, RecordingError


def open_locked(path: Path, create_new: bool) -> IO[bytes]:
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
