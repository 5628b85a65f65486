"""The ROS 2 bridge as a real process between antnav's bus and a stand-in ROS 2 system.

The ROS side is a Zenoh router (what ``rmw_zenohd`` is) with a client session that
speaks rmw_zenoh's conventions from hand-written keys (the golden values of
``test_wire_conventions``) and rosbags' CDR, not the bridge's own helpers.
"""

from __future__ import annotations

import json
import queue
import struct
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore

from common.bus import (
    Publisher,
    free_tcp_port,
    open_local_hub,
    unique_namespace,
    wait_for_services,
)
from common.grid import OccupancyGrid
from common.messages import (
    GlobalPath,
    LocalPlan,
    MapMsg,
    NavigationGoal,
    ServiceStatus,
    Time,
    VelocityCommand,
    map_to_msg,
)
from tests.services.helpers import collect, run_service

SERVICE = "ros2_bridge"
WAIT_S = 20.0
TWIST_KEY = (
    "0/cmd_vel/geometry_msgs::msg::dds_::Twist_/"
    "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
)
PATH_KEY = (
    "0/{topic}/nav_msgs::msg::dds_::Path_/"
    "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b"
)  # the hashes of Path and PoseStamped as rosbags' Jazzy store gives them
GOAL_KEY = (
    "0/goal_pose/geometry_msgs::msg::dds_::PoseStamped_/"
    "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
)
STORE = get_typestore(Stores.ROS2_JAZZY)
T1 = Time(sec=1, nsec=0)


def _config(mode: str, endpoint: str) -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("timestamping/enabled", "true")  # rmw_zenoh's advanced publishers
    key = "listen/endpoints" if mode == "router" else "connect/endpoints"
    config.insert_json5(key, json.dumps([endpoint]))
    if mode == "router":
        config.insert_json5("connect/endpoints", "[]")
    return config


@contextmanager
def ros_system() -> Iterator[tuple[str, zenoh.Session]]:
    """A router on a free loopback port and a ROS-side client session of it."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = zenoh.open(_config("router", endpoint))
    try:
        peer = zenoh.open(_config("client", endpoint))
        try:
            yield endpoint, peer
        finally:
            peer.close()
    finally:
        router.close()


def samples(
    peer: zenoh.Session, key: str
) -> tuple[queue.Queue[zenoh.Sample], zenoh.Subscriber[None]]:
    got: queue.Queue[zenoh.Sample] = queue.Queue()
    return got, peer.declare_subscriber(key, got.put)


def ros_tokens(peer: zenoh.Session) -> list[str]:
    return [str(r.ok.key_expr) for r in peer.liveliness().get("@ros2_lv/**", timeout=5.0) if r.ok]


def goal_pose_cdr(x: float, y: float) -> bytes:
    """A geometry_msgs/PoseStamped in the map frame, heading 0."""
    t = STORE.types
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=5, nanosec=0), frame_id="map"
    )
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
        orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    message = t["geometry_msgs/msg/PoseStamped"](header=header, pose=pose)
    return bytes(STORE.serialize_cdr(message, "geometry_msgs/msg/PoseStamped"))


def test_commands_and_paths_reach_ros_and_goals_come_back() -> None:
    with (
        ros_system() as (endpoint, peer),
        open_local_hub(namespace=unique_namespace("ros2-bridge")) as hub,
    ):
        topics, session = hub.bus.topics, hub.session
        with run_service("services.ros2_bridge", ["--ros2", endpoint], hub) as bridge:
            wait_for_services(session, topics, [SERVICE], WAIT_S)
            deadline = time.monotonic() + WAIT_S  # the tokens travel through the router
            while len(tokens := ros_tokens(peer)) < 5 and time.monotonic() < deadline:
                time.sleep(0.1)  # the node, its 3 publishers and its /goal_pose subscription
            node_tokens = [t for t in tokens if t.endswith("/NN/%/%/antnav_bridge")]
            assert len(node_tokens) == 1, tokens
            assert any(
                f"/MP/%/%/antnav_bridge/%cmd_vel/{TWIST_KEY.split('/', 2)[2]}/" in t for t in tokens
            )
            assert any(
                "/MS/%/%/antnav_bridge/%goal_pose/geometry_msgs::msg::dds_::PoseStamped_/" in t
                for t in tokens
            )

            twists, twist_sub = samples(peer, TWIST_KEY)
            plans, plan_sub = samples(peer, PATH_KEY.format(topic="plan"))
            locals_, local_sub = samples(peer, PATH_KEY.format(topic="local_plan"))
            grid = OccupancyGrid(np.zeros((4, 6), dtype=bool), 0.5, (1.0, 2.0))
            Publisher(session, topics.map, MapMsg).publish(map_to_msg(grid, 1))
            cmd = Publisher(session, topics.cmd_vel, VelocityCommand)
            path = Publisher(session, topics.global_path, GlobalPath)
            local = Publisher(session, topics.local_plan, LocalPlan)
            time.sleep(0.5)  # the publishers' matching; the checks below wait for samples

            def send_all() -> None:
                cmd.publish(VelocityCommand(stamp=T1, tick=3, v_mps=0.4, w_rps=-0.2))
                path.publish(
                    GlobalPath(
                        stamp=T1, revision=1, path=[(3, 0), (2, 1)], pruned_path=[(3, 0), (2, 1)]
                    )
                )
                local.publish(
                    LocalPlan(stamp=T1, tick=3, poses=[(1.0, 2.0, 0.5)], admissible=1, samples=1)
                )

            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline and (
                twists.empty() or plans.empty() or locals_.empty()
            ):
                send_all()
                time.sleep(0.2)
            twist = twists.get(timeout=1.0)
            message = STORE.deserialize_cdr(twist.payload.to_bytes(), "geometry_msgs/msg/Twist")
            assert (message.linear.x, message.angular.z) == (0.4, -0.2)
            attachment = twist.attachment.to_bytes()
            assert len(attachment) == 33 and attachment[16] == 0x10
            sequence, stamp_ns = struct.unpack("<qq", attachment[:16])
            assert sequence >= 0 and abs(stamp_ns - time.time_ns()) < 60e9
            plan = STORE.deserialize_cdr(
                plans.get(timeout=1.0).payload.to_bytes(), "nav_msgs/msg/Path"
            )
            assert plan.header.frame_id == "map"
            # cell (3, 0) of a 4-row grid of 0.5 m at (1, 2): the bottom-left cell's centre
            xy = [(p.pose.position.x, p.pose.position.y) for p in plan.poses]
            assert xy == [(1.25, 2.25), (1.75, 2.75)]
            local_path = STORE.deserialize_cdr(
                locals_.get(timeout=1.0).payload.to_bytes(), "nav_msgs/msg/Path"
            )
            assert local_path.poses[0].pose.position.x == 1.0

            key = GOAL_KEY
            with (
                collect(session, topics.goal, NavigationGoal) as goals,
                collect(session, topics.status(SERVICE), ServiceStatus) as statuses,
            ):
                peer.put(key, b"\x00\x01\x00\x00 not a pose")  # a stranger's garbage first
                statuses.wait_for(
                    lambda seen: any(s.counters.get("refused_malformed", 0) >= 1 for s in seen),
                    WAIT_S,
                )
                peer.put(key, goal_pose_cdr(2.5, 3.0))
                goal = goals.wait_for(bool, WAIT_S)[0]
            assert (goal.x, goal.y, goal.theta_rad) == (2.5, 3.0, 0.0)
            assert bridge.alive()
            for sub in (twist_sub, plan_sub, local_sub):
                sub.undeclare()


def test_a_bad_topic_rename_is_an_error_naming_it() -> None:
    import subprocess
    import sys

    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.ros2_bridge",
            "--ros2",
            "tcp/127.0.0.1:1",
            "--topic",
            "cmd_vel=cmd",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "--topic cmd_vel" in result.stderr and "Traceback" not in result.stderr


MAP_KEY = (
    "0/map/nav_msgs::msg::dds_::OccupancyGrid_/"
    "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7"
)


def test_as_base_a_map_antnav_cannot_hold_is_refused_and_a_good_one_taken() -> None:
    from common.ros2 import types

    with (
        ros_system() as (endpoint, peer),
        open_local_hub(namespace=unique_namespace("ros2-bridge-map")) as hub,
    ):
        topics, session = hub.bus.topics, hub.session
        with run_service("services.ros2_bridge", ["--ros2", endpoint, "--as-base"], hub) as bridge:
            wait_for_services(session, topics, [SERVICE], WAIT_S)
            huge = types.GridReading(np.zeros((2001, 2000), dtype=bool), 0.05, 0.0, 0.0, 0, "map")
            good = types.GridReading(np.zeros((4, 6), dtype=bool), 0.5, 1.0, 2.0, 0, "map")
            with (
                collect(session, topics.status(SERVICE), ServiceStatus) as statuses,
                collect(session, topics.map, MapMsg) as maps,
            ):
                peer.put(MAP_KEY, types.encode_occupancy_grid(huge))  # 4,002,000 cells
                statuses.wait_for(
                    lambda seen: any(s.counters.get("refused_unusable", 0) >= 1 for s in seen),
                    WAIT_S,
                )
                peer.put(MAP_KEY, types.encode_occupancy_grid(good))
                (taken,) = maps.wait_for(bool, WAIT_S)[:1]
            assert (taken.rows, taken.cols, taken.cell_size_m) == (4, 6, 0.5)
            assert bridge.alive() and "Traceback" not in bridge.stderr()
