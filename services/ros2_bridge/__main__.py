"""`python -m services.ros2_bridge --ros2 ENDPOINT`: one robot's topics on a ROS 2 system.

Joins antnav's bus like every service (the bus options) and, as a second Zenoh session, a
ROS 2 system that runs rmw_zenoh (``--ros2``: its router, e.g. ``tcp/127.0.0.1:7447``;
``--ros-domain``, default ``$ROS_DOMAIN_ID`` or 0).  There it is the node
``/antnav_bridge`` (``--node``) with rmw_zenoh's keys, liveliness tokens and attachments
(:mod:`common.ros2`), so ``ros2 node list`` and ``ros2 topic list`` show it:

* publishes ``/cmd_vel`` (geometry_msgs/Twist; ``--stamped-cmd-vel``: TwistStamped, as
  Nav2's ``enable_stamped_cmd_vel``), ``/plan`` and ``/local_plan`` (nav_msgs/Path in
  the ``map`` frame) from the robot's VelocityCommand, GlobalPath and LocalPlan;
* subscribes ``/goal_pose`` (geometry_msgs/PoseStamped) and sends each as a
  NavigationGoal to the robot's local planner (a new goal preempts the current one).

Topic names are ROS's defaults; ``--topic NAME=/ros/name`` renames one (``cmd_vel``,
``plan``, ``local_plan``, ``goal_pose``).  A ROS message the bridge cannot use is
counted (``refused_<reason>`` in its status) and logged at most once a second, never
forwarded.  Status: ``ros_published_<topic>``, ``ros_received_goal_pose``,
``goals_sent``.  Follows rmw_zenoh's conventions; not yet run against a ROS 2
installation.

Exit status: 0 after SIGINT/SIGTERM, 1 if a bus cannot be joined, 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import msgspec
import zenoh

from common.arguments import positive_float
from common.bus import (
    BusCounters,
    BusError,
    BusOptions,
    Publisher,
    TypedSubscriber,
    add_bus_arguments,
    declare_alive,
    install_signal_handlers,
    open_session,
    options_from_args,
)
from common.messages import (
    GlobalPath,
    LocalPlan,
    MapMsg,
    MessageError,
    NavigationGoal,
    VelocityCommand,
    decode,
)
from common.process_exit import exit_process
from common.ros2 import types
from common.ros2.endpoints import RosNode, RosPublisher
from common.ros2.graph import check_name
from common.ros2.session import open_ros_session
from common.service_main import service_main
from common.service_status import StatusReporter
from services.ros2_bridge.base import RobotBase
from services.ros2_bridge.core import BridgeCore

SERVICE = "ros2_bridge"
STATUS_WAIT_S = 0.5
MAP_QUERY_S = 2.0
NO_MAP_WARNING_S = 10.0
ROS_TOPICS = {
    "cmd_vel": "/cmd_vel", "plan": "/plan", "local_plan": "/local_plan", "goal_pose": "/goal_pose",
    "map": "/map", "odom": "/odom", "scan": "/scan",
}  # fmt: skip
"""The bridge's topics and their ROS default names."""

log = logging.getLogger("antnav.ros2_bridge")


class BridgeArgumentError(ValueError):
    """A bad ``--topic``, ``--node`` or ``--ros-domain``."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m services.ros2_bridge",
        description="Bridge one robot's antnav topics to a ROS 2 system over rmw_zenoh.",
        allow_abbrev=False,
    )
    parser.add_argument(
        "--ros2", required=True, metavar="ENDPOINT",
        help="the ROS 2 system's Zenoh router, e.g. tcp/127.0.0.1:7447",
    )  # fmt: skip
    parser.add_argument(
        "--ros-domain", type=int, default=None, metavar="N",
        help="ROS domain id (default $ROS_DOMAIN_ID, else 0)",
    )  # fmt: skip
    parser.add_argument(
        "--node", default="antnav_bridge", help="ROS node name (default %(default)s)"
    )
    parser.add_argument(
        "--topic", action="append", default=[], metavar="NAME=/ros/name",
        help=f"rename one of {', '.join(ROS_TOPICS)} (repeatable)",
    )  # fmt: skip
    parser.add_argument(
        "--as-base", action="store_true",
        help="stand in for antnav's simulator and map server: /map, /odom and /scan from "
        "ROS become the map, the ticks and the sensing (services/ros2_bridge/base.py)",
    )  # fmt: skip
    parser.add_argument(
        "--period-s", type=positive_float, default=0.1, metavar="S",
        help="with --as-base, at most one tick per this long (default %(default)s s)",
    )  # fmt: skip
    parser.add_argument(
        "--stamped-cmd-vel", action="store_true",
        help="publish geometry_msgs/TwistStamped on cmd_vel (Nav2's enable_stamped_cmd_vel)",
    )  # fmt: skip
    add_bus_arguments(parser)
    return parser


def ros_domain(args: argparse.Namespace) -> int:
    text = os.environ.get("ROS_DOMAIN_ID", "0") if args.ros_domain is None else str(args.ros_domain)
    try:
        domain = int(text)
    except ValueError:
        raise BridgeArgumentError(f"ROS domain id {text!r} is not a number") from None
    if not 0 <= domain <= 232:
        raise BridgeArgumentError(f"ROS domain id {domain} is outside 0..232")
    return domain


def ros_topics(renames: Sequence[str]) -> dict[str, str]:
    topics = dict(ROS_TOPICS)
    for item in renames:
        name, sep, ros_name = item.partition("=")
        if not sep or name not in topics:
            raise BridgeArgumentError(
                f"--topic {item!r}: expected NAME=/ros/name with NAME one of {', '.join(topics)}"
            )
        try:
            topics[name] = check_name(ros_name, f"--topic {name}")
        except ValueError as err:
            raise BridgeArgumentError(str(err)) from None
    return topics


def setup(args: argparse.Namespace) -> tuple[BusOptions, int, dict[str, str]]:
    if not args.node.isidentifier():
        raise BridgeArgumentError(f"--node {args.node!r}: a ROS node name is letters, digits, _")
    return options_from_args(args), ros_domain(args), ros_topics(args.topic)


def _forward(
    publisher: RosPublisher, convert: Callable[[msgspec.Struct], bytes | None]
) -> Callable[[msgspec.Struct], None]:
    def forward(msg: msgspec.Struct) -> None:
        cdr = convert(msg)
        if cdr is not None:
            publisher.publish(cdr)

    return forward


def ask_for_map(session: zenoh.Session, key: str, on_map: Callable[[MapMsg], None]) -> None:
    """Ask for the latched map without waiting: a map server's answer comes to ``on_map``
    (none yet: the map it publishes when it starts will)."""

    def on_reply(reply: zenoh.Reply) -> None:
        if reply.ok is None:
            return
        try:
            on_map(decode(reply.ok.payload.to_bytes(), MapMsg))
        except MessageError as err:
            log.warning("the answer to the map query is not a map: %s", err)

    session.get(key, on_reply, timeout=MAP_QUERY_S)


def run(args: argparse.Namespace, prepared: tuple[BusOptions, int, dict[str, str]]) -> int:
    options, domain, names = prepared
    topics = options.topics
    shutdown = install_signal_handlers()
    core = BridgeCore(stamped_cmd_vel=args.stamped_cmd_vel)
    cmd_type = types.TWIST_STAMPED if args.stamped_cmd_vel else types.TWIST
    with open_session(options) as session, open_ros_session(args.ros2) as ros_session:
        counters = BusCounters()
        goals = Publisher(session, topics.goal, NavigationGoal, counters=counters)
        node = RosNode(ros_session, domain, args.node)
        publishers = {
            "cmd_vel": node.publisher(names["cmd_vel"], cmd_type),
            "plan": node.publisher(names["plan"], types.PATH),
            "local_plan": node.publisher(names["local_plan"], types.PATH),
        }

        def on_goal_pose(data: bytes) -> None:
            goal = core.goal(data)
            if goal is not None:
                goals.publish(goal)
                log.info("goal %s from ROS: (%.2f, %.2f) m", goal.goal_id, goal.x, goal.y)

        goal_pose = node.subscription(names["goal_pose"], types.POSE_STAMPED, on_goal_pose)
        base = None
        if args.as_base:
            base = RobotBase(session, topics, core, counters, args.period_s)
            node.subscription(names["map"], types.OCCUPANCY_GRID, base.on_map, latched=True)
            node.subscription(names["odom"], types.ODOMETRY, base.on_odom)
            node.subscription(names["scan"], types.LASER_SCAN, base.on_scan)

        def on_map(msg: MapMsg) -> None:
            waiting_plan = core.on_map(msg)
            if waiting_plan is not None:
                publishers["plan"].publish(waiting_plan)

        subscribers: list[TypedSubscriber[Any]] = [
            TypedSubscriber(session, topics.map, MapMsg, on_map, counters=counters),
            TypedSubscriber(
                session, topics.cmd_vel, VelocityCommand,
                _forward(publishers["cmd_vel"], core.cmd_vel), counters=counters,  # type: ignore[arg-type]
            ),
            TypedSubscriber(
                session, topics.global_path, GlobalPath,
                _forward(publishers["plan"], core.plan), counters=counters,  # type: ignore[arg-type]
            ),
            TypedSubscriber(
                session, topics.local_plan, LocalPlan,
                _forward(publishers["local_plan"], core.local_plan), counters=counters,  # type: ignore[arg-type]
            ),
        ]  # fmt: skip

        def own_counters() -> dict[str, int]:
            counts = {f"ros_published_{name}": p.published for name, p in publishers.items()}
            counts["ros_received_goal_pose"] = goal_pose.received
            counts["goals_sent"] = core.goals_sent
            if base is not None:
                counts["ticks"], counts["map_revision"] = base.ticks, base.map_revision
            counts.update({f"refused_{reason}": n for reason, n in core.refused.items()})
            return counts

        if base is None:
            ask_for_map(session, topics.map, on_map)
        roles = [SERVICE, *([] if base is None else ["simulator", "map_server"])]
        reporter = StatusReporter(session, topics, SERVICE, counters, own_counters)
        with reporter as status, contextlib.ExitStack() as presence:
            for role in roles:
                presence.enter_context(declare_alive(session, topics, role))
            log.info(
                "ROS 2 domain %d via %s as node /%s: %s", domain, args.ros2, args.node,
                ", ".join(f"{k} → {v}" for k, v in names.items()),
            )  # fmt: skip
            status.set_state("ready")
            began = time.monotonic()
            warned = 0
            while not shutdown.wait(STATUS_WAIT_S):
                waited = time.monotonic() - began
                if (
                    base is not None
                    and not base.has_map
                    and waited >= (warned + 1) * NO_MAP_WARNING_S
                ):
                    warned += 1
                    log.warning(
                        "no %s after %.0f s: a transient-local map publisher must keep its last "
                        "sample for late subscribers (rmw_zenoh does), or publish it again",
                        names["map"], waited,
                    )  # fmt: skip
        for subscriber in subscribers:
            subscriber.undeclare()
        if base is not None:
            base.undeclare()
        node.undeclare()
        goals.undeclare()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    return service_main(
        SERVICE, argv, build_parser(), setup, run, input_errors=(BridgeArgumentError, BusError)
    )


if __name__ == "__main__":
    exit_process(main())
