"""The secure profile: Zenoh user/password authentication and access control for antnav.

In the secure profile every service is a Zenoh ``client`` of one router, and
the router checks everything: who may join (user/password, Zenoh's
``transport/auth/usrpwd``) and what each one may do (Zenoh's
``access_control``, default *deny*).  Each service has its own user, named
after it (:data:`common.topics.SERVICE_NAMES`), plus an ``observer`` that may
only watch.  What each user may do, for one namespace and robot, is
:func:`service_rights`; in short only the local planner may put velocity
commands and only the map server may put the map or its updates, or answer
map queries (see docs/security.md).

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
from common.topics import DEFAULT_NAMESPACE, DEFAULT_ROBOT, SERVICE_NAMES, Topics

OBSERVER = "observer"
"""A user that may watch everything in the namespace and change nothing."""
OPERATOR = "operator"
"""A user that may send and cancel goals (``antnav goal``) and follow how they end."""
USERS: tuple[str, ...] = (*SERVICE_NAMES, OBSERVER, OPERATOR)

ROUTER_CONFIG = "router.json5"
DICTIONARY = "passwords.txt"
CONNECT_TIMEOUT_MS = 5000
"""How long a client of the profile waits for the router at start (it retries meanwhile)."""

_HEADER = (
    "// antnav secure profile: {what}, written by common/security.py.\n"
    "// Example credentials, random per profile: keep this file private (mode 0600)\n"
    "// and write a new profile (python -m common.security DIR) to replace them.\n"
)


@dataclass(frozen=True)
class Rights:
    """What one user may do, as Zenoh key expressions (each right names its ACL messages)."""

    put: tuple[str, ...] = ()
    """Publish (``put`` ingress); with any, also hear of subscribers (``declare_subscriber``
    egress, on the whole namespace)."""
    subscribe: tuple[str, ...] = ()
    """Subscribe (``declare_subscriber`` ingress) and receive (``put`` egress)."""
    query: tuple[str, ...] = ()
    """Ask (``query`` ingress) and receive the answers (``reply`` egress)."""
    serve: tuple[str, ...] = ()
    """Answer queries: ``declare_queryable`` and ``reply`` ingress, ``query`` egress."""
    token: tuple[str, ...] = ()
    """Declare a liveliness token (``liveliness_token`` ingress)."""
    watch: tuple[str, ...] = ()
    """Watch liveliness tokens: ``declare_liveliness_subscriber`` ingress,
    ``liveliness_token`` egress."""


def service_rights(topics: Topics) -> dict[str, Rights]:
    """User → :class:`Rights`: what each service needs on ``topics``, and nothing more.

    Each service also puts its own ``ServiceStatus`` and declares its own
    liveliness token; the observer only subscribes, asks for the map and
    watches tokens.
    """

    def presence(service: str) -> tuple[str, str]:
        """A service's two tokens (:class:`common.bus.Presence`)."""
        return (topics.alive(service), f"{topics.alive(service)}/*")

    def holders(*services: str) -> tuple[str, ...]:
        """The tokens naming who runs ``services`` (:class:`common.bus.TokenHolders`)."""
        return tuple(f"{topics.alive(service)}/*" for service in services)

    return {
        "map_server": Rights(
            put=(topics.map, topics.map_updates, topics.status("map_server")),
            serve=(topics.map,),
            token=presence("map_server"),
        ),
        "global_planner": Rights(
            put=(topics.global_path, topics.status("global_planner")),
            subscribe=(topics.map, topics.map_updates),
            query=(topics.map,),
            serve=(topics.plan,),
            token=presence("global_planner"),
            watch=holders("map_server"),
        ),
        "local_planner": Rights(
            put=(
                topics.cmd_vel,
                topics.local_plan,
                topics.nav_status,
                topics.status("local_planner"),
            ),
            subscribe=(
                topics.map,
                topics.sensed,
                topics.odom,
                topics.clock,
                topics.goal,
                topics.goal_cancel,
            ),
            query=(topics.map, topics.plan),
            token=presence("local_planner"),
            watch=holders("simulator", "map_server", "global_planner"),
        ),
        "simulator": Rights(
            put=(
                topics.sensed,
                topics.ground_truth,
                topics.clock,
                topics.odom,
                topics.outcome,
                topics.goal,
                topics.status("simulator"),
            ),
            subscribe=(topics.cmd_vel, topics.nav_status, topics.goal),
            token=presence("simulator"),
            watch=holders("local_planner"),
        ),
        "recorder": Rights(
            put=(topics.status("recorder"),),
            subscribe=(topics.everything,),
            query=(topics.map,),
            token=presence("recorder"),
        ),
        OBSERVER: Rights(
            subscribe=(topics.everything,),
            query=(topics.map,),
            watch=(topics.all_alive,),
        ),
        OPERATOR: Rights(
            put=(topics.goal, topics.goal_cancel),
            subscribe=(topics.nav_status, topics.outcome),
            watch=holders("local_planner", "simulator"),
        ),
    }


def acl_rules(user: str, rights: Rights, namespace: str) -> list[dict[str, object]]:
    """Zenoh ``access_control.rules`` granting ``rights`` to ``user``: one ``allow`` rule
    per right and direction (rights without keys are left out)."""
    hear_subscribers = (f"{namespace}/**",) if rights.put else ()
    grants: list[tuple[str, list[str], str, tuple[str, ...]]] = [
        ("put", ["put"], "ingress", rights.put),
        ("hear-subscribers", ["declare_subscriber"], "egress", hear_subscribers),
        ("subscribe", ["declare_subscriber"], "ingress", rights.subscribe),
        ("receive", ["put"], "egress", rights.subscribe),
        ("query", ["query"], "ingress", rights.query),
        ("receive-replies", ["reply"], "egress", rights.query),
        ("serve", ["declare_queryable", "reply"], "ingress", rights.serve),
        ("receive-queries", ["query"], "egress", rights.serve),
        ("token", ["liveliness_token"], "ingress", rights.token),
        ("watch", ["declare_liveliness_subscriber"], "ingress", rights.watch),
        ("receive-tokens", ["liveliness_token"], "egress", rights.watch),
    ]
    return [
        {
            "id": f"{user}/{name}",
            "permission": "allow",
            "messages": messages,
            "flows": [flow],
            "key_exprs": list(keys),
        }
        for name, messages, flow, keys in grants
        if keys
    ]


def access_control(topics: Topics) -> dict[str, object]:
    """Zenoh's ``access_control`` section: deny by default, allow :func:`service_rights`.

    One subject per user (matched by its user name) and one policy tying it
    to its rules.
    """
    rules: list[dict[str, object]] = []
    policies: list[dict[str, object]] = []
    for user, rights in service_rights(topics).items():
        own = acl_rules(user, rights, topics.namespace)
        rules.extend(own)
        policies.append({"id": user, "rules": [r["id"] for r in own], "subjects": [user]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": user, "usernames": [user]} for user in USERS],
        "policies": policies,
    }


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


def router_config(topics: Topics, endpoint: str, dictionary: Path) -> dict[str, object]:
    """The router's Zenoh config: listen on ``endpoint``, check users against ``dictionary``,
    enforce :func:`access_control`."""
    return {
        "mode": "router",
        "listen": {"endpoints": [endpoint]},
        "connect": {"endpoints": []},
        **_secure_node({"dictionary_file": str(dictionary)}),
        "access_control": access_control(topics),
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
        """The config file of ``user`` (one of :data:`USERS`)."""
        if user not in USERS:
            raise ValueError(f"no user {user!r} in the secure profile ({', '.join(USERS)})")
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
) -> SecureProfile:
    """Write a profile for ``namespace``/``robot`` to ``directory`` (created, mode 0700).

    ``passwords`` (user → password) default to fresh random ones
    (:func:`secrets.token_urlsafe`).  ``endpoint`` is where the router
    listens and the clients connect (``--connect``/``--listen`` override it).
    Existing profile files in ``directory`` are replaced.
    """
    topics = Topics(namespace, robot)
    chosen = dict(passwords or {user: secrets.token_urlsafe(24) for user in USERS})
    if set(chosen) != set(USERS):
        raise ValueError(f"passwords must name exactly the users {', '.join(USERS)}")
    for user, password in chosen.items():
        if not password or ":" in password or any(ch.isspace() for ch in password):
            raise ValueError(f"the password of {user} must be non-empty, without ':' or spaces")
    directory.mkdir(mode=0o700, parents=True, exist_ok=True)
    directory.chmod(0o700)
    profile = SecureProfile(directory.resolve(), namespace, robot, endpoint)
    _write_private(profile.dictionary, "".join(f"{u}:{p}\n" for u, p in chosen.items()))
    _write_private(
        profile.router_config,
        _json5("the router", router_config(topics, endpoint, profile.dictionary)),
    )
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
        "--endpoint", default=DEFAULT_HUB_ENDPOINT, help="router endpoint (default %(default)s)"
    )
    args = parser.parse_args(argv)
    try:
        profile = write_secure_profile(args.directory, args.namespace, args.robot, args.endpoint)
    except (OSError, ValueError) as err:
        print(f"common.security: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {profile.directory}")
    print(f"  router: python -m common.router --config {profile.router_config}")
    bus = f"--namespace {profile.namespace} --robot {profile.robot}"
    for user in SERVICE_NAMES:
        config = profile.client_config(user)
        print(f"  {user}: python -m services.{user} ... --config {config} {bus}")
    return 0


__all__ = [
    "OBSERVER",
    "USERS",
    "Rights",
    "SecureProfile",
    "access_control",
    "acl_rules",
    "client_config",
    "router_config",
    "service_rights",
    "write_secure_profile",
]


if __name__ == "__main__":
    sys.exit(main())
