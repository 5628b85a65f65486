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

The package, one job per module: :mod:`~common.bus.options` (how a process
joins: :class:`BusOptions`, the shared arguments), :mod:`~common.bus.config`
(the Zenoh configuration), :mod:`~common.bus.session` (opening sessions, the
hub watched), :mod:`~common.bus.liveliness` (tokens, who holds them, waiting
for services), :mod:`~common.bus.publisher` and :mod:`~common.bus.subscriber`
(typed publish / subscribe), :mod:`~common.bus.counters` (what was published
and refused), :mod:`~common.bus.shutdown` (signals), :mod:`~common.bus.local_hub`
(isolated buses for the launcher and the tests).  Every name is importable
from ``common.bus`` itself.
"""

from __future__ import annotations

from common.bus.config import CONNECT_RETRY, KEEP_ALIVE_PER_LEASE, LEASE_MS, describe, make_config
from common.bus.counters import (
    FOREIGN,
    IMPLAUSIBLE,
    MALFORMED,
    BusCounters,
    UnusableMessageError,
)
from common.bus.errors import BusError, ServicesNotReadyError
from common.bus.liveliness import (
    Presence,
    TokenHolders,
    TokenHoldersByKey,
    declare_alive,
    sender_of,
    wait_for_services,
)
from common.bus.local_hub import LocalBus, LocalHub, free_tcp_port, open_local_hub, unique_namespace
from common.bus.options import (
    ANY_LOOPBACK_PORT,
    DEFAULT_HUB_ENDPOINT,
    DEFAULT_HUB_PORT,
    DEFAULT_MESH_ENDPOINT,
    LOOPBACK,
    MESH_ENV,
    MODES,
    BusOptions,
    Mode,
    add_bus_arguments,
    mesh_from_args,
    options_from_args,
)
from common.bus.publisher import Publisher
from common.bus.session import ConnectionWatch, connection_counters, open_session
from common.bus.shutdown import install_signal_handlers, shutdown_requested
from common.bus.subscriber import PARKED_MAX, SENDER_GRACE_S, WARNING_PERIOD_S, TypedSubscriber

__all__ = [
    "ANY_LOOPBACK_PORT",
    "CONNECT_RETRY",
    "DEFAULT_HUB_ENDPOINT",
    "DEFAULT_HUB_PORT",
    "DEFAULT_MESH_ENDPOINT",
    "FOREIGN",
    "IMPLAUSIBLE",
    "KEEP_ALIVE_PER_LEASE",
    "LEASE_MS",
    "LOOPBACK",
    "MALFORMED",
    "MESH_ENV",
    "MODES",
    "PARKED_MAX",
    "SENDER_GRACE_S",
    "WARNING_PERIOD_S",
    "BusCounters",
    "BusError",
    "BusOptions",
    "ConnectionWatch",
    "LocalBus",
    "LocalHub",
    "Mode",
    "Presence",
    "Publisher",
    "ServicesNotReadyError",
    "TokenHolders",
    "TokenHoldersByKey",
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
