"""common.process_exit: a service leaves with its status and nothing it wrote lost."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import logging, sys
    from common.process_exit import exit_process
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
    logging.getLogger("t").info("logged before the exit")
    sys.stdout.write("buffered, no newline")
    exit_process(3)
    print("never printed")
    """
)
BUFFERED = {name: value for name, value in os.environ.items() if name != "PYTHONUNBUFFERED"}
"""The child's stdout block-buffered, as a service's is under a launcher's pipe."""


def _run(script: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
        check=False, env=BUFFERED,
    )  # fmt: skip


def test_exit_process_keeps_the_status_and_flushes_what_was_written() -> None:
    done = _run(SCRIPT)
    assert done.returncode == 3
    assert done.stdout == "buffered, no newline"
    assert "logged before the exit" in done.stderr


def test_exit_process_survives_a_closed_stdout() -> None:
    done = _run(SCRIPT.replace("exit_process(3)", "import os; os.close(1); exit_process(3)"))
    assert done.returncode == 3, done.stderr
    assert "Traceback" not in done.stderr
