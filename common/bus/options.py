"""How a process joins the bus: :class:`BusOptions`, the endpoints it defaults to, and
the command-line arguments every service shares (:func:`add_bus_arguments`)."""

from __future__ import annotations

import argparse
import os
import re
from dataclasses import dataclass
from typing import Literal, get_args

from common.bus.errors import BusError
from common.topics import DEFAULT_NAMESPACE, DEFAULT_ROBOT, Topics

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

_ENDPOINT = re.compile(r"^[a-z][a-z0-9+-]*/\S+$")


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
