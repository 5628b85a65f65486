"""Plan queries answered concurrently: a bounded pool of worker threads.

Zenoh hands every query of a queryable to its callback one after the other; a plan
takes milliseconds to seconds (the ACO colony), so one robot's query would wait for
another's whole run.  :class:`PlanWorkers` takes each query off the callback into a
pool of ``workers`` threads (default: one per CPU): the ACO and A* kernels are
compiled with ``nogil=True``, so plans of several robots run on several cores at once.
At most ``max_queued`` queries wait; a query beyond that is not answered (counted as
``queries_dropped``: its client times out and asks again, as after any lost reply).
``queue_depth`` and ``in_flight`` go into the service's status.  ``answer`` is called
with the query and how long it waited for its worker (a query its asker has given up on
is not worth planning: :meth:`PlannerServer.handle_query`).
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import zenoh

log = logging.getLogger("antnav.global_planner")

MAX_QUEUED = 256
"""Queries waiting for a worker beyond this are not answered (their clients ask again)."""


class PlanWorkers:
    """``answer(query)`` on a pool of threads, the waiting and running ones counted."""

    def __init__(
        self,
        answer: Callable[[zenoh.Query, float], None],
        workers: int | None = None,
        max_queued: int = MAX_QUEUED,
    ) -> None:
        self.workers = workers or os.cpu_count() or 1
        self._answer = answer
        self._max_queued = max_queued
        self._pool = ThreadPoolExecutor(self.workers, thread_name_prefix="antnav-plan")
        self._lock = threading.Lock()
        self.queued = 0
        self.in_flight = 0
        self.peak_queued = 0
        self.dropped = 0

    def submit(self, query: zenoh.Query) -> None:
        """The queryable's callback: hand ``query`` to a worker (never blocks)."""
        with self._lock:
            if self.queued >= self._max_queued:
                self.dropped += 1
                return  # dropping the query ends it unanswered: the client asks again
            self.queued += 1
            self.peak_queued = max(self.peak_queued, self.queued)
        try:
            self._pool.submit(self._run, query, time.monotonic())
        except RuntimeError:  # shut down: the query ends unanswered
            with self._lock:
                self.queued -= 1

    def _run(self, query: zenoh.Query, submitted_s: float) -> None:
        with self._lock:
            self.queued -= 1
            self.in_flight += 1
        try:
            self._answer(query, time.monotonic() - submitted_s)
        finally:
            with self._lock:
                self.in_flight -= 1

    def counters(self) -> dict[str, int]:
        with self._lock:
            return {
                "workers": self.workers,
                "queue_depth": self.queued,
                "queue_peak": self.peak_queued,
                "in_flight": self.in_flight,
                "queries_dropped": self.dropped,
            }

    def shutdown(self) -> None:
        """Finish the plans running; the waiting queries end unanswered."""
        self._pool.shutdown(wait=True, cancel_futures=True)
