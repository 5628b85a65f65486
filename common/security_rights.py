"""Who may do what in the secure profile (:mod:`common.security`): its users and their
rights, and the Zenoh ``access_control`` section that grants them.

Each service has its own user, named after it (:data:`common.topics.SERVICE_NAMES`), plus
an ``observer`` that may only watch and an ``operator`` that may send goals.  A fleet's
profile has one local planner user per robot, ``local_planner.NAME`` (and one per process
hosting several robots), each allowed only its robot's keys (:func:`service_rights`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from common.topics import (
    NEAR_CHUNK,
    SERVICE_NAMES,
    Topics,
    global_planner_service,
    local_planner_service,
)

OBSERVER = "observer"
"""A user that may watch everything in the namespace and change nothing."""
OPERATOR = "operator"
"""A user that may send and cancel goals (``antnav goal``) and follow how they end."""
USERS: tuple[str, ...] = (*SERVICE_NAMES, OBSERVER, OPERATOR)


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

    def merged(self, other: Rights) -> Rights:
        """Every right of both (a process hosting several robots' local planners)."""
        pairs = zip(_fields(self), _fields(other), strict=True)
        return Rights(*(tuple(dict.fromkeys((*mine, *theirs))) for mine, theirs in pairs))


def _fields(rights: Rights) -> tuple[tuple[str, ...], ...]:
    return (rights.put, rights.subscribe, rights.query, rights.serve, rights.token, rights.watch)


def profile_users(
    robots: Sequence[str] = (),
    planner_groups: Mapping[str, Sequence[str]] | None = None,
    planner_replicas: Sequence[str] = (),
) -> tuple[str, ...]:
    """The users of a profile: :data:`USERS` for one robot; for a fleet (``robots``) one
    ``local_planner.NAME`` per robot instead of ``local_planner``, plus one user per
    process hosting several robots' local planners (``planner_groups``: user → robots);
    with ``planner_replicas`` one ``global_planner.NAME`` per replica instead of
    ``global_planner``."""
    if not robots and not planner_replicas:
        return USERS
    planners = [local_planner_service(robot) for robot in robots] or ["local_planner"]
    replicas = [global_planner_service(name) for name in planner_replicas] or ["global_planner"]
    instead = {"local_planner": planners, "global_planner": replicas}
    services = [user for name in SERVICE_NAMES for user in instead.get(name, [name])]
    return (*services, *(planner_groups or {}), OBSERVER, OPERATOR)


def service_rights(
    topics: Topics,
    robots: Sequence[str] = (),
    planner_groups: Mapping[str, Sequence[str]] | None = None,
    planner_replicas: Sequence[str] = (),
) -> dict[str, Rights]:
    """User → :class:`Rights`: what each service needs on ``topics``, and nothing more.

    Each service also puts its own ``ServiceStatus`` and declares its own
    liveliness token; the observer only subscribes, asks for the map and
    watches tokens.  With ``robots`` (a fleet) each robot's local planner is its own
    user ``local_planner.NAME`` that may put only on its robot's keys
    (``{ns}/NAME/cmd_vel``, ``local_plan``, ``nav_status``) and its own status, and
    read its robot's odometry, sensing and goals, the shared map, plans and clock,
    and the other robots' announced local plans (from the holders of their planners'
    tokens, which it may watch: ``navigator.cooperation``); the simulator, the global planner
    and the operator get every robot's keys; each user of ``planner_groups`` (a
    process hosting several robots, user → robots) every right of its robots.  Each of
    ``planner_replicas`` is a user ``global_planner.NAME`` with the global planner's
    rights plus its own token and status, watching the shared token's holders (the
    replicas it shares the queries with).
    """
    groups = dict(planner_groups or {})
    if groups and not robots:
        raise ValueError("planner groups are processes hosting several robots of a fleet")
    fleet = [Topics(topics.namespace, robot) for robot in robots] or [topics]
    planner_names = [local_planner_service(robot) for robot in robots] or ["local_planner"]
    replica_names = [global_planner_service(n) for n in planner_replicas] or ["global_planner"]

    def presence(service: str) -> tuple[str, str]:
        """A service's two tokens (:class:`common.bus.Presence`)."""
        return (topics.alive(service), f"{topics.alive(service)}/*")

    def holders(*services: str) -> tuple[str, ...]:
        """The tokens naming who runs ``services`` (:class:`common.bus.TokenHolders`)."""
        return tuple(f"{topics.alive(service)}/*" for service in services)

    def each(*keys: str) -> tuple[str, ...]:
        """A robot's key (named as an attribute of :class:`Topics`) for every robot."""
        return tuple(getattr(robot, key) for key in keys for robot in fleet)

    def planner(robot: Topics, service: str) -> Rights:
        others = [other for other in fleet if robots and other.robot != robot.robot]
        peers = tuple(other.local_plan for other in others)
        peer_planners = [local_planner_service(other.robot) for other in others]
        # The plans by tile of a realtime fleet (services.local_planner.peer_tiles).
        own = (robot.cmd_vel, robot.local_plan, robot.nav_status, topics.status(service))
        near_put = (f"{topics.namespace}/{NEAR_CHUNK}/*/*/{robot.robot}",) if others else ()
        near = (topics.all_near_plans,) if others else ()
        return Rights(
            put=(*own, *near_put),
            subscribe=(
                topics.map,
                robot.sensed,
                robot.odom,
                topics.clock,
                robot.goal,
                robot.goal_cancel,
                *peers,
                *near,
            ),
            query=(topics.map, topics.plan),
            token=presence(service),
            watch=holders("simulator", "map_server", "global_planner", *peer_planners),
        )

    planners = {
        service: planner(robot, service)
        for robot, service in zip(fleet, planner_names, strict=True)
    }
    for group, members in groups.items():
        merged = Rights()
        for member in members:
            if member not in robots:
                raise ValueError(f"planner group {group}: no robot {member!r} in the fleet")
            merged = merged.merged(planners[local_planner_service(member)])
        planners[group] = merged
    return {
        "map_server": Rights(
            put=(topics.map, topics.map_updates, topics.status("map_server")),
            serve=(topics.map,),
            token=presence("map_server"),
        ),
        **{
            service: Rights(
                put=(*each("global_path"), topics.status(service)),
                subscribe=(topics.map, topics.map_updates),
                query=(topics.map,),
                serve=(topics.plan,),
                token=tuple(dict.fromkeys((*presence("global_planner"), *presence(service)))),
                watch=holders("map_server", *(["global_planner"] if planner_replicas else [])),
            )
            for service in replica_names
        },
        **{name: planners[name] for name in planner_names},
        "simulator": Rights(
            put=(
                *each("sensed", "ground_truth"),
                topics.clock,
                *each("odom", "outcome", "goal"),
                topics.status("simulator"),
            ),
            subscribe=each("cmd_vel", "nav_status", "goal"),
            token=presence("simulator"),
            watch=holders(*planner_names),
        ),
        "recorder": Rights(
            put=(topics.status("recorder"),),
            subscribe=(topics.everything,),
            query=(topics.map,),
            token=presence("recorder"),
        ),
        **{group: planners[group] for group in groups},
        OBSERVER: Rights(
            subscribe=(topics.everything,),
            query=(topics.map,),
            watch=(topics.all_alive,),
        ),
        OPERATOR: Rights(
            put=each("goal", "goal_cancel"),
            subscribe=each("nav_status", "outcome"),
            watch=holders(*planner_names, "simulator"),
        ),
    }


def acl_rules(user: str, rights: Rights, namespace: str) -> list[dict[str, object]]:
    """Zenoh ``access_control.rules`` granting ``rights`` to ``user``: one ``allow`` rule
    per right and direction (rights without keys are left out)."""
    # ``**`` matches no verbatim chunk: the plans by tile are heard of on their own.
    hear_subscribers = (f"{namespace}/**", f"{namespace}/{NEAR_CHUNK}/**") if rights.put else ()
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


def access_control(
    topics: Topics,
    robots: Sequence[str] = (),
    planner_groups: Mapping[str, Sequence[str]] | None = None,
    planner_replicas: Sequence[str] = (),
) -> dict[str, object]:
    """Zenoh's ``access_control`` section: deny by default, allow :func:`service_rights`.

    One subject per user (matched by its user name) and one policy tying it
    to its rules.
    """
    rules: list[dict[str, object]] = []
    policies: list[dict[str, object]] = []
    rights_of = service_rights(topics, robots, planner_groups, planner_replicas)
    for user, rights in rights_of.items():
        own = acl_rules(user, rights, topics.namespace)
        rules.extend(own)
        policies.append({"id": user, "rules": [r["id"] for r in own], "subjects": [user]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": user, "usernames": [user]} for user in rights_of],
        "policies": policies,
    }


__all__ = [
    "OBSERVER",
    "OPERATOR",
    "USERS",
    "Rights",
    "access_control",
    "acl_rules",
    "profile_users",
    "service_rights",
]
