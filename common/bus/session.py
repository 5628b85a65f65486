"""Opening sessions: the mesh's meeting point or a member, always closed, the hub watched
(:class:`ConnectionWatch`)."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import zenoh

from common.bus.config import describe, make_config
from common.bus.errors import BusError, zenoh_reason
from common.bus.options import BusOptions

log = logging.getLogger("antnav.bus")

_log_initialised = threading.Event()


def open_unwatched_session(options: BusOptions) -> zenoh.Session:
    """A Zenoh session for ``options`` that the caller closes: the mesh's meeting point
    when the meeting endpoint is free, else a member (:class:`BusError` if none opens)."""
    if not _log_initialised.is_set():
        zenoh.try_init_log_from_env()
        _log_initialised.set()
    if options.is_mesh:
        # Be the meeting point if the endpoint is free; if its listener fails (taken,
        # or taken by a process that started at the same instant), join instead.
        try:
            session = zenoh.open(make_config(options, meeting_point=True))
        except zenoh.ZError as err:
            log.debug("not the mesh's meeting point: %s", zenoh_reason(err))
        else:
            log.info("meeting point of the loopback mesh at %s", options.mesh_endpoint)
            return session
    try:
        session = zenoh.open(make_config(options))
    except zenoh.ZError as err:
        raise BusError(
            f"cannot open a Zenoh session ({describe(options)}): {zenoh_reason(err)}"
        ) from None
    if options.is_mesh:
        log.info("joined the loopback mesh meeting at %s", options.mesh_endpoint)
    return session


class ConnectionWatch:
    """Logs, once each, a session's loss of its hub (or router) and its return.

    Recovery itself is Zenoh's: a client whose hub went (restarted, a network
    blip, a transport the hub closed) keeps connecting to its endpoints, and
    on the new transport declares again every subscriber, queryable and
    liveliness token the session holds, so a service needs no restart; this
    only makes the outage visible (the log, :meth:`counters` in the service's
    status).  Peers of the mesh come and go with their processes: logged at
    debug level only.
    """

    def __init__(self, session: zenoh.Session) -> None:
        self._lock = threading.Lock()
        self.lost = 0
        self.restored = 0
        self._routers: set[str] = set()
        self._lost_at: float | None = None
        self._listener = session.info.declare_transport_events_listener(
            self._on_event, history=True
        )

    def _on_event(self, event: zenoh.TransportEvent) -> None:
        transport = event.transport
        if transport.whatami != zenoh.WhatAmI.ROUTER:
            log.debug("transport to %s %s: %s", transport.whatami, transport.zid, event.kind)
            return
        zid = str(transport.zid)
        with self._lock:
            if event.kind == zenoh.SampleKind.PUT:
                self._routers.add(zid)
                lost_at, self._lost_at = self._lost_at, None
                if lost_at is not None:
                    self.restored += 1
            else:
                self._routers.discard(zid)
                lost_at = None
                if not self._routers and self._lost_at is None:
                    self._lost_at = time.monotonic()
                    self.lost += 1
                    log.warning(
                        "lost the connection to the hub %s; reconnecting (subscriptions and "
                        "tokens are declared again on the new connection)",
                        zid,
                    )
        if event.kind == zenoh.SampleKind.PUT and lost_at is not None:
            log.warning(
                "connected to the hub %s again after %.2f s", zid, time.monotonic() - lost_at
            )

    def counters(self) -> dict[str, int]:
        """``hub_lost`` / ``hub_restored``: how often the connection went and came back."""
        with self._lock:
            return {"hub_lost": self.lost, "hub_restored": self.restored}

    def undeclare(self) -> None:
        self._listener.undeclare()


_watches: dict[str, ConnectionWatch] = {}
_watches_lock = threading.Lock()


def connection_counters(session: zenoh.Session) -> dict[str, int]:
    """The :class:`ConnectionWatch` counters of a session opened by :func:`open_session`."""
    with _watches_lock:
        watch = _watches.get(str(session.info.zid()))
    return {} if watch is None else watch.counters()


@contextmanager
def open_session(options: BusOptions) -> Iterator[zenoh.Session]:
    """A Zenoh session for ``options``, always closed on exit, its hub watched
    (:class:`ConnectionWatch`).

    Close matters: a session left open with a callback subscriber keeps the
    interpreter from exiting.  Zenoh's own logging follows ``RUST_LOG``.
    Raises :class:`BusError` when the session cannot open (e.g. a client
    whose hub did not answer within ``connect_timeout_s``).
    """
    session = open_unwatched_session(options)
    zid = str(session.info.zid())
    watch = ConnectionWatch(session)
    with _watches_lock:
        _watches[zid] = watch
    try:
        yield session
    finally:
        with _watches_lock:
            _watches.pop(zid, None)
        watch.undeclare()
        session.close()
