"""The secure profile: Zenoh user/password authentication and access control for antnav.

In the secure profile every service is a Zenoh ``client`` of one router, and
the router checks everything: who may join (user/password, Zenoh's
``transport/auth/usrpwd``) and what each one may do (Zenoh's
``access_control``, default *deny*).  Each service has its own user, named
after it (:data:`common.topics.SERVICE_NAMES`), plus an ``observer`` that may
only watch.  What each user may do, for one namespace and robot, is
:func:`service_rights` (:mod:`common.security_rights`); in short only the local
planner may put velocity commands and only the map server may put the map or its
updates, or answer map queries (see docs/security.md).  A fleet's profile
(``robots``) has one local planner user per robot, ``local_planner.NAME``, that may
command only its own robot.

:func:`write_secure_profile` writes a profile directory with fresh random
passwords::

    router.json5      the router's config: listen endpoint, dictionary, ACL
    passwords.txt     the router's credentials dictionary, ``user:password`` lines
    <user>.json5      one client config per user: endpoint, user and password

Every file is readable by its owner only.  ``antnav up --secure`` writes one
in a private temporary folder for the run; ``python -m common.security DIR``
writes one to keep (for services started by hand with ``--config
DIR/<service>.json5``, and ``python -m common.router --config DIR/router.json5``).

Zenoh (measured with eclipse-zenoh 1.10) enforces the ACL on the router, on
both sides of each message: *ingress* (what a client sends it) and *egress*
(what it forwards to a client).  A client without valid credentials cannot
open a session at all.  A declared publisher sends only once it has heard of
a subscriber, so every user that publishes may hear of subscribers
(``declare_subscriber`` egress) anywhere in the namespace; and an allow rule
on a declaration must *include* the declared key expression (``ns/**`` for a
subscriber on ``ns/**``), not merely intersect it.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from common.bus import CONNECT_RETRY, DEFAULT_HUB_ENDPOINT, KEEP_ALIVE_PER_LEASE, LEASE_MS
from common.security_rights import (
    OBSERVER,
    OPERATOR,
    USERS,
    Rights,
    access_control,
    acl_rules,
    profile_users,
    service_rights,
)
from common.topics import DEFAULT_NAMESPACE, DEFAULT_ROBOT, Topics

ROUTER_CONFIG = "router.json5"
DICTIONARY = "passwords.txt"
CONNECT_TIMEOUT_MS = 5000
"""How long a client of the profile waits for the router at start (it retries meanwhile)."""

_HEADER = (
    "// antnav secure profile: {what}, written by common/security.py.\n"
    "// Example credentials, random per profile: keep this file private (mode 0600)\n"
    "// and write a new profile (python -m common.security DIR) to replace them.\n"
)


def _secure_node(usrpwd: dict[str, str]) -> dict[str, object]:
    """What every node of the profile shares: no scouting at all, the bus's short lease,
    and its side of user/password authentication (``transport/auth/usrpwd``)."""
    return {
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {
            "link": {"tx": {"lease": LEASE_MS, "keep_alive": KEEP_ALIVE_PER_LEASE}},
            "auth": {"usrpwd": usrpwd},
        },
    }


def router_config(
    topics: Topics,
    endpoint: str,
    dictionary: Path,
    robots: Sequence[str] = (),
    planner_groups: Mapping[str, Sequence[str]] | None = None,
    planner_replicas: Sequence[str] = (),
) -> dict[str, object]:
    """The router's Zenoh config: listen on ``endpoint``, check users against ``dictionary``,
    enforce :func:`access_control` (of a fleet, with ``robots``)."""
    return {
        "mode": "router",
        "listen": {"endpoints": [endpoint]},
        "connect": {"endpoints": []},
        **_secure_node({"dictionary_file": str(dictionary)}),
        "access_control": access_control(topics, robots, planner_groups, planner_replicas),
    }


def client_config(user: str, password: str, endpoint: str) -> dict[str, object]:
    """A service's Zenoh config: a client of the router at ``endpoint``, as ``user``."""
    return {
        "mode": "client",
        "connect": {
            "endpoints": [endpoint],
            "timeout_ms": CONNECT_TIMEOUT_MS,
            "retry": CONNECT_RETRY,
        },
        "listen": {"endpoints": []},
        **_secure_node({"user": user, "password": password}),
    }


@dataclass(frozen=True)
class SecureProfile:
    """A written profile directory (see the module docstring for its files)."""

    directory: Path
    namespace: str
    robot: str
    endpoint: str
    users: tuple[str, ...] = USERS
    """Who may join (:func:`profile_users`: one local planner user per robot of a fleet)."""

    @property
    def topics(self) -> Topics:
        return Topics(self.namespace, self.robot)

    @property
    def router_config(self) -> Path:
        return self.directory / ROUTER_CONFIG

    @property
    def dictionary(self) -> Path:
        return self.directory / DICTIONARY

    def client_config(self, user: str) -> Path:
        """The config file of ``user`` (one of :attr:`users`)."""
        if user not in self.users:
            raise ValueError(f"no user {user!r} in the secure profile ({', '.join(self.users)})")
        return self.directory / f"{user}.json5"


def _write_private(path: Path, text: str) -> None:
    """Write ``text`` to ``path``, readable and writable by its owner only."""
    path.unlink(missing_ok=True)
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(descriptor, "w", encoding="utf-8") as file:
        file.write(text)


def _json5(what: str, config: Mapping[str, object]) -> str:
    return _HEADER.format(what=what) + json.dumps(config, indent=2) + "\n"


def write_secure_profile(
    directory: Path,
    namespace: str = DEFAULT_NAMESPACE,
    robot: str = DEFAULT_ROBOT,
    endpoint: str = DEFAULT_HUB_ENDPOINT,
    passwords: Mapping[str, str] | None = None,
    *,
    robots: Sequence[str] = (),
    planner_groups: Mapping[str, Sequence[str]] | None = None,
    planner_replicas: Sequence[str] = (),
) -> SecureProfile:
    """Write a profile for ``namespace``/``robot`` to ``directory`` (created, mode 0700).

    ``passwords`` (user → password) default to fresh random ones
    (:func:`secrets.token_urlsafe`).  ``endpoint`` is where the router
    listens and the clients connect (``--connect``/``--listen`` override it).
    ``robots`` makes it a fleet's profile (one local planner user per robot, every
    robot's keys; ``planner_groups``: users of processes hosting several robots, see
    :func:`service_rights`; ``planner_replicas``: one ``global_planner.NAME`` user per
    global planner replica).  Existing profile files in ``directory`` are replaced.
    """
    topics = Topics(namespace, robot)
    for name in robots:
        Topics(namespace, name)  # each robot name is a key segment (TopicError)
    users = profile_users(robots, planner_groups, planner_replicas)
    chosen = dict(passwords or {user: secrets.token_urlsafe(24) for user in users})
    if set(chosen) != set(users):
        raise ValueError(f"passwords must name exactly the users {', '.join(users)}")
    for user, password in chosen.items():
        if not password or ":" in password or any(ch.isspace() for ch in password):
            raise ValueError(f"the password of {user} must be non-empty, without ':' or spaces")
    directory.mkdir(mode=0o700, parents=True, exist_ok=True)
    directory.chmod(0o700)
    profile = SecureProfile(directory.resolve(), namespace, robot, endpoint, users)
    _write_private(profile.dictionary, "".join(f"{u}:{p}\n" for u, p in chosen.items()))
    config = router_config(
        topics, endpoint, profile.dictionary, robots, planner_groups, planner_replicas
    )
    _write_private(profile.router_config, _json5("the router", config))
    for user, password in chosen.items():
        _write_private(
            profile.client_config(user),
            _json5(f"user {user}", client_config(user, password, endpoint)),
        )
    return profile


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m common.security DIR``: write a profile and say how to use it."""
    parser = argparse.ArgumentParser(
        prog="python -m common.security",
        description="Write antnav's secure Zenoh profile (router config with user/password "
        "authentication and access control, one client config per service).",
        allow_abbrev=False,
    )
    parser.add_argument("directory", type=Path, help="folder to write the profile to")
    parser.add_argument("--namespace", default=DEFAULT_NAMESPACE, help="default %(default)s")
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="default %(default)s")
    parser.add_argument(
        "--robots",
        metavar="NAME,NAME,...",
        help="a fleet's profile: one local planner user local_planner.NAME per robot "
        "(instead of local_planner), every robot's keys",
    )
    parser.add_argument(
        "--endpoint", default=DEFAULT_HUB_ENDPOINT, help="router endpoint (default %(default)s)"
    )
    args = parser.parse_args(argv)
    robots = tuple(name.strip() for name in args.robots.split(",")) if args.robots else ()
    try:
        profile = write_secure_profile(
            args.directory, args.namespace, args.robot, args.endpoint, robots=robots
        )
    except (OSError, ValueError) as err:
        print(f"common.security: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {profile.directory}")
    print(f"  router: python -m common.router --config {profile.router_config}")
    bus = f"--namespace {profile.namespace}"
    for user in profile.users:
        if user in (OBSERVER, OPERATOR):
            continue
        service, _, robot = user.partition(".")
        config = profile.client_config(user)
        who = f"--robot {robot or profile.robot}" if service == "local_planner" or not robots \
            else ""  # fmt: skip
        print(f"  {user}: python -m services.{service} ... --config {config} {bus} {who}".rstrip())
    return 0


__all__ = [
    "OBSERVER",
    "OPERATOR",
    "USERS",
    "Rights",
    "SecureProfile",
    "access_control",
    "acl_rules",
    "client_config",
    "profile_users",
    "router_config",
    "service_rights",
    "write_secure_profile",
]


if __name__ == "__main__":
    sys.exit(main())
