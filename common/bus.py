"""The one place that builds Zenoh configurations and sessions for antnav's processes.

Topology (measured with eclipse-zenoh 1.10; the tests check the working ones):

- The **loopback mesh** is the default of a process given none of
  ``--connect``, ``--listen``, ``--mode``, ``--config``: a ``peer`` with gossip
  on and multicast scouting off.  The first process to bind the *meeting
  endpoint* (``--mesh ENDPOINT``, else ``$ANTNAV_MESH``, else
  :data:`DEFAULT_MESH_ENDPOINT`) listens there and is the meeting point; every
  other one listens on a free loopback port and connects to the meeting
  endpoint, retrying (:data:`CONNECT_RETRY`) until a meeting point appears.
  Gossip then tells the peers each other's locators and they form a full
  mesh, so the services can be started by hand, in any order, with no hub
  and no arguments.  When two processes race for the meeting endpoint, the one
  whose listener fails joins instead.  Once meshed the peers no longer need
  the meeting point: it may exit (e.g. the simulator with ``--until-done``).
- A **hub** session in ``router`` mode listens on one loopback TCP port; every
  service is a ``client`` of it.  The hub routes between its clients, so data
  flows as soon as a client's ``zenoh.open`` returns.  ``antnav up`` (the
  launcher) opens the hub itself (:func:`open_local_hub`), so no ``zenohd`` is
  needed; in ``compose.yaml`` a ``zenohd`` router plays the hub.
- Peers do *not* forward for each other: two ``peer`` sessions connected only
  to a third peer (or, not listening themselves, to a router) exchanged
  nothing in 3 s.  Peers work when each one also listens
  (``tcp/127.0.0.1:0``) and gossip scouting tells them each other's locators,
  so they form a full mesh a few tens of milliseconds after opening; use
  ``--mode peer`` for that.
- Multicast scouting is always off in the default configuration: nothing
  listens beyond 127.0.0.1 and concurrent runs (different ports and
  namespaces) never find each other.

Liveliness: each session announces a link lease of :data:`LEASE_MS` with
:data:`KEEP_ALIVE_PER_LEASE` keep-alives per lease (``transport/link/tx/lease``,
``transport/link/tx/keep_alive``).  The lease that counts is the one the
*frozen* process announced, so every process needs it: a SIGSTOPped service's
token disappears after ≈ 1.0 s, a SIGKILLed one's within milliseconds (its
socket closes).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import re
import secrets
import signal
import socket
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Generic, Literal, TypeVar, get_args

import msgspec
import zenoh

from common.messages import MessageError, decode, encode
from common.qos import Qos, hub_qos_overrides, qos_of, transport_overrides
from common.topics import (
    DEFAULT_NAMESPACE,
    DEFAULT_ROBOT,
    Topics,
    topic_name_for_type,
    validate_segment,
)

log = logging.getLogger("antnav.bus")

Mode = Literal["peer", "client", "router"]
MODES: tuple[str, ...] = get_args(Mode)

LOOPBACK = "127.0.0.1"
DEFAULT_HUB_PORT = 7447
DEFAULT_HUB_ENDPOINT = f"tcp/{LOOPBACK}:{DEFAULT_HUB_PORT}"
"""Where a client (or ``--mode peer``) connects when given no ``--connect``: a hub here."""
DEFAULT_MESH_ENDPOINT = DEFAULT_HUB_ENDPOINT
"""Where the loopback mesh meets when neither ``--mesh`` nor ``$ANTNAV_MESH`` says."""
MESH_ENV = "ANTNAV_MESH"
"""Environment variable naming the mesh's meeting endpoint (``--mesh`` overrides it)."""
ANY_LOOPBACK_PORT = f"tcp/{LOOPBACK}:0"
"""What a peer listens on when given no ``--listen``: a free loopback port."""

LEASE_MS = 1000
"""Link lease announced to other Zenoh nodes: a frozen process is declared gone after this."""
KEEP_ALIVE_PER_LEASE = 4
"""Keep-alive messages per lease (one every 250 ms when there is no other traffic)."""
CONNECT_RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}
"""How often a client retries its hub while ``connect_timeout_s`` runs, and a mesh
peer its meeting point (for as long as it runs)."""

WARNING_PERIOD_S = 1.0
SENDER_GRACE_S = 1.0
"""How long a message from a session whose token is not known yet waits for it."""
PARKED_MAX = 64
"""At most this many such messages wait per subscriber; more are refused at once."""
"""At most one warning per key per this period about rejected payloads."""

_ENDPOINT = re.compile(r"^[a-z][a-z0-9+-]*/\S+$")


class BusError(RuntimeError):
    """A Zenoh configuration or session that cannot be made (one-line reason)."""


class ServicesNotReadyError(BusError):
    """Some services announced no liveliness token before the timeout."""

    def __init__(self, missing: list[str], alive: list[str], timeout_s: float) -> None:
        self.missing = missing
        self.alive = alive
        super().__init__(
            f"services not alive after {timeout_s:g} s: {', '.join(missing)} "
            f"(alive: {', '.join(alive) or 'none'})"
        )


def _zenoh_reason(err: BaseException) -> str:
    """A Zenoh error without its Rust source locations, on one line."""
    text = re.sub(r"\s+at\s+\S+\.rs:\d+\.?", "", str(err))
    return " ".join(text.split())


# --- options ---------------------------------------------------------------------


@dataclass(frozen=True)
class BusOptions:
    """How a process joins the bus: where to connect and listen, and its key namespace.

    With none of ``connect``, ``listen``, ``config_file``, ``mode`` the process
    joins the loopback mesh that meets at ``mesh`` (None:
    :data:`DEFAULT_MESH_ENDPOINT`; see :attr:`is_mesh`).  Otherwise ``mode``
    None means ``client`` — or, with ``config_file``, whatever the file says;
    ``mesh`` must then be None.
    """

    namespace: str = DEFAULT_NAMESPACE
    robot: str = DEFAULT_ROBOT
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: str | None = None
    mode: Mode | None = None
    connect_timeout_s: float = 5.0
    """How long a client waits for its hub at start (it retries meanwhile)."""
    mesh: str | None = None
    """The loopback mesh's meeting endpoint (only without the options above)."""

    def __post_init__(self) -> None:
        Topics(self.namespace, self.robot)  # validates both
        object.__setattr__(self, "connect", tuple(self.connect))
        object.__setattr__(self, "listen", tuple(self.listen))
        if self.mesh is not None and not self._no_explicit_topology():
            raise BusError(
                "--mesh joins the default loopback mesh; it cannot be combined with "
                "--connect, --listen, --mode or --config"
            )
        for endpoint in (*self.connect, *self.listen, *((self.mesh,) if self.mesh else ())):
            if not _ENDPOINT.match(endpoint):
                raise BusError(
                    f"endpoint {endpoint!r} is not of the form <protocol>/<address>, "
                    f"e.g. {DEFAULT_HUB_ENDPOINT}"
                )
        if self.mode is not None and self.mode not in MODES:
            raise BusError(f"mode {self.mode!r} is not one of {', '.join(MODES)}")
        if self.connect_timeout_s < 0:
            raise BusError("connect timeout must be non-negative")

    def _no_explicit_topology(self) -> bool:
        return not (self.connect or self.listen or self.config_file is not None or self.mode)

    @property
    def is_mesh(self) -> bool:
        """Whether these options join the loopback mesh (no explicit topology given)."""
        return self._no_explicit_topology()

    @property
    def mesh_endpoint(self) -> str:
        """The mesh's meeting endpoint (meaningful when :attr:`is_mesh`)."""
        return self.mesh or DEFAULT_MESH_ENDPOINT

    @property
    def topics(self) -> Topics:
        return Topics(self.namespace, self.robot)


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--mesh``, ``--connect``, ``--listen``, ``--config``, ``--mode``, ``--namespace``,
    ``--robot``, ``--connect-timeout``."""
    group = parser.add_argument_group(
        "Zenoh bus",
        "With none of --connect, --listen, --mode, --config the process joins the loopback "
        "mesh: the first one to bind the meeting endpoint listens there, the others "
        "connect to it and to each other (start the services in any order).",
    )
    group.add_argument(
        "--mesh",
        metavar="ENDPOINT",
        help=f"meeting endpoint of the loopback mesh (default ${MESH_ENV} if set, "
        f"else {DEFAULT_MESH_ENDPOINT})",
    )
    group.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, repeatable (makes the process a client, or "
        f"with --mode peer a peer; default {DEFAULT_HUB_ENDPOINT})",
    )
    group.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable (peer mode; default {ANY_LOOPBACK_PORT})",
    )
    group.add_argument(
        "--config",
        metavar="FILE.json5",
        help="Zenoh JSON5 config file; --mode/--connect/--listen override its sections",
    )
    group.add_argument(
        "--mode",
        choices=("client", "peer"),
        help="Zenoh mode (default: client with --connect, the config file's with --config)",
    )
    group.add_argument(
        "--namespace", default=DEFAULT_NAMESPACE, help="key prefix (default %(default)s)"
    )
    group.add_argument("--robot", default=DEFAULT_ROBOT, help="robot name (default %(default)s)")
    group.add_argument(
        "--connect-timeout",
        type=float,
        default=5.0,
        metavar="SECONDS",
        help="how long a client waits for its hub at start (default %(default)s)",
    )


def mesh_from_args(args: argparse.Namespace) -> str | None:
    """``--mesh``, else ``$ANTNAV_MESH`` when no explicit topology is given, else None.

    The environment variable only picks the meeting endpoint of a process that
    joins the mesh anyway: a ``--connect`` service ignores it.
    """
    if args.mesh is not None:
        return str(args.mesh)
    explicit = args.connect or args.listen or args.config is not None or args.mode
    return None if explicit else (os.environ.get(MESH_ENV) or None)


def options_from_args(args: argparse.Namespace) -> BusOptions:
    """The :class:`BusOptions` of arguments parsed with :func:`add_bus_arguments`."""
    return BusOptions(
        namespace=args.namespace,
        robot=args.robot,
        connect=tuple(args.connect),
        listen=tuple(args.listen),
        config_file=args.config,
        mode=args.mode,
        connect_timeout_s=args.connect_timeout,
        mesh=mesh_from_args(args),
    )


# --- configuration and sessions ----------------------------------------------------


def _insert(config: zenoh.Config, key: str, value: object) -> None:
    try:
        config.insert_json5(key, json.dumps(value))
    except zenoh.ZError as err:
        raise BusError(f"Zenoh config {key} = {value!r}: {_zenoh_reason(err)}") from None


def make_config(options: BusOptions, *, meeting_point: bool = False) -> zenoh.Config:
    """The Zenoh configuration of ``options``.

    Mesh options (:attr:`BusOptions.is_mesh`): a peer with gossip on and
    multicast scouting off; with ``meeting_point`` it listens on the meeting
    endpoint and connects nowhere, else it listens on
    :data:`ANY_LOOPBACK_PORT` and connects to the meeting endpoint, retrying
    (:data:`CONNECT_RETRY`) in the background for as long as it runs.
    :func:`open_session` tries the first and falls back to the second.

    Without a config file: loopback only, explicit TCP endpoints, multicast
    scouting off, a short lease (:data:`LEASE_MS`).  A client connects to
    ``options.connect`` (default :data:`DEFAULT_HUB_ENDPOINT`) and listens on
    nothing; a peer also listens (default :data:`ANY_LOOPBACK_PORT`) with
    gossip on, so peers meeting at one endpoint connect to each other; a
    router (the hub) listens on ``options.listen`` (default the hub endpoint).

    With ``options.config_file``: the file as Zenoh reads it (Zenoh's own
    defaults for what it leaves out — including multicast scouting *on* and a
    10 s lease), then ``mode``, ``connect`` and ``listen`` replaced by the
    options that are given.
    """
    if options.config_file is not None:
        try:
            config = zenoh.Config.from_file(options.config_file)
        except zenoh.ZError as err:
            raise BusError(
                f"cannot read Zenoh config {options.config_file}: {_zenoh_reason(err)}"
            ) from None
        if options.mode is not None:
            _insert(config, "mode", options.mode)
        if options.connect:
            _insert(config, "connect/endpoints", list(options.connect))
        if options.listen:
            _insert(config, "listen/endpoints", list(options.listen))
        if options.mode == "router" and not json.loads(config.get_json("qos/network") or "null"):
            _insert(config, "qos/network", hub_qos_overrides())
        return config

    if options.is_mesh:
        return _mesh_config(options.mesh_endpoint, meeting_point)
    mode = options.mode or "client"
    config = _loopback_config(mode)
    if mode == "client":
        if options.listen:
            raise BusError("a client does not listen; use --mode peer to listen")
        connect = options.connect or (DEFAULT_HUB_ENDPOINT,)
        listen: tuple[str, ...] = ()
        _insert(config, "connect/timeout_ms", round(options.connect_timeout_s * 1000))
        _insert(config, "connect/retry", CONNECT_RETRY)
    elif mode == "peer":
        connect = options.connect or (DEFAULT_HUB_ENDPOINT,)
        listen = options.listen or (ANY_LOOPBACK_PORT,)
        _insert(config, "scouting/gossip/enabled", True)
    else:
        connect = options.connect
        listen = options.listen or (DEFAULT_HUB_ENDPOINT,)
        _insert(config, "qos/network", hub_qos_overrides())
    _insert(config, "connect/endpoints", list(connect))
    _insert(config, "listen/endpoints", list(listen))
    return config


def _loopback_config(mode: str) -> zenoh.Config:
    config = zenoh.Config()
    _insert(config, "mode", mode)
    _insert(config, "scouting/multicast/enabled", False)
    _insert(config, "transport/link/tx/lease", LEASE_MS)
    _insert(config, "transport/link/tx/keep_alive", KEEP_ALIVE_PER_LEASE)
    for key, value in transport_overrides().items():
        _insert(config, key, value)
    return config


def _mesh_config(endpoint: str, meeting_point: bool) -> zenoh.Config:
    config = _loopback_config("peer")
    _insert(config, "scouting/gossip/enabled", True)
    if meeting_point:
        _insert(config, "listen/endpoints", [endpoint])
        _insert(config, "listen/exit_on_failure", True)  # so a taken endpoint is an error
        _insert(config, "connect/endpoints", [])
    else:
        _insert(config, "listen/endpoints", [ANY_LOOPBACK_PORT])
        _insert(config, "connect/endpoints", [endpoint])
        _insert(config, "connect/exit_on_failure", False)  # no meeting point yet: keep trying
        _insert(config, "connect/timeout_ms", -1)
        _insert(config, "connect/retry", CONNECT_RETRY)
    return config


def describe(options: BusOptions) -> str:
    """One line saying how ``options`` joins the bus (for logs and errors)."""
    if options.config_file is not None:
        where = f"config {options.config_file}"
    elif options.is_mesh:
        where = f"loopback mesh meeting at {options.mesh_endpoint}"
    else:
        mode = options.mode or "client"
        parts = [mode]
        if options.connect or mode != "router":
            parts.append(f"connect {', '.join(options.connect or (DEFAULT_HUB_ENDPOINT,))}")
        if mode != "client":
            default_listen = ANY_LOOPBACK_PORT if mode == "peer" else DEFAULT_HUB_ENDPOINT
            parts.append(f"listen {', '.join(options.listen or (default_listen,))}")
        where = ", ".join(parts)
    return f"{where}; namespace {options.namespace}, robot {options.robot}"


_log_initialised = threading.Event()


def _open(options: BusOptions) -> zenoh.Session:
    if not _log_initialised.is_set():
        zenoh.try_init_log_from_env()
        _log_initialised.set()
    if options.is_mesh:
        # Be the meeting point if the endpoint is free; if its listener fails (taken,
        # or taken by a process that started at the same instant), join instead.
        try:
            session = zenoh.open(make_config(options, meeting_point=True))
        except zenoh.ZError as err:
            log.debug("not the mesh's meeting point: %s", _zenoh_reason(err))
        else:
            log.info("meeting point of the loopback mesh at %s", options.mesh_endpoint)
            return session
    try:
        session = zenoh.open(make_config(options))
    except zenoh.ZError as err:
        raise BusError(
            f"cannot open a Zenoh session ({describe(options)}): {_zenoh_reason(err)}"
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
    session = _open(options)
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


# --- shutdown ----------------------------------------------------------------------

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


# --- liveliness --------------------------------------------------------------------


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
    """

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        service: str,
        on_change: Callable[[frozenset[str]], None] | None = None,
    ) -> None:
        self.service = service
        self._prefix = topics.alive(service) + "/"
        self._lock = threading.Condition()
        self._zids: frozenset[str] = frozenset()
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
            else:
                self._zids = self._zids - {zid}
            zids = self._zids
            self._lock.notify_all()
            listeners = list(self._listeners)
        for listener in listeners:
            listener(zids)

    def add_listener(self, listener: Callable[[frozenset[str]], None]) -> None:
        """Also call ``listener(holders)`` on every change (on a Zenoh thread)."""
        with self._lock:
            self._listeners.append(listener)

    @property
    def zids(self) -> frozenset[str]:
        with self._lock:
            return self._zids

    def sent(self, sample: zenoh.Sample) -> bool:
        """Whether ``sample`` was published by a holder of the token."""
        zid = sender_of(sample)
        return zid is not None and zid in self.zids

    def replied(self, reply: zenoh.Reply) -> bool:
        """Whether ``reply`` (to a query) came from a holder of the token."""
        replier = reply.replier_id
        return replier is not None and str(replier.zid) in self.zids

    def wait(self, timeout_s: float) -> bool:
        """Until some session holds the token (True), or ``timeout_s`` passed (False)."""
        with self._lock:
            return self._lock.wait_for(lambda: bool(self._zids), timeout=timeout_s)

    def undeclare(self) -> None:
        self._subscriber.undeclare()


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


# --- typed publish / subscribe -------------------------------------------------------

M = TypeVar("M", bound=msgspec.Struct)


MALFORMED = "rejected"
"""Counter prefix of payloads that do not decode as the key's type (``rejected:<key>``)."""
FOREIGN = "foreign"
"""Counter prefix of messages from a session that may not send them (``foreign:<key>``)."""
IMPLAUSIBLE = "implausible"
"""Counter prefix of well-formed messages whose tick or stamp is out of any sane window."""


class UnusableMessageError(Exception):
    """Raised by a :class:`TypedSubscriber` handler for a message it will not use.

    Counted as ``<reason>:<key>`` (e.g. ``implausible:antnav/robot/odom``) and
    logged at most once a second per key; never fatal.
    """

    def __init__(self, reason: str, text: str) -> None:
        super().__init__(text)
        self.reason = reason


class BusCounters:
    """Thread-safe counts per key of what a process published and rejected.

    A service shares one instance between its publishers and subscribers and
    reports :meth:`as_status_counters` in its ``ServiceStatus``: ``published:<key>``,
    and one ``<reason>:<key>`` per rejection reason (:data:`MALFORMED`,
    :data:`FOREIGN`, :data:`IMPLAUSIBLE`, or a :class:`UnusableMessageError` reason).
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.published: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        """Malformed payloads per key."""
        self.refused: Counter[tuple[str, str]] = Counter()
        """Well-formed messages not used, per (reason, key)."""

    def add_published(self, key: str) -> None:
        with self._lock:
            self.published[key] += 1

    def add_rejected(self, key: str, reason: str = MALFORMED) -> None:
        with self._lock:
            if reason == MALFORMED:
                self.rejected[key] += 1
            else:
                self.refused[(reason, key)] += 1

    def refusals(self, reason: str) -> int:
        """How many messages were refused for ``reason``, over every key."""
        with self._lock:
            return sum(n for (why, _), n in self.refused.items() if why == reason)

    def as_status_counters(self) -> dict[str, int]:
        """``{"published:<key>": n, "rejected:<key>": n, "<reason>:<key>": n}``."""
        with self._lock:
            return {
                **{f"published:{key}": n for key, n in sorted(self.published.items())},
                **{f"{MALFORMED}:{key}": n for key, n in sorted(self.rejected.items())},
                **{f"{why}:{key}": n for (why, key), n in sorted(self.refused.items())},
            }


class Publisher(Generic[M]):
    """Publishes one message type on one key and counts what it sent.

    QoS comes from the key's traffic class (:mod:`common.qos`; by the message
    type, which names the topic): congestion control DROP for every class, so
    no subscriber, however slow, holds back the publisher or the hub.  Each put
    carries Zenoh source info — this publisher's id and a sequence number
    counting from 0 — by which a receiver tells who sent it
    (:class:`TokenHolders`) and a recorder counts what it missed.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        cls: type[M],
        *,
        counters: BusCounters | None = None,
        qos: Qos | None = None,
    ) -> None:
        self.key = key
        self.cls = cls
        self.published = 0
        self.qos = qos or qos_of(topic_name_for_type(cls))
        self._counters = counters
        self._lock = threading.Lock()
        self._publisher = session.declare_publisher(
            key,
            encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(cls.SCHEMA),  # type: ignore[attr-defined]
            congestion_control=self.qos.congestion_control,
            priority=self.qos.priority,
            express=self.qos.express,
        )
        self._id = self._publisher.id

    def publish(self, msg: M) -> None:
        """Encode (validating: :class:`MessageError` for e.g. a NaN) and put ``msg``."""
        if type(msg) is not self.cls:
            raise TypeError(f"{self.key} carries {self.cls.__name__}, not {type(msg).__name__}")
        payload = encode(msg)
        with self._lock:
            sequence = self.published
            self.published += 1
            self._publisher.put(payload, source_info=zenoh.SourceInfo(self._id, sequence))
        if self._counters is not None:
            self._counters.add_published(self.key)

    def undeclare(self) -> None:
        self._publisher.undeclare()

    def __enter__(self) -> Publisher[M]:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.undeclare()


class _RateLimitedWarnings:
    """At most one warning per key per period; says how many were held back."""

    def __init__(self, logger: logging.Logger, period_s: float) -> None:
        self._logger = logger
        self._period_s = period_s
        self._lock = threading.Lock()
        self._last: dict[str, float] = {}
        self._held: Counter[str] = Counter()

    def warn(self, key: str, text: str, *, exc_info: bool = False) -> None:
        now = time.monotonic()
        with self._lock:
            last = self._last.get(key)
            if last is not None and now - last < self._period_s:
                self._held[key] += 1
                return
            self._last[key] = now
            held = self._held.pop(key, 0)
        suffix = f" ({held} more since the last warning)" if held else ""
        self._logger.warning("%s%s", text, suffix, exc_info=exc_info)


class TypedSubscriber(Generic[M]):
    """Subscribes to ``key`` and calls ``handler`` with each decoded ``cls`` message.

    A payload that does not decode is counted in :attr:`rejected` (and in
    ``counters`` as ``rejected:<key>``); with ``senders``, a message from a
    session that does not hold the sender's liveliness token is counted as
    ``foreign:<key>`` and dropped; a handler that raises :class:`UnusableMessageError` is
    counted under its reason; one that raises anything else in :attr:`failed`.
    Each is logged at most once per second per key.  Nothing raises out of the
    Zenoh callback.  DELETE samples are ignored.  The handler runs on a Zenoh
    thread: hand work to the main loop through a queue if it is long or not
    thread-safe.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        cls: type[M],
        handler: Callable[[M], object],
        *,
        counters: BusCounters | None = None,
        logger: logging.Logger = log,
        senders: TokenHolders | None = None,
    ) -> None:
        self.key = key
        self.cls = cls
        self.received = 0
        self.rejected = 0
        self.refused = 0
        self.failed = 0
        self._handler = handler
        self._counters = counters
        self._senders = senders
        self._lock = threading.Lock()
        self._parked: deque[tuple[float, str, str, M]] = deque()
        """(deadline, sender, key, message) of messages whose sender's token is not known yet."""
        self._expiry: threading.Timer | None = None
        self._warnings = _RateLimitedWarnings(logger, WARNING_PERIOD_S)
        if senders is not None:
            senders.add_listener(self._on_holders)
        self._subscriber = session.declare_subscriber(key, self._on_sample)

    def _refuse(self, key: str, reason: str, text: str) -> None:
        with self._lock:
            if reason == MALFORMED:
                self.rejected += 1
            else:
                self.refused += 1
        if self._counters is not None:
            self._counters.add_rejected(key, reason)
        self._warnings.warn(f"{reason}:{key}", text)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = self.key
        try:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            key = str(sample.key_expr)
            try:
                msg = decode(sample.payload.to_bytes(), self.cls)
            except MessageError as err:
                self._refuse(key, MALFORMED, f"rejected a payload on {key}: {err}")
                return
            if self._senders is not None and not self._senders.sent(sample):
                sender = sender_of(sample)
                if sender is None or not self._park(sender, key, msg):
                    self._refuse_foreign(key, sender)
                return
            self._deliver(msg)
        except UnusableMessageError as err:
            self._refuse(key, err.reason, f"ignored a message on {key}: {err}")
        except Exception as err:
            with self._lock:
                self.failed += 1
            self._warnings.warn(
                key, f"handler for {key} raised {type(err).__name__}: {err}", exc_info=True
            )

    def _deliver(self, msg: M) -> None:
        with self._lock:
            self.received += 1
        self._handler(msg)

    def _refuse_foreign(self, key: str, sender: str | None) -> None:
        assert self._senders is not None
        self._refuse(
            key,
            FOREIGN,
            f"ignored a message on {key} from {sender or 'an unnamed source'}: "
            f"only the {self._senders.service} may send it",
        )

    def _park(self, sender: str, key: str, msg: M) -> bool:
        """Hold a message whose sender's token may still be on its way (a token and the
        first message after it can overtake each other): delivered if the token comes
        within :data:`SENDER_GRACE_S`, else refused as foreign.  False when full."""
        now = time.monotonic()
        self._expire(now)
        with self._lock:
            if len(self._parked) >= PARKED_MAX:
                return False
            self._parked.append((now + SENDER_GRACE_S, sender, key, msg))
            if self._expiry is None or not self._expiry.is_alive():
                self._expiry = threading.Timer(SENDER_GRACE_S + 0.01, self._expire_later)
                self._expiry.daemon = True
                self._expiry.start()
        return True

    def _expire_later(self) -> None:
        """The timer's end: refuse what waited too long, and wait again for the rest."""
        self._expire(time.monotonic())
        with self._lock:
            self._expiry = None
            pending = bool(self._parked)
        if pending:
            with self._lock:
                self._expiry = threading.Timer(SENDER_GRACE_S / 2, self._expire_later)
                self._expiry.daemon = True
                self._expiry.start()

    def _expire(self, now: float) -> None:
        expired = []
        with self._lock:
            while self._parked and self._parked[0][0] <= now:
                expired.append(self._parked.popleft())
        for _, sender, key, _msg in expired:
            self._refuse_foreign(key, sender)

    def _on_holders(self, holders: frozenset[str]) -> None:
        """A token came or went: deliver what its holder sent before it was known."""
        self._expire(time.monotonic())
        with self._lock:
            ready = [item for item in self._parked if item[1] in holders]
            self._parked = deque(item for item in self._parked if item[1] not in holders)
        for _, _sender, key, msg in ready:
            try:
                self._deliver(msg)
            except UnusableMessageError as err:
                self._refuse(key, err.reason, f"ignored a message on {key}: {err}")
            except Exception as err:
                with self._lock:
                    self.failed += 1
                self._warnings.warn(key, f"handler for {key} raised {type(err).__name__}: {err}")

    def undeclare(self) -> None:
        self._subscriber.undeclare()
        with self._lock:
            expiry, self._expiry = self._expiry, None
        if expiry is not None:
            expiry.cancel()

    def __enter__(self) -> TypedSubscriber[M]:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.undeclare()


# --- isolated local buses (launcher and tests) ---------------------------------------


def free_tcp_port() -> int:
    """A TCP port free on 127.0.0.1 right now (another process may take it before you)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((LOOPBACK, 0))
        return int(sock.getsockname()[1])


def unique_namespace(prefix: str = "antnav-test") -> str:
    """A namespace no other run uses: ``<prefix>-<pid>-<random>``."""
    return f"{prefix}-{os.getpid()}-{secrets.token_hex(4)}"


@dataclass(frozen=True)
class LocalBus:
    """A loopback bus: a hub listening on ``port``, every other session a client of it."""

    port: int
    namespace: str = DEFAULT_NAMESPACE
    robot: str = DEFAULT_ROBOT

    @property
    def endpoint(self) -> str:
        return f"tcp/{LOOPBACK}:{self.port}"

    @property
    def topics(self) -> Topics:
        return Topics(self.namespace, self.robot)

    def hub_options(self, config_file: str | None = None) -> BusOptions:
        """The hub's options: a router on :attr:`endpoint`, with ``config_file``'s other
        settings when given (e.g. the secure profile's, :mod:`common.security`)."""
        return BusOptions(
            self.namespace,
            self.robot,
            listen=(self.endpoint,),
            config_file=config_file,
            mode="router",
        )

    def client_options(self) -> BusOptions:
        return BusOptions(self.namespace, self.robot, connect=(self.endpoint,), mode="client")

    def cli_args(self) -> list[str]:
        """The command-line arguments that make a service a client of this bus."""
        return ["--connect", self.endpoint, "--namespace", self.namespace, "--robot", self.robot]


@dataclass
class LocalHub:
    """An open hub: its bus (for the clients) and its own session (usable as a client's)."""

    bus: LocalBus
    session: zenoh.Session = field(repr=False)


@contextmanager
def open_local_hub(
    namespace: str = DEFAULT_NAMESPACE,
    robot: str = DEFAULT_ROBOT,
    port: int | None = None,
    attempts: int = 5,
    config_file: str | None = None,
) -> Iterator[LocalHub]:
    """Open a hub (router-mode session) on ``port``, or on a free port when None.

    With ``port`` None a port taken between :func:`free_tcp_port` and the
    bind is retried with another, up to ``attempts`` times.  ``config_file``
    (a Zenoh JSON5 file, e.g. the secure profile's ``router.json5``) supplies
    every other setting; its mode and listen endpoints are replaced.
    """
    last_error: BusError | None = None
    for _ in range(attempts if port is None else 1):
        bus = LocalBus(free_tcp_port() if port is None else port, namespace, robot)
        try:
            session = _open(bus.hub_options(config_file))
        except BusError as err:
            if "in use" not in str(err):
                raise
            last_error = err
            continue
        try:
            yield LocalHub(bus, session)
        finally:
            session.close()
        return
    assert last_error is not None
    raise last_error


__all__ = [
    "ANY_LOOPBACK_PORT",
    "DEFAULT_HUB_ENDPOINT",
    "DEFAULT_MESH_ENDPOINT",
    "FOREIGN",
    "IMPLAUSIBLE",
    "KEEP_ALIVE_PER_LEASE",
    "LEASE_MS",
    "MALFORMED",
    "MESH_ENV",
    "BusCounters",
    "BusError",
    "BusOptions",
    "ConnectionWatch",
    "LocalBus",
    "LocalHub",
    "Presence",
    "Publisher",
    "ServicesNotReadyError",
    "TokenHolders",
    "TypedSubscriber",
    "UnusableMessageError",
    "add_bus_arguments",
    "connection_counters",
    "declare_alive",
    "describe",
    "free_tcp_port",
    "install_signal_handlers",
    "make_config",
    "mesh_from_args",
    "open_local_hub",
    "open_session",
    "options_from_args",
    "sender_of",
    "shutdown_requested",
    "unique_namespace",
    "wait_for_services",
]
