"""A service's Python heap: frozen once it has started, its full collections timed.

Why: CPython's full (generation 2) collection walks every tracked object.  A warmed-up
local planner holds about 120,000 (numba, numpy, zenoh, the map), so each full
collection stopped it for 35–105 ms, longer than the slack of a 10 Hz tick, at moments
nothing in the planner chose.  :func:`freeze_startup_heap`, called once a service has
warmed up and before it says it is ready, collects what start-up left behind and moves
the rest into the permanent generation (:func:`gc.freeze`): later full collections walk
only what the service allocated since.  Objects frozen are never collected; they are
the modules, kernels and settings a service keeps until it exits anyway.

:func:`collection_counters` adds ``gc_full_collections`` and ``gc_longest_full_ms`` to
every service's status (:class:`common.service_status.StatusReporter`), so a latency
tail can be told from a collection pause.
"""

from __future__ import annotations

import gc
import threading
import time
from typing import Any


class _FullCollections:
    """Counts the process's full collections and keeps the longest (a ``gc.callbacks`` hook)."""

    def __init__(self) -> None:
        self.count = 0
        self.longest_s = 0.0
        self._began_s: float | None = None
        self._lock = threading.Lock()

    def __call__(self, phase: str, info: dict[str, Any]) -> None:
        if info.get("generation") != 2:
            return
        now_s = time.perf_counter()
        if phase == "start":
            self._began_s = now_s
        elif self._began_s is not None:
            with self._lock:
                self.count += 1
                self.longest_s = max(self.longest_s, now_s - self._began_s)
            self._began_s = None


_FULL = _FullCollections()
_WATCH_LOCK = threading.Lock()


def watch_full_collections() -> None:
    """Time this process's full collections from now on (idempotent)."""
    with _WATCH_LOCK:
        if _FULL not in gc.callbacks:
            gc.callbacks.append(_FULL)


def freeze_startup_heap() -> int:
    """Collect, then freeze every object left (see the module docstring); the frozen count.
    Full collections are timed from here on (start-up's own are not the service's)."""
    gc.collect()
    gc.freeze()
    watch_full_collections()
    return gc.get_freeze_count()


def collection_counters() -> dict[str, int]:
    """The full collections since :func:`watch_full_collections` and the longest, in ms."""
    with _FULL._lock:
        return {
            "gc_full_collections": _FULL.count,
            "gc_longest_full_ms": round(1000.0 * _FULL.longest_s),
        }


__all__ = ["collection_counters", "freeze_startup_heap", "watch_full_collections"]
