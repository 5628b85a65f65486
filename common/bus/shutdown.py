"""SIGINT and SIGTERM as a clean shutdown request (:data:`shutdown_requested`)."""

from __future__ import annotations

import signal
import threading

shutdown_requested = threading.Event()
"""Set by SIGINT/SIGTERM once :func:`install_signal_handlers` has run; services loop on it."""


def install_signal_handlers() -> threading.Event:
    """Turn SIGINT and SIGTERM into :data:`shutdown_requested` (call from the main thread).

    The first signal asks for a clean shutdown (the service leaves its loop,
    its ``with open_session(...)`` closes the session); a second one raises
    KeyboardInterrupt, for a shutdown that hangs.
    """

    def request_shutdown(signum: int, _frame: object) -> None:
        if shutdown_requested.is_set():
            raise KeyboardInterrupt(f"second {signal.Signals(signum).name}")
        shutdown_requested.set()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, request_shutdown)
    return shutdown_requested
