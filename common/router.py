"""`python -m common.router --listen tcp/0.0.0.0:7447`: a standalone Zenoh router for antnav.

The process a multi-machine deployment needs in the middle: a Zenoh session
in ``router`` mode (:func:`common.bus.make_config` — multicast scouting off, the
short :data:`common.bus.LEASE_MS` lease) that listens on ``--listen`` (default
:data:`common.bus.DEFAULT_HUB_ENDPOINT`, loopback only: say ``tcp/0.0.0.0:7447``
to serve other machines) and, with ``--connect``, joins other routers.  Every
service started with ``--connect tcp/<router-host>:7447`` is a client of it,
and the router forwards between its clients; it is the same router
``open_local_hub`` opens inside ``antnav up``, and plays the part ``zenohd``
(the ``eclipse/zenoh`` image) plays in ``compose.yaml``.

It routes every key, whatever the namespace, and holds no state of its own.
Once it has logged ``routing as <zid> (...)`` it logs each node that joins or
leaves, with its address (``client <zid> joined from tcp/10.0.0.2:41234``),
so its log shows who reaches the bus through it.  It runs until SIGINT/SIGTERM.

Exit status: 0 after SIGINT/SIGTERM, 1 when the session cannot open (e.g. the
listening port is taken), 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from collections.abc import Sequence

import zenoh

from common.bus import (
    DEFAULT_HUB_ENDPOINT,
    BusOptions,
    describe,
    install_signal_handlers,
    open_session,
)
from common.service_main import service_main

NAME = "router"

log = logging.getLogger("antnav.router")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--listen``, ``--connect`` and ``--config``."""
    parser.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable (default {DEFAULT_HUB_ENDPOINT}; "
        "tcp/0.0.0.0:7447 to serve other machines)",
    )
    parser.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="another router to connect to, repeatable (default none)",
    )
    parser.add_argument(
        "--config",
        metavar="FILE.json5",
        help="Zenoh JSON5 config file; its mode is forced to router, --listen/--connect "
        "override its sections",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m common.router",
        description="A Zenoh router the antnav services connect to as clients "
        "(--connect tcp/<this-host>:<port>).",
        allow_abbrev=False,
    )
    add_arguments(parser)
    return parser


def router_options(args: argparse.Namespace) -> BusOptions:
    """The router's :class:`BusOptions` (raises :class:`common.bus.BusError` for a bad endpoint)."""
    return BusOptions(
        mode="router",
        listen=tuple(args.listen),
        connect=tuple(args.connect),
        config_file=args.config,
    )


class NodeLog:
    """Logs every node that joins or leaves the router, with the address it came from."""

    def __init__(self, info: zenoh.SessionInfo) -> None:
        self._info = info
        self._lock = threading.Lock()
        self._kinds: dict[str, str] = {}

    def _kind_of(self, zid: str) -> str:
        """``client``, ``peer`` or ``router``: the transport a new link belongs to says."""
        for transport in self._info.transports():
            if str(transport.zid) == zid:
                return str(transport.whatami).lower()
        return "node"

    def on_link(self, event: zenoh.LinkEvent) -> None:
        zid = str(event.link.zid)
        if event.kind == zenoh.SampleKind.PUT:
            kind = self._kind_of(zid)
            with self._lock:
                self._kinds[zid] = kind
            log.info("%s %s joined from %s", kind, zid, event.link.dst)
        else:
            with self._lock:
                kind = self._kinds.pop(zid, "node")
            log.info("%s %s left (%s)", kind, zid, event.link.dst)


def serve(options: BusOptions, shutdown: threading.Event) -> int:
    """Route until ``shutdown`` is set; 0 (:class:`common.bus.BusError` if it cannot open)."""
    with open_session(options) as session:
        info = session.info
        # Link events are recent zenoh-python API: without them the router routes
        # just the same, it only logs less.  A node that joined and left again
        # before the listener was declared is not logged; one still there is.
        listener = None
        if hasattr(info, "declare_link_events_listener"):
            listener = info.declare_link_events_listener(NodeLog(info).on_link, history=True)
        log.info("routing as %s (%s)", info.zid(), describe(options).partition(";")[0])
        shutdown.wait()
        if listener is not None:
            listener.undeclare()
    log.info("stopped")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return service_main(
        NAME,
        argv,
        build_parser(),
        router_options,
        lambda _args, options: serve(options, install_signal_handlers()),
    )


if __name__ == "__main__":
    sys.exit(main())
