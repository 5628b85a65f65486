"""`antnav up`'s recording: a new file of its own for every run, and what the launcher
knows when the recorder fails (its one-line reason, from its log).

A failed recording never stops the mission: :meth:`RecordingState.note_failure` warns at
once on stderr and keeps the reason for the outcome's ``recording_error``.
"""

from __future__ import annotations

import contextlib
import secrets
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from antnav.errors import CliError
from antnav.launcher import ServiceProcess

RECORDER_ERROR_PREFIX = "recorder: error: "
"""How the recorder's one-line reason for failing starts in its log."""


def default_recording_path(scenario_name: str, folder: Path = Path("recordings")) -> Path:
    """A new, empty ``<folder>/<scenario>-<YYYYmmdd-HHMMSS>-<6 hex digits>.mcap``.

    Created exclusively (``O_EXCL``): no other run, not even one started in the
    same second, can be handed the same file.  The recorder then locks it.
    """
    stamp = time.strftime("%Y%m%d-%H%M%S")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for _ in range(100):
            path = folder / f"{scenario_name}-{stamp}-{secrets.token_hex(3)}.mcap"
            try:
                with open(path, "xb"):
                    return path
            except FileExistsError:
                continue
    except OSError as err:
        raise CliError("bad_recording", f"cannot create a recording in {folder}: {err}") from None
    raise CliError("bad_recording", f"cannot create a new recording name in {folder}")


@dataclass
class RecordingState:
    """What the launcher knows of the recording: None while it is fine."""

    error: str | None = None

    def note_failure(self, recorder: ServiceProcess, quiet: bool) -> None:
        """Take the failed recorder's reason (once) and warn on stderr at once."""
        if self.error is not None:
            return
        self.error = recorder_failure(recorder)
        newline = "" if quiet else "\n"  # after the live status line
        print(f"{newline}antnav up: warning: recording failed: {self.error}", file=sys.stderr)


def recorder_failure(recorder: ServiceProcess) -> str:
    """The recorder's own one-line reason from its log, else its exit status and log."""
    try:
        lines = recorder.log_path.read_text(errors="replace").splitlines()
    except OSError:
        lines = []
    for line in reversed(lines):
        if line.startswith(RECORDER_ERROR_PREFIX):
            return line[len(RECORDER_ERROR_PREFIX) :].strip()
    return (
        f"the recorder exited with status {recorder.exit_code()} (log {recorder.log_path}); "
        "antnav inspect reads its file up to the last flush"
    )


def recording_failed(service: ServiceProcess) -> bool:
    """Whether ``service`` is a recorder that stopped because writing failed."""
    from services.recorder.core import EXIT_WRITE_FAILED

    return service.name == "recorder" and service.exit_code() == EXIT_WRITE_FAILED


def remove_if_empty(path: Path) -> None:
    """Remove a reserved recording the recorder never wrote to."""
    with contextlib.suppress(OSError):
        if path.stat().st_size == 0:
            path.unlink()
