"""How a service process leaves once its ``main()`` has returned.

Every session is closed by then, but the interpreter's finalisation still tears down
Zenoh's runtime threads, and now and then one of them is cancelled while it unwinds
through Rust code: glibc aborts the process ("FATAL: exception not rethrown", exit
status -6) after a clean stop, so a launcher or a test reads a crash.  The services
flush what they wrote and leave without that finalisation.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from typing import NoReturn


def exit_process(status: int) -> NoReturn:
    """Flush the logs and the standard streams, then end the process with ``status``."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed or broken pipe
            stream.flush()
    os._exit(status)


__all__ = ["exit_process"]
