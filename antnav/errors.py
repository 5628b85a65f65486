"""Exit statuses and the one-line error reporting every CLI command shares."""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

import msgspec

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NO_RESULT = 3


class CliError(Exception):
    """A failure to report as one line on stderr (and JSON on stdout with --json)."""

    def __init__(self, code: str, message: str, status: int = EXIT_BAD_INPUT) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.status = status


def output_folder(path: str) -> Path:
    """``path`` as a folder that exists (made if needed), or a ``bad_output`` CliError: an
    experiment calls it before its long run, so a bad ``--out`` fails first, not last."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CliError("bad_output", f"cannot create output folder {out}: {err.strerror}") from None
    return out


def require_readable_file(path: str, code: str) -> None:
    """CliError ``code`` (exit 2) for a path that exists but is not a regular file or
    folder: reading a FIFO blocks until someone writes, a device may never end.

    A missing file or a folder is left to the reader, whose message says so.
    """
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise CliError(code, f"{path}: not a regular file")


def report(error: CliError, as_json: bool) -> int:
    """Print ``error`` the way the CLI promises and return its exit status."""
    print(f"antnav: error: {error.message}", file=sys.stderr)
    if as_json:
        payload = {"error": {"code": error.code, "message": error.message}}
        sys.stdout.write(msgspec.json.encode(payload).decode() + "\n")
    return error.status
