"""How evenly a robot's velocity commands arrive: wall time between two in one mission.

A realtime clock steps each robot with the newest command it has; a command that comes
late is a tick the robot drives on an old one.  :class:`CommandPacing` keeps every
interval of the current mission in 5 ms bins (constant memory and cost), so the
simulator's status can say each robot's median and 99th percentile as the simulator
saw them (``cmd_interval_p50_ms:NAME``, ``cmd_interval_p99_ms:NAME``).
"""

from __future__ import annotations

import threading
import time

BIN_MS = 5
BINS = 400
"""Intervals up to 2 s in 5 ms bins; longer ones go to the last bin."""


class CommandPacing:
    """The intervals between one robot's command arrivals (thread safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._counts = [0] * BINS
        self._total = 0
        self._last_s: float | None = None

    def on_command(self) -> None:
        """A command arrived now."""
        now = time.perf_counter()
        with self._lock:
            if self._last_s is not None:
                interval_ms = 1000.0 * (now - self._last_s)
                self._counts[min(BINS - 1, int(interval_ms // BIN_MS))] += 1
                self._total += 1
            self._last_s = now

    def pause(self) -> None:
        """The mission ended or a new one begins: the wait until the next command is no
        interval of a running mission."""
        with self._lock:
            self._last_s = None

    def percentile_ms(self, fraction: float) -> int | None:
        """The upper edge of the bin holding that fraction of the intervals so far (None
        before two commands came)."""
        with self._lock:
            if self._total == 0:
                return None
            wanted = fraction * self._total
            seen = 0
            for index, count in enumerate(self._counts):
                seen += count
                if seen >= wanted:
                    return (index + 1) * BIN_MS
            return BINS * BIN_MS


__all__ = ["BIN_MS", "CommandPacing"]
