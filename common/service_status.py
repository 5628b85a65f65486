"""The one lifecycle every service shares: its ``ServiceStatus`` from start to stop.

:class:`StatusReporter` publishes ``{ns}/status/{service}`` (``starting`` → ``ready`` →
``stopping``) at once on every state change and every ``period_s`` from a daemon thread,
with the bus counters (published/rejected/foreign/implausible per key), the session's
connection counters (``hub_lost``, ``hub_restored``: :class:`common.bus.ConnectionWatch`),
the process's full collections (:mod:`common.heap`) and the service's own (``extra``).
Used as a context manager it starts ``starting`` and ends with one last ``stopping``
status after the thread has stopped (so no ``ready`` follows it) and before the session
closes.  A status that cannot be published is logged,
never fatal: an observer never stops a service.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Mapping
from types import TracebackType

import zenoh

from common.bus import BusCounters, Publisher, connection_counters
from common.heap import collection_counters
from common.messages import ServiceState, ServiceStatus, Time
from common.topics import Topics

STATUS_PERIOD_S = 0.5
"""Every service says how it is twice a second."""

log = logging.getLogger("antnav.status")


class StatusReporter:
    """A service's status on the bus, from ``starting`` to ``stopping`` (see the module)."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        service: str,
        counters: BusCounters,
        extra: Callable[[], Mapping[str, int]] = dict,
        *,
        period_s: float = STATUS_PERIOD_S,
    ) -> None:
        self.service = service
        self._session = session
        self._counters = counters
        self._extra = extra
        self._period_s = period_s
        self._state: ServiceState = "starting"
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._publisher = Publisher(
            session, topics.status(service), ServiceStatus, counters=counters
        )
        self._thread = threading.Thread(target=self._loop, name=f"{service}-status", daemon=True)

    @property
    def state(self) -> ServiceState:
        return self._state

    def set_state(self, state: ServiceState) -> None:
        """Change the state and say so at once."""
        with self._lock:
            self._state = state
        self.publish()

    def publish(self) -> None:
        """One status now (also from the loop); a failure is logged, never raised."""
        try:
            counters = {
                **self._counters.as_status_counters(),
                **connection_counters(self._session),
                **collection_counters(),
                **self._extra(),
            }
            with self._lock:
                state = self._state
            self._publisher.publish(
                ServiceStatus(
                    stamp=Time.now(), service=self.service, state=state, counters=counters
                )
            )
        except Exception:
            log.exception("%s: could not publish the service status", self.service)

    def _loop(self) -> None:
        while not self._stop.wait(self._period_s):
            self.publish()

    def __enter__(self) -> StatusReporter:
        self.publish()
        self._thread.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.set_state("stopping")
        self._publisher.undeclare()


__all__ = ["STATUS_PERIOD_S", "StatusReporter"]
