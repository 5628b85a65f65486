"""Several "hosts" on one Linux machine: network namespaces joined through a router host.

:func:`star_network` builds a star: one *router* namespace in the middle and
one namespace per host around it, each joined to the router namespace by its
own veth pair on its own /30 of a random ``10.213.X.0/24``::

      host "planning" 10.213.X.2 ─── 10.213.X.1 ┐
      host "control"  10.213.X.6 ─── 10.213.X.5 ├ router namespace (IP forwarding off)
      host "world"    10.213.X.10 ── 10.213.X.9 ┘

A host has a route to its own link only, and the router namespace does not
forward IP packets, so a host can reach nothing but the router's address on
its link: whatever two hosts exchange, a process in the router namespace
relayed it — the model of machines that only share a Zenoh router.

Nothing is created in the caller's namespace (the veth pairs are made
directly inside the new namespaces), so the addresses cannot clash with the
machine's own networks and removing the namespaces removes every link.
Names: ``antnav-nt-<pid>-<token>-<host>`` for namespaces (the pid lets a
later run remove what a crashed run left, and only that), ``nt<token><h|r><i>``
(≤ 15 characters) for the interfaces.

What the tests on such a star share is here too: the router process
(:func:`start_router`), how a service joins it (:func:`client_args`), waiting on
processes (:func:`wait_until`), and what a host's sockets and the router's log
show (:func:`assert_reaches_only_the_router`, :func:`joined_addresses`).
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from antnav.launcher import ServiceProcess

PREFIX = "antnav-nt"
"""Every namespace this module creates is named ``antnav-nt-<pid>-...``."""
ROUTER = "router"
IP_TIMEOUT_S = 10.0
IFNAMSIZ = 15
IP_FORWARD = "/proc/sys/net/ipv4/ip_forward"
NETNS_DIR = Path("/run/netns")
"""Where ``ip netns add`` mounts each namespace (``/var/run`` is a link to ``/run``)."""
ROUTER_PORT = 7447
"""The router's port: every namespace has its own ports, so no free-port hunt is needed."""


class NetnsUnavailableError(RuntimeError):
    """Network namespaces cannot be made here (not root, no ``ip``, no CAP_SYS_ADMIN, ...)."""


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    """Run ``ip ARGS``; a failure raises with ip's own message."""
    done = subprocess.run(
        ["ip", *args], capture_output=True, text=True, timeout=IP_TIMEOUT_S, check=False
    )
    if check and done.returncode != 0:
        raise subprocess.CalledProcessError(
            done.returncode, done.args, done.stdout, f"ip {' '.join(args)}: {done.stderr.strip()}"
        )
    return done


def netns_unavailable_reason() -> str | None:
    """Why this process cannot create network namespaces, or None if it can (it tries)."""
    if not sys.platform.startswith("linux"):
        return "network namespaces are Linux only"
    if os.geteuid() != 0:
        return "needs root to create network namespaces (ip netns add)"
    if shutil.which("ip") is None:
        return "needs the ip command (iproute2)"
    probe = f"{PREFIX}-{os.getpid()}-{secrets.token_hex(2)}-probe"
    done = ip("netns", "add", probe, check=False)
    if done.returncode != 0:
        return f"ip netns add fails here (no CAP_SYS_ADMIN?): {done.stderr.strip()}"
    ip("netns", "del", probe, check=False)
    return None


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _kill_everything_in(netns: str) -> None:
    """SIGKILL every process still inside ``netns``."""
    done = ip("netns", "pids", netns, check=False)
    for pid in done.stdout.split():
        with contextlib.suppress(ProcessLookupError, ValueError):
            os.kill(int(pid), signal.SIGKILL)


def _delete_netns(netns: str) -> None:
    _kill_everything_in(netns)
    ip("netns", "del", netns, check=False)


def remove_stale_namespaces() -> list[str]:
    """Delete the namespaces (and the processes in them) of runs whose process is gone."""
    removed = []
    for line in ip("netns", "list", check=False).stdout.splitlines():
        name = line.split(" ", 1)[0]
        if not name.startswith(f"{PREFIX}-"):
            continue
        pid = name.removeprefix(f"{PREFIX}-").split("-", 1)[0]
        if pid.isdigit() and not _pid_alive(int(pid)):
            _delete_netns(name)
            removed.append(name)
    return removed


@dataclass(frozen=True)
class Host:
    """One namespace of the star: its name, its address and the router's on its link.

    The router namespace is a :class:`Host` too, with one address per link:
    ``address`` and ``router_address`` are then both its first link's.
    """

    name: str
    netns: str
    address: str
    """This host's IPv4 address."""
    router_address: str
    """The router's address as this host sees it (the far end of its veth pair)."""

    def exec_argv(self, argv: Sequence[str]) -> list[str]:
        """``argv`` run inside this host's namespace (``ip netns exec`` execs it in place)."""
        return ["ip", "netns", "exec", self.netns, *argv]

    def run(self, *argv: str) -> subprocess.CompletedProcess[str]:
        """Run a short command in this host's namespace, without raising."""
        return subprocess.run(
            self.exec_argv(argv), capture_output=True, text=True, timeout=IP_TIMEOUT_S, check=False
        )

    def holds(self, pid: int) -> bool:
        """Whether process ``pid`` runs in this host's network namespace."""
        return os.stat(f"/proc/{pid}/ns/net").st_ino == os.stat(NETNS_DIR / self.netns).st_ino


@dataclass
class StarNetwork:
    """The namespaces of one run and the processes started in them."""

    token: str
    subnet: str
    router: Host
    hosts: dict[str, Host]
    processes: list[ServiceProcess] = field(default_factory=list)

    def start(self, host: Host, name: str, argv: Sequence[str], log_path: Path) -> ServiceProcess:
        """Start ``argv`` in ``host``'s namespace; stopped by :meth:`remove` at the latest."""
        process = ServiceProcess(name, host.exec_argv(argv), log_path)
        self.processes.append(process)
        process.start()
        return process

    def remove(self) -> None:
        """Stop every process (SIGTERM, then SIGKILL), then delete every namespace."""
        for process in reversed(self.processes):
            with contextlib.suppress(Exception):
                process.stop()
        for host in (*self.hosts.values(), self.router):
            _delete_netns(host.netns)


def _netns_name(token: str, host: str) -> str:
    return f"{PREFIX}-{os.getpid()}-{token}-{host}"


def _create(network: StarNetwork, host_names: Sequence[str]) -> None:
    router = network.router
    ip("netns", "add", router.netns)
    ip("-n", router.netns, "link", "set", "lo", "up")
    # A fresh namespace forwards nothing; say so anyway, it is what the star relies on.
    forwarding = router.run("sh", "-c", f"echo 0 > {IP_FORWARD}")
    if forwarding.returncode != 0:
        raise RuntimeError(f"cannot turn IP forwarding off: {forwarding.stderr.strip()}")
    for index, name in enumerate(host_names):
        host = network.hosts[name]
        router_end, host_end = f"nt{network.token}r{index}", f"nt{network.token}h{index}"
        assert max(len(router_end), len(host_end)) <= IFNAMSIZ
        ip("netns", "add", host.netns)
        ip("-n", host.netns, "link", "set", "lo", "up")
        ip(
            *("link", "add", router_end, "netns", router.netns, "type", "veth"),
            *("peer", "name", host_end, "netns", host.netns),
        )
        ip("-n", router.netns, "addr", "add", f"{host.router_address}/30", "dev", router_end)
        ip("-n", host.netns, "addr", "add", f"{host.address}/30", "dev", host_end)
        ip("-n", router.netns, "link", "set", router_end, "up")
        ip("-n", host.netns, "link", "set", host_end, "up")


@contextlib.contextmanager
def star_network_or_skip(host_names: Sequence[str]) -> Iterator[StarNetwork]:
    """:func:`star_network`, or the calling test skipped with the reason it cannot be made."""
    try:
        with star_network(host_names) as created:
            yield created
    except NetnsUnavailableError as err:
        pytest.skip(str(err))


@contextlib.contextmanager
def star_network(host_names: Sequence[str]) -> Iterator[StarNetwork]:
    """A router namespace and one namespace per name in ``host_names`` (at most 63),
    each joined to the router's by a veth pair; everything is removed on exit,
    also when creating it fails half-way.  Raises :class:`NetnsUnavailableError`
    when namespaces cannot be made here."""
    reason = netns_unavailable_reason()
    if reason is not None:
        raise NetnsUnavailableError(reason)
    remove_stale_namespaces()
    token = secrets.token_hex(2)
    octet = secrets.randbelow(256)
    subnet = f"10.213.{octet}.0/24"
    hosts = {
        name: Host(
            name,
            _netns_name(token, name),
            address=f"10.213.{octet}.{4 * index + 2}",
            router_address=f"10.213.{octet}.{4 * index + 1}",
        )
        for index, name in enumerate(host_names)
    }
    first = next(iter(hosts.values()))
    router = Host(ROUTER, _netns_name(token, ROUTER), first.router_address, first.router_address)
    network = StarNetwork(token, subnet, router, hosts)
    try:
        _create(network, host_names)
        yield network
    finally:
        network.remove()


# --- what the sockets of a namespace show ----------------------------------------------

TCP_ESTABLISHED = "01"
TCP_LISTEN = "0A"


def _address(hex_address: str) -> tuple[str, int]:
    """``0100007F:1D1F`` → ``("127.0.0.1", 7447)`` (/proc/net/tcp is little-endian)."""
    host, port = hex_address.split(":")
    octets = [str(int(host[i : i + 2], 16)) for i in range(6, -1, -2)]
    return ".".join(octets), int(port, 16)


@dataclass(frozen=True)
class TcpSocket:
    local: tuple[str, int]
    remote: tuple[str, int]
    state: str


def tcp_sockets(pid: int) -> list[TcpSocket]:
    """The IPv4 TCP sockets of the network namespace ``pid`` is in (``/proc/PID/net/tcp``)."""
    with open(f"/proc/{pid}/net/tcp") as table:
        next(table)
        rows = [line.split() for line in table]
    return [TcpSocket(_address(row[1]), _address(row[2]), row[3]) for row in rows]


def established_remotes(pid: int) -> set[tuple[str, int]]:
    """Where the established TCP connections of ``pid``'s namespace lead (loopback aside)."""
    return {
        s.remote
        for s in tcp_sockets(pid)
        if s.state == TCP_ESTABLISHED and not s.remote[0].startswith("127.")
    }


def listening(pid: int, port: int) -> bool:
    """Whether something in ``pid``'s namespace listens on TCP ``port``."""
    return any(s.state == TCP_LISTEN and s.local[1] == port for s in tcp_sockets(pid))


def wide_listeners(pid: int) -> list[TcpSocket]:
    """The TCP sockets of ``pid``'s namespace listening beyond its loopback."""
    return [s for s in tcp_sockets(pid) if s.state == TCP_LISTEN and s.local[0] != "127.0.0.1"]


def assert_reaches_only_the_router(host: Host, pid: int) -> None:
    """Every established connection of ``host`` (where ``pid`` runs) leads to the router,
    and nothing there listens beyond loopback, so no other host could connect to it."""
    remotes = established_remotes(pid)
    assert remotes == {(host.router_address, ROUTER_PORT)}, (
        f"{host.name} holds connections to {sorted(remotes)}, "
        f"not only to the router {host.router_address}:{ROUTER_PORT}"
    )
    wide = [s.local for s in wide_listeners(pid)]
    assert not wide, f"{host.name} listens beyond its loopback on {wide}"


# --- the processes of a run: the router, the services, waiting on them ------------------


def client_args(host: Host, namespace: str) -> list[str]:
    """How a service on ``host`` joins the bus: a client of the router, nothing else."""
    return [
        *("--mode", "client"),
        *("--connect", f"tcp/{host.router_address}:{ROUTER_PORT}"),
        *("--namespace", namespace),
    ]


def log_text(process: ServiceProcess) -> str:
    """Everything ``process`` has logged so far."""
    return process.log_path.read_text(errors="replace")


def tails(processes: Sequence[ServiceProcess]) -> str:
    """The last lines of each process's log and its exit code, for a failure message."""
    return "\n".join(f"  {p.name} (exit {p.exit_code()}): {p.log_tail(8)}" for p in processes)


def wait_until(
    condition: Callable[[], bool],
    what: str,
    watched: Sequence[ServiceProcess],
    timeout_s: float,
) -> None:
    """Until ``condition()`` holds, failing early if a watched process exits."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        dead = [p for p in watched if not p.running()]
        assert not dead, f"{dead[0].name} exited while waiting for {what}:\n{tails(watched)}"
        assert time.monotonic() < deadline, f"no {what} after {timeout_s:g} s:\n{tails(watched)}"
        time.sleep(0.05)


def start_router(network: StarNetwork, log_path: Path, timeout_s: float) -> ServiceProcess:
    """``python -m common.router`` in the router namespace on every address, once it listens
    on :data:`ROUTER_PORT` and routes."""
    router = network.start(
        network.router,
        "router",
        [sys.executable, "-m", "common.router", "--listen", f"tcp/0.0.0.0:{ROUTER_PORT}"],
        log_path,
    )
    assert router.pid is not None
    router_pid = router.pid
    wait_until(
        lambda: listening(router_pid, ROUTER_PORT) and "routing as" in log_text(router),
        "router listening",
        [router],
        timeout_s,
    )
    return router


def joined_addresses(router: ServiceProcess) -> list[str]:
    """The address of each client the router's log says joined, sorted."""
    return sorted(re.findall(r"client \w+ joined from tcp/([\d.]+):", log_text(router)))
