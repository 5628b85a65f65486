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
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Generic, Literal, TypeVar, get_args

import msgspec
import zenoh

from common.messages import MessageError, decode, encode
from common.topics import DEFAULT_NAMESPACE, DEFAULT_ROBOT, Topics, validate_segment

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
    _insert(config, "connect/endpoints", list(connect))
    _insert(config, "listen/endpoints", list(listen))
    return config


def _loopback_config(mode: str) -> zenoh.Config:
    config = zenoh.Config()
    _insert(config, "mode", mode)
    _insert(config, "scouting/multicast/enabled", False)
    _insert(config, "transport/link/tx/lease", LEASE_MS)
    _insert(config, "transport/link/tx/keep_alive", KEEP_ALIVE_PER_LEASE)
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


@contextmanager
def open_session(options: BusOptions) -> Iterator[zenoh.Session]:
    """A Zenoh session for ``options``, always closed on exit.

    Close matters: a session left open with a callback subscriber keeps the
    interpreter from exiting.  Zenoh's own logging follows ``RUST_LOG``.
    Raises :class:`BusError` when the session cannot open (e.g. a client
    whose hub did not answer within ``connect_timeout_s``).
    """
    session = _open(options)
    try:
        yield session
    finally:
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


def declare_alive(session: zenoh.Session, topics: Topics, service: str) -> zenoh.LivelinessToken:
    """Announce ``service`` as running (``{ns}/alive/{service}``).

    The token lives while the returned object does (zenoh-python undeclares a
    token when it is garbage-collected, unlike a callback subscriber, which
    runs until the session closes): hold it, best as ``with declare_alive(...):``.
    Declare it after the service's subscribers and queryables: a process that
    sees the token can then rely on them.
    """
    return session.liveliness().declare_token(topics.alive(service))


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


class BusCounters:
    """Thread-safe counts per key of what a process published and rejected.

    A service shares one instance between its publishers and subscribers and
    reports :meth:`as_status_counters` in its ``ServiceStatus``.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.published: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()

    def add_published(self, key: str) -> None:
        with self._lock:
            self.published[key] += 1

    def add_rejected(self, key: str) -> None:
        with self._lock:
            self.rejected[key] += 1

    def as_status_counters(self) -> dict[str, int]:
        """``{"published:<key>": n, "rejected:<key>": n}`` for a ServiceStatus."""
        with self._lock:
            return {
                **{f"published:{key}": n for key, n in sorted(self.published.items())},
                **{f"rejected:{key}": n for key, n in sorted(self.rejected.items())},
            }


class Publisher(Generic[M]):
    """Publishes one message type on one key and counts what it sent.

    Congestion control is BLOCK by default: a slow subscriber slows the
    publisher rather than losing messages, so recorded counts equal
    published counts.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        cls: type[M],
        *,
        counters: BusCounters | None = None,
        congestion_control: zenoh.CongestionControl = zenoh.CongestionControl.BLOCK,
    ) -> None:
        self.key = key
        self.cls = cls
        self.published = 0
        self._counters = counters
        self._lock = threading.Lock()
        self._publisher = session.declare_publisher(
            key,
            encoding=zenoh.Encoding.APPLICATION_JSON.with_schema(cls.SCHEMA),  # type: ignore[attr-defined]
            congestion_control=congestion_control,
        )

    def publish(self, msg: M) -> None:
        """Encode (validating: :class:`MessageError` for e.g. a NaN) and put ``msg``."""
        if type(msg) is not self.cls:
            raise TypeError(f"{self.key} carries {self.cls.__name__}, not {type(msg).__name__}")
        self._publisher.put(encode(msg))
        with self._lock:
            self.published += 1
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
    ``counters``) and logged, at most once per second per key; a handler that
    raises is counted in :attr:`failed` and logged the same way.  Nothing
    raises out of the Zenoh callback.  DELETE samples are ignored.  The
    handler runs on a Zenoh thread: hand work to the main loop through a
    queue if it is long or not thread-safe.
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
    ) -> None:
        self.key = key
        self.cls = cls
        self.received = 0
        self.rejected = 0
        self.failed = 0
        self._handler = handler
        self._counters = counters
        self._lock = threading.Lock()
        self._warnings = _RateLimitedWarnings(logger, WARNING_PERIOD_S)
        self._subscriber = session.declare_subscriber(key, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = self.key
        try:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            key = str(sample.key_expr)
            try:
                msg = decode(sample.payload.to_bytes(), self.cls)
            except MessageError as err:
                with self._lock:
                    self.rejected += 1
                if self._counters is not None:
                    self._counters.add_rejected(key)
                self._warnings.warn(key, f"rejected a payload on {key}: {err}")
                return
            with self._lock:
                self.received += 1
            self._handler(msg)
        except Exception as err:
            with self._lock:
                self.failed += 1
            self._warnings.warn(
                key, f"handler for {key} raised {type(err).__name__}: {err}", exc_info=True
            )

    def undeclare(self) -> None:
        self._subscriber.undeclare()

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
    "KEEP_ALIVE_PER_LEASE",
    "LEASE_MS",
    "MESH_ENV",
    "BusCounters",
    "BusError",
    "BusOptions",
    "LocalBus",
    "LocalHub",
    "Publisher",
    "ServicesNotReadyError",
    "TypedSubscriber",
    "add_bus_arguments",
    "declare_alive",
    "describe",
    "free_tcp_port",
    "install_signal_handlers",
    "make_config",
    "mesh_from_args",
    "open_local_hub",
    "open_session",
    "options_from_args",
    "shutdown_requested",
    "unique_namespace",
    "wait_for_services",
]
