"""Liveliness: a service's tokens (:class:`Presence`), who holds them (:class:`TokenHolders`,
the trust rule of the control path) and waiting for services (:func:`wait_for_services`)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable

import zenoh

from common.bus.errors import ServicesNotReadyError
from common.topics import Topics, validate_segment


class Presence:
    """A service's liveliness: ``{ns}/alive/{service}`` and ``{ns}/alive/{service}/{zid}``.

    The first says the service runs (what :func:`wait_for_services` and the
    ACLs know); the second, declared first, names the session that runs it, so
    receivers accept control messages only from the token's holder
    (:class:`TokenHolders`).  The tokens live while this object does (zenoh-python
    undeclares a token when it is garbage-collected): hold it, best as
    ``with declare_alive(...):``.
    """

    def __init__(self, session: zenoh.Session, topics: Topics, service: str) -> None:
        liveliness = session.liveliness()
        self.zid = str(session.info.zid())
        self._tokens = [
            liveliness.declare_token(topics.holder(service, self.zid)),
            liveliness.declare_token(topics.alive(service)),
        ]

    def undeclare(self) -> None:
        for token in reversed(self._tokens):
            token.undeclare()
        self._tokens.clear()

    def __enter__(self) -> Presence:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.undeclare()


def declare_alive(session: zenoh.Session, topics: Topics, service: str) -> Presence:
    """Announce ``service`` as running (:class:`Presence`).

    Declare it after the service's subscribers and queryables: a process that
    sees the token can then rely on them.
    """
    return Presence(session, topics, service)


def sender_of(sample: zenoh.Sample) -> str | None:
    """The Zenoh id of the session that published ``sample`` (None when it did not say).

    Every :class:`Publisher` stamps its source info; a bare ``session.put`` does not.
    """
    info = sample.source_info
    return None if info is None else str(info.source_id.zid)


class TokenHolders:
    """The sessions that hold ``service``'s liveliness token now (``{ns}/alive/{service}/*``).

    :meth:`sent` tells whether a sample came from one of them: the trust rule
    of the control path (issue 9) — odometry only from the simulator, commands
    and navigation status only from the robot's local planner, the map only
    from the map server.  Not a security boundary (a session can forge source
    info; the secure profile's ACLs are that), but no stray message from
    another program or deployment can steer, end or freeze a mission.
    ``on_change(holders)`` runs on each change, on a Zenoh thread.

    ``departed_grace_s`` (for observers, never on the control path): a session whose
    token went less than that long ago still counts as a sender.  A service's last
    status goes out before its token does, but the token's removal travels as control
    traffic and may overtake it.
    """

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        service: str,
        on_change: Callable[[frozenset[str]], None] | None = None,
        *,
        departed_grace_s: float = 0.0,
    ) -> None:
        self.service = service
        self._prefix = topics.alive(service) + "/"
        self._lock = threading.Condition()
        self._zids: frozenset[str] = frozenset()
        self._grace_s = departed_grace_s
        self._departed: dict[str, float] = {}
        """Session → when its token went (monotonic s)."""
        self._listeners: list[Callable[[frozenset[str]], None]] = (
            [on_change] if on_change is not None else []
        )
        self._subscriber = session.liveliness().declare_subscriber(
            self._prefix + "*", self._on_token, history=True
        )

    def _on_token(self, sample: zenoh.Sample) -> None:
        zid = str(sample.key_expr).removeprefix(self._prefix)
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._zids = self._zids | {zid}
                self._departed.pop(zid, None)
            else:
                self._zids = self._zids - {zid}
                if self._grace_s > 0.0:
                    self._departed[zid] = time.monotonic()
            zids = self._zids
            self._lock.notify_all()
            listeners = list(self._listeners)
        for listener in listeners:
            listener(zids)

    def add_listener(self, listener: Callable[[frozenset[str]], None]) -> None:
        """Also call ``listener(holders)`` on every change (on a Zenoh thread)."""
        with self._lock:
            self._listeners.append(listener)

    def remove_listener(self, listener: Callable[[frozenset[str]], None]) -> None:
        """No longer call ``listener`` (a subscriber that went)."""
        with self._lock:
            if listener in self._listeners:
                self._listeners.remove(listener)

    @property
    def zids(self) -> frozenset[str]:
        with self._lock:
            return self._zids

    def sent(self, sample: zenoh.Sample) -> bool:
        """Whether ``sample`` was published by a holder of the token."""
        zid = sender_of(sample)
        if zid is None:
            return False
        with self._lock:
            if zid in self._zids:
                return True
            went = self._departed.get(zid)
        return went is not None and time.monotonic() - went <= self._grace_s

    def replied(self, reply: zenoh.Reply, grace_s: float = 0.0) -> bool:
        """Whether ``reply`` (to a query) came from a holder of the token; with
        ``grace_s``, a replier whose token is not known yet is waited for that long (a
        token and a reply travel apart: on a loaded machine the reply can come first)."""
        replier = reply.replier_id
        if replier is None:
            return False
        zid = str(replier.zid)
        with self._lock:
            return self._lock.wait_for(lambda: zid in self._zids, timeout=grace_s)

    def wait(self, timeout_s: float) -> bool:
        """Until some session holds the token (True), or ``timeout_s`` passed (False)."""
        with self._lock:
            return self._lock.wait_for(lambda: bool(self._zids), timeout=timeout_s)

    def undeclare(self) -> None:
        self._subscriber.undeclare()


class TokenHoldersByKey:
    """The sender check of a wildcard key whose samples name their service in the key
    (the fleet's plans by tile, ``{ns}/@near/X/Y/NAME``): a sample counts as sent when
    the session that published it holds the token of the service its key names.  It
    stands in for a :class:`TokenHolders` wherever one is asked for the sender."""

    def __init__(
        self,
        holders: dict[str, TokenHolders],
        service_of_key: Callable[[str], str | None],
        service: str,
    ) -> None:
        self.service = service
        self._holders = holders
        self._service_of_key = service_of_key

    def sent(self, sample: zenoh.Sample) -> bool:
        holders = self._holders.get(self._service_of_key(str(sample.key_expr)) or "")
        return holders is not None and holders.sent(sample)

    def add_listener(self, listener: Callable[[frozenset[str]], None]) -> None:
        for holders in self._holders.values():
            holders.add_listener(listener)

    def remove_listener(self, listener: Callable[[frozenset[str]], None]) -> None:
        for holders in self._holders.values():
            holders.remove_listener(listener)


def wait_for_services(
    session: zenoh.Session, topics: Topics, names: Iterable[str], timeout_s: float
) -> None:
    """Return once every service in ``names`` has a liveliness token, or raise
    :class:`ServicesNotReadyError` naming the missing ones after ``timeout_s``.

    One liveliness subscriber with ``history=True``: Zenoh first reports the
    tokens that already exist (what a liveliness ``get`` would return), then
    every change, with no gap between the two, so no polling.
    """
    wanted = {validate_segment(name, "service name") for name in names}
    alive: set[str] = set()
    changed = threading.Condition()

    def on_token(sample: zenoh.Sample) -> None:
        service = topics.service_of(str(sample.key_expr))
        if service is None:
            return
        with changed:
            if sample.kind == zenoh.SampleKind.PUT:
                alive.add(service)
            else:
                alive.discard(service)
            changed.notify_all()

    subscriber = session.liveliness().declare_subscriber(topics.all_alive, on_token, history=True)
    try:
        with changed:
            ready = changed.wait_for(lambda: wanted <= alive, timeout=timeout_s)
            seen = sorted(alive)
    finally:
        subscriber.undeclare()
    if not ready:
        raise ServicesNotReadyError(sorted(wanted - set(seen)), seen, timeout_s)
