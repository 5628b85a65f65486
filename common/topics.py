"""Zenoh key expressions of every antnav topic, and the message type each one carries.

Layout (``{ns}`` = namespace, default ``antnav``; ``{robot}`` default ``robot``)::

    {ns}/map                   MapMsg            published (latched) and served by a queryable
    {ns}/map/updates           MapUpdate
    {ns}/plan                  PlanRequest       queryable; replies PlanResultMsg, errors PlanError
    {ns}/clock                 ClockTick
    {ns}/{robot}/global_path   GlobalPath
    {ns}/{robot}/odom          Odometry
    {ns}/{robot}/sensed        SensedObstaclesMsg
    {ns}/{robot}/cmd_vel       VelocityCommand
    {ns}/{robot}/local_plan    LocalPlan
    {ns}/{robot}/nav_status    NavigationStatus
    {ns}/{robot}/goal          NavigationGoal    a goal to drive to (preempts the current one)
    {ns}/{robot}/goal/cancel   GoalCancel
    {ns}/{robot}/ground_truth  GroundTruth
    {ns}/{robot}/outcome       MissionOutcome
    {ns}/status/{service}      ServiceStatus
    {ns}/alive/{service}       liveliness token (no payload)
    {ns}/alive/{service}/{zid} the same, naming the session that holds it

Messages shared by all robots (the map, planning, the clock) sit directly
under the namespace; a robot's own messages under its name, so several robots
and several test runs (each with its own namespace) never cross.  The
namespace may have several ``/``-separated segments; robot and service names
are one segment each.  Service names must be unique within a namespace (name
a second robot's local planner e.g. ``local_planner.robot2``).
"""

from __future__ import annotations

from dataclasses import dataclass

import msgspec

from common.messages import (
    ClockTick,
    GlobalPath,
    GoalCancel,
    GroundTruth,
    LocalPlan,
    MapMsg,
    MapUpdate,
    MissionOutcome,
    NavigationGoal,
    NavigationStatus,
    Odometry,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    SensedObstaclesMsg,
    ServiceStatus,
    VelocityCommand,
)

DEFAULT_NAMESPACE = "antnav"
DEFAULT_ROBOT = "robot"

SERVICE_NAMES: tuple[str, ...] = (
    "map_server",
    "global_planner",
    "local_planner",
    "simulator",
    "recorder",
)
"""The services ``antnav up`` starts, by their liveliness/status names."""

SHARED_TOPICS: dict[str, tuple[str, type[msgspec.Struct]]] = {
    "map": ("map", MapMsg),
    "map_updates": ("map/updates", MapUpdate),
    "plan": ("plan", PlanRequest),
    "clock": ("clock", ClockTick),
}
"""Topic name → (key below the namespace, message type), for topics every robot shares."""

ROBOT_TOPICS: dict[str, tuple[str, type[msgspec.Struct]]] = {
    "global_path": ("global_path", GlobalPath),
    "odom": ("odom", Odometry),
    "sensed": ("sensed", SensedObstaclesMsg),
    "cmd_vel": ("cmd_vel", VelocityCommand),
    "local_plan": ("local_plan", LocalPlan),
    "nav_status": ("nav_status", NavigationStatus),
    "goal": ("goal", NavigationGoal),
    "goal_cancel": ("goal/cancel", GoalCancel),
    "ground_truth": ("ground_truth", GroundTruth),
    "outcome": ("outcome", MissionOutcome),
}
"""Topic name → (key below ``{ns}/{robot}``, message type), for one robot's topics."""

TOPIC_TYPES: dict[str, type[msgspec.Struct]] = {
    **{name: cls for name, (_, cls) in SHARED_TOPICS.items()},
    **{name: cls for name, (_, cls) in ROBOT_TOPICS.items()},
    "status": ServiceStatus,
}
"""Topic name (a :class:`Topics` attribute) → the message type its key carries."""

_TOPIC_OF_TYPE: dict[type[msgspec.Struct], str] = {
    **{cls: name for name, cls in TOPIC_TYPES.items()},
    PlanRequest: "plan",
}


def topic_name_for_type(cls: type[msgspec.Struct]) -> str | None:
    """The topic a message type travels on (each type has one), None for others."""
    return _TOPIC_OF_TYPE.get(cls)


PLAN_REPLY_TYPES: tuple[type[msgspec.Struct], type[msgspec.Struct]] = (PlanResultMsg, PlanError)
"""A plan query is answered with a PlanResultMsg (``reply``) or a PlanError (``reply_err``)."""


NEAR_CHUNK = "@near"
"""The verbatim key chunk of the fleet's plans by tile (:meth:`Topics.near_plan`)."""


def local_planner_service(robot: str) -> str:
    """The local planner's service name (liveliness, status) for ``robot``: ``local_planner``
    for the default robot, ``local_planner.{robot}`` for another (a fleet has one each)."""
    return "local_planner" if robot == DEFAULT_ROBOT else f"local_planner.{robot}"


def global_planner_service(replica: str | None = None) -> str:
    """The global planner's status name: ``global_planner`` for the only one,
    ``global_planner.{replica}`` for one of several replicas on one ``{ns}/plan`` (each
    also holds the shared ``global_planner`` token, the one clients trust)."""
    if replica is None:
        return "global_planner"
    return f"global_planner.{validate_segment(replica, 'replica name')}"


_RESERVED_ROBOT_NAMES = frozenset(
    {key.split("/")[0] for key, _ in SHARED_TOPICS.values()} | {"status", "alive"}
)
_FORBIDDEN_CHARS = frozenset("*$#?/")


class TopicError(ValueError):
    """A namespace, robot or service name that cannot be part of a key expression."""


def validate_segment(value: str, role: str) -> str:
    """``value`` if it is a usable single key segment, else :class:`TopicError` naming ``role``.

    A segment is non-empty and holds no ``/``, no Zenoh wildcard or special
    character (``*``, ``$``, ``#``, ``?``) and no whitespace.
    """
    if not value:
        raise TopicError(f"{role} must not be empty")
    bad = sorted({ch for ch in value if ch in _FORBIDDEN_CHARS or ch.isspace()})
    if bad:
        shown = ", ".join(repr(ch) for ch in bad)
        raise TopicError(f"{role} {value!r} must not contain {shown}")
    return value


def validate_namespace(namespace: str) -> str:
    """``namespace`` if each of its ``/``-separated segments is valid (:func:`validate_segment`)."""
    if not namespace:
        raise TopicError("namespace must not be empty")
    for segment in namespace.split("/"):
        if not segment:
            raise TopicError(f"namespace {namespace!r} has an empty segment")
        validate_segment(segment, f"namespace segment of {namespace!r}")
    return namespace


@dataclass(frozen=True)
class Topics:
    """The keys of one robot in one namespace."""

    namespace: str = DEFAULT_NAMESPACE
    robot: str = DEFAULT_ROBOT

    def __post_init__(self) -> None:
        validate_namespace(self.namespace)
        validate_segment(self.robot, "robot name")
        if self.robot in _RESERVED_ROBOT_NAMES:
            raise TopicError(
                f"robot name {self.robot!r} is reserved (it would clash with "
                f"{self.namespace}/{self.robot}/...)"
            )

    def _shared(self, name: str) -> str:
        return f"{self.namespace}/{SHARED_TOPICS[name][0]}"

    def _robot(self, name: str) -> str:
        return f"{self.namespace}/{self.robot}/{ROBOT_TOPICS[name][0]}"

    @property
    def map(self) -> str:
        return self._shared("map")

    @property
    def map_updates(self) -> str:
        return self._shared("map_updates")

    @property
    def plan(self) -> str:
        return self._shared("plan")

    @property
    def clock(self) -> str:
        return self._shared("clock")

    @property
    def global_path(self) -> str:
        return self._robot("global_path")

    @property
    def odom(self) -> str:
        return self._robot("odom")

    @property
    def sensed(self) -> str:
        return self._robot("sensed")

    @property
    def cmd_vel(self) -> str:
        return self._robot("cmd_vel")

    @property
    def local_plan(self) -> str:
        return self._robot("local_plan")

    @property
    def goal(self) -> str:
        return self._robot("goal")

    @property
    def goal_cancel(self) -> str:
        return self._robot("goal_cancel")

    @property
    def nav_status(self) -> str:
        return self._robot("nav_status")

    @property
    def ground_truth(self) -> str:
        return self._robot("ground_truth")

    @property
    def outcome(self) -> str:
        return self._robot("outcome")

    def status(self, service: str) -> str:
        """The key a service publishes its :class:`ServiceStatus` on."""
        return f"{self.namespace}/status/{validate_segment(service, 'service name')}"

    def alive(self, service: str) -> str:
        """The key of a service's liveliness token."""
        return f"{self.namespace}/alive/{validate_segment(service, 'service name')}"

    def holder(self, service: str, zid: str) -> str:
        """The key of the token naming the session that runs ``service``."""
        return f"{self.alive(service)}/{validate_segment(zid, 'Zenoh id')}"

    def near_plan(self, tile: tuple[int, int]) -> str:
        """Where this robot's local plan is also announced, by the map tile it is in
        (realtime fleets, :mod:`services.local_planner.peer_tiles`).  ``@near`` is a
        verbatim chunk: no ``*``/``**`` matches it, so :attr:`everything` (the recorder,
        a viewer) does not get these copies of ``local_plan``."""
        return f"{self.namespace}/{NEAR_CHUNK}/{tile[0]}/{tile[1]}/{self.robot}"

    def near_plans(self, tile: tuple[int, int]) -> str:
        """Every robot's :meth:`near_plan` in ``tile``."""
        return f"{self.namespace}/{NEAR_CHUNK}/{tile[0]}/{tile[1]}/*"

    @property
    def all_near_plans(self) -> str:
        """Every :meth:`near_plan` of the namespace (the ACL's grant)."""
        return f"{self.namespace}/{NEAR_CHUNK}/**"

    def robot_of_near_plan(self, key: str) -> str | None:
        """The robot a :meth:`near_plan` key names, None for any other key."""
        prefix = f"{self.namespace}/{NEAR_CHUNK}/"
        parts = key[len(prefix) :].split("/") if key.startswith(prefix) else []
        return parts[2] if len(parts) == 3 and parts[2] else None

    @property
    def everything(self) -> str:
        """Every key in the namespace (what the recorder subscribes to)."""
        return f"{self.namespace}/**"

    @property
    def all_status(self) -> str:
        return f"{self.namespace}/status/*"

    @property
    def all_alive(self) -> str:
        return f"{self.namespace}/alive/*"

    def service_of(self, key: str) -> str | None:
        """The service name in a ``{ns}/alive/{service}`` or ``{ns}/status/{service}`` key."""
        for kind in ("alive", "status"):
            prefix = f"{self.namespace}/{kind}/"
            rest = key.removeprefix(prefix)
            if rest != key and rest and "/" not in rest:
                return rest
        return None


def topic_name_for_key(topics: Topics, key: str) -> str | None:
    """The topic name (a :data:`TOPIC_TYPES` key) of a concrete key in ``topics.namespace``.

    Any robot's keys are recognised, not only ``topics.robot``'s, so the
    recorder can name everything it sees.  None for keys outside the layout
    (including liveliness keys, which carry no message).
    """
    prefix = f"{topics.namespace}/"
    if not key.startswith(prefix):
        return None
    rest = key[len(prefix) :]
    for name, (suffix, _) in SHARED_TOPICS.items():
        if rest == suffix:
            return name
    head, _, tail = rest.partition("/")
    if head == "status" and tail and "/" not in tail:
        return "status"
    if head in _RESERVED_ROBOT_NAMES:
        return None
    for name, (suffix, _) in ROBOT_TOPICS.items():
        if tail == suffix:
            return name
    return None


def type_for_key(topics: Topics, key: str) -> type[msgspec.Struct] | None:
    """The message type a concrete key carries, or None if the key is not an antnav topic."""
    name = topic_name_for_key(topics, key)
    return None if name is None else TOPIC_TYPES[name]


__all__ = [
    "DEFAULT_NAMESPACE",
    "DEFAULT_ROBOT",
    "NEAR_CHUNK",
    "PLAN_REPLY_TYPES",
    "ROBOT_TOPICS",
    "SERVICE_NAMES",
    "SHARED_TOPICS",
    "TOPIC_TYPES",
    "TopicError",
    "Topics",
    "global_planner_service",
    "local_planner_service",
    "topic_name_for_key",
    "topic_name_for_type",
    "type_for_key",
    "validate_namespace",
    "validate_segment",
]
