"""Full disks for the disk-full tests: a tiny tmpfs (root only; the tests that use it
skip otherwise) and a stream that fills up (anywhere)."""

from __future__ import annotations

import contextlib
import errno
import os
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest


@contextlib.contextmanager
def tiny_tmpfs(size: str) -> Iterator[Path]:
    """A freshly mounted tmpfs of ``size``; skips the test when that is not possible."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    folder = Path(tempfile.mkdtemp(prefix="antnav-full-"))
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
        capture_output=True,
        text=True,
        check=False,
    )
    if mounted.returncode != 0:
        folder.rmdir()
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip() or mounted.returncode}")
    try:
        yield folder
    finally:
        if subprocess.run(["umount", str(folder)], check=False).returncode != 0:
            subprocess.run(["umount", "-l", str(folder)], check=False)
        folder.rmdir()


class DiskThatFills:
    """A file on a disk with ``capacity`` bytes: the write that does not fit writes what
    fits and raises ENOSPC, as a full file system does."""

    def __init__(self, path: Path, capacity: int) -> None:
        self._file = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._capacity = capacity
        self._written = 0

    def write(self, data: bytes) -> int:
        room = self._capacity - self._written
        if len(data) > room:
            self._file.write(bytes(data[: max(0, room)]))
            self._written = self._capacity
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._file.write(data)
        self._written += len(data)
        return len(data)

    def tell(self) -> int:
        return self._written

    def flush(self) -> None:
        self._file.flush()

    def fileno(self) -> int:
        return self._file.fileno()

    def close(self) -> None:
        self._file.close()
