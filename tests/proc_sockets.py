"""The inet sockets a process holds, read from ``/proc`` (for the listening-socket tests)."""

from __future__ import annotations

import os

LISTEN = "0A"
"""The TCP state ``LISTEN`` as ``/proc/net/tcp`` prints it."""
LOOPBACK_HEX = "0100007F"
"""127.0.0.1 as ``/proc/net/tcp`` prints it."""


def inet_sockets(pid: int | str = "self") -> set[tuple[str, str, str]]:
    """(protocol, local address hex, state hex) of every inet socket process ``pid`` has."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:[") : -1])
    found = set()
    for proto in ("tcp", "tcp6", "udp", "udp6"):
        with open(f"/proc/{pid}/net/{proto}") as table:
            next(table)
            for fields in map(str.split, table):
                if fields[9] in inodes:
                    found.add((proto, fields[1], fields[3]))
    return found
