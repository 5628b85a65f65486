"""Isolated local buses for the launcher and the tests: a hub on a free loopback port,
every other session a client of it, in a namespace no other run uses."""

from __future__ import annotations

import os
import secrets
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import zenoh

from common.bus.errors import BusError
from common.bus.options import LOOPBACK, BusOptions
from common.bus.session import open_unwatched_session
from common.topics import DEFAULT_NAMESPACE, DEFAULT_ROBOT, Topics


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
            session = open_unwatched_session(bus.hub_options(config_file))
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
