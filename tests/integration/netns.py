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
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import signal
import subprocess
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from antnav.launcher import ServiceProcess

PREFIX = "antnav-nt"
"""Every namespace this module creates is named ``antnav-nt-<pid>-...``."""
ROUTER = "router"
IP_TIMEOUT_S = 10.0
IFNAMSIZ = 15
IP_FORWARD = "/proc/sys/net/ipv4/ip_forward"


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
