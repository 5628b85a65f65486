"""Which of a recording's keys become which ROS 2 topics (``antnav export --ros2``).

Only the topics with a standard ROS 2 type are exported (:data:`EXPORTED`):

============  ====================  ==========================
antnav topic  ROS 2 topic           type
============  ====================  ==========================
map           ``/map``              nav_msgs/msg/OccupancyGrid
cmd_vel       ``/cmd_vel``          geometry_msgs/msg/Twist (or TwistStamped)
odom          ``/odom``             nav_msgs/msg/Odometry
global_path   ``/plan``             nav_msgs/msg/Path
local_plan    ``/local_plan``       nav_msgs/msg/Path
goal          ``/goal_pose``        geometry_msgs/msg/PoseStamped
============  ====================  ==========================

A recording of one robot named ``robot`` (antnav's default) gets these names as they
are; otherwise (a fleet, or a robot with another name) each robot's topics are under
its name, ``/NAME/cmd_vel`` ..., and ``/map`` stays shared.  A robot name that is no
valid ROS 2 name token has every other character replaced by ``_`` (and ``r`` put
before a leading digit).  Every other key is skipped, with its reason
(:func:`skip_reason`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

from antnav.errors import CliError
from common.ros2 import types
from common.topics import DEFAULT_ROBOT, Topics, topic_name_for_key

VIZ_PREFIX = "/viz/"

EXPORTED: dict[str, tuple[str, str]] = {
    "map": ("map", types.OCCUPANCY_GRID),
    "cmd_vel": ("cmd_vel", types.TWIST),
    "odom": ("odom", types.ODOMETRY),
    "global_path": ("plan", types.PATH),
    "local_plan": ("local_plan", types.PATH),
    "goal": ("goal_pose", types.POSE_STAMPED),
}
"""antnav topic name → (ROS 2 topic name, without namespace; its message type)."""

_NO_STANDARD_TYPE = "no standard ROS 2 type"
SKIP_REASONS: dict[str, str] = {
    "map_updates": "each update is followed by the whole map, exported on /map",
    "clock": "simulated time, not the bag's (ros2 bag play --clock gives the bag's own)",
    "plan": "plan queries are not topics",
}
"""Why an antnav topic other than :data:`EXPORTED`'s is skipped (default:
:data:`_NO_STANDARD_TYPE`)."""

_DURATION_DEFAULT = QosTime(0, 0)


def _qos(depth: int, durability: QosDurability) -> Qos:
    return Qos(
        QosHistory.KEEP_LAST,
        depth,
        QosReliability.RELIABLE,
        durability,
        _DURATION_DEFAULT,
        _DURATION_DEFAULT,
        QosLiveliness.AUTOMATIC,
        _DURATION_DEFAULT,
        False,
    )


MAP_QOS = _qos(1, QosDurability.TRANSIENT_LOCAL)
"""``/map``: latched, as nav2_map_server offers it (reliable, transient local, depth 1)."""
DEFAULT_QOS = _qos(10, QosDurability.VOLATILE)
"""Every other exported topic: rclcpp's default (reliable, volatile, depth 10)."""


@dataclass(frozen=True)
class TopicPlan:
    """One recorded key to export: its antnav topic, robot and ROS 2 topic."""

    key: str
    kind: str
    """The antnav topic name (an :data:`EXPORTED` key)."""
    robot: str | None
    """The robot whose topic it is; None for the shared map."""
    ros_topic: str
    msgtype: str

    @property
    def qos(self) -> Qos:
        return MAP_QOS if self.kind == "map" else DEFAULT_QOS


_NOT_NAME_CHARS = re.compile(r"[^A-Za-z0-9_]")


def ros_name_token(name: str) -> str:
    """``name`` as a ROS 2 name token: letters, digits, ``_``, not starting with a digit."""
    token = _NOT_NAME_CHARS.sub("_", name)
    return f"r{token}" if token[:1].isdigit() else token


def robot_of_key(namespace: str, key: str) -> str:
    """The robot segment of a robot topic's key ``{ns}/{robot}/...``."""
    return key[len(namespace) + 1 :].partition("/")[0]


def topic_kind(namespace: str, key: str) -> str:
    """What ``key`` carries: its antnav topic name (a :data:`common.topics.TOPIC_TYPES`
    key), ``"viz"`` for a Foxglove ``/viz/...`` channel, ``"unknown"`` for any other key."""
    if key.startswith(VIZ_PREFIX):
        return "viz"
    return topic_name_for_key(Topics(namespace), key) or "unknown"


def skip_reason(namespace: str, key: str) -> str | None:
    """Why ``key`` is not exported, or None when it is (its topic has a standard type)."""
    kind = topic_kind(namespace, key)
    if kind == "viz":
        return "Foxglove drawings of bus topics"
    if kind == "unknown":
        return "not an antnav topic"
    if kind in EXPORTED:
        return None
    return SKIP_REASONS.get(kind, _NO_STANDARD_TYPE)


def plan_topics(
    namespace: str, keys: list[str], *, stamped_cmd_vel: bool = False
) -> list[TopicPlan]:
    """The exported topics of ``keys`` (those :func:`skip_reason` keeps), in their order.

    Raises :class:`CliError` when two robots' names become the same ROS 2 namespace.
    """
    kept = [(key, topic_kind(namespace, key)) for key in keys if not skip_reason(namespace, key)]
    robots = sorted({robot_of_key(namespace, key) for key, kind in kept if kind != "map"})
    prefixes = _robot_prefixes(robots)
    plans = []
    for key, kind in kept:
        name, msgtype = EXPORTED[kind]
        if kind == "cmd_vel" and stamped_cmd_vel:
            msgtype = types.TWIST_STAMPED
        robot = None if kind == "map" else robot_of_key(namespace, key)
        prefix = "" if robot is None else prefixes[robot]
        plans.append(TopicPlan(key, kind, robot, f"/{prefix}{name}", msgtype))
    return plans


def _robot_prefixes(robots: list[str]) -> dict[str, str]:
    """Robot → the ROS 2 namespace of its topics (``""`` for a lone default robot)."""
    if robots == [DEFAULT_ROBOT]:
        return {DEFAULT_ROBOT: ""}
    prefixes: dict[str, str] = {}
    owners: dict[str, str] = {}
    for robot in robots:
        token = ros_name_token(robot)
        if token in owners:
            raise CliError(
                "bad_recording",
                f"robots {owners[token]!r} and {robot!r} would both be ROS 2 namespace /{token}",
            )
        owners[token] = robot
        prefixes[robot] = f"{token}/"
    return prefixes


def frame_prefix(plan: TopicPlan) -> str:
    """The prefix of the robot's own frames (``base_link``): ``NAME/`` when its topics are
    namespaced, ``""`` for a lone default robot."""
    head, sep, _ = plan.ros_topic[1:].partition("/")
    return f"{head}/" if sep else ""


__all__ = [
    "DEFAULT_QOS",
    "EXPORTED",
    "MAP_QOS",
    "SKIP_REASONS",
    "VIZ_PREFIX",
    "TopicPlan",
    "frame_prefix",
    "plan_topics",
    "robot_of_key",
    "ros_name_token",
    "skip_reason",
    "topic_kind",
]
