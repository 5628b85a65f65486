"""`python -m sim.ros2_standin --ros2 ENDPOINT [--scenario NAME]`: a simulated ROS 2 robot.

For trying ``antnav up --ros2 ENDPOINT --no-sim`` without a robot: a scenario's world
(:func:`sim.scenario.build_world`: its static map, the cells that appear, the moving
obstacles) driven in real time by the ``/cmd_vel`` (geometry_msgs/Twist) it receives, on a
ROS 2 system's Zenoh router with rmw_zenoh's conventions (:mod:`common.ros2`).  It
publishes what a robot does: ``/map`` (the *static* map only, latched), ``/odom`` every
period and a 360-beam ``/scan`` cast against the true world (:func:`sim.scan_sensor.cast_ranges`),
so the appeared cells and the moving obstacles are known to antnav only through the scan.
With ``--send-goal`` it also sends the scenario's goal on ``/goal_pose`` until commands
come.  It ends when the robot is within ``--tolerance-m`` of the goal, touches anything,
or ``--time-limit-s`` passes, and prints one JSON line: ``reached``, ``collided``,
``min_clearance_m``, ``time_s``, ``commands``.  Exit 0 reached, 3 not.

No ROS here: it is antnav's own simulator speaking ROS, not an independent robot (the
tests use one written from the wire conventions alone, ``tests/ros2/standin_robot.py``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from collections.abc import Sequence

import numpy as np

from common.perception.scan_tracker import Scan
from common.ros2 import types
from common.ros2.endpoints import RosNode
from common.ros2.session import open_ros_session
from sim.scan_sensor import cast_ranges

BEAMS = 360
GOAL_REPEAT_S = 2.0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m sim.ros2_standin", description=__doc__.split("\n\n")[0], allow_abbrev=False
    )
    parser.add_argument("--ros2", required=True, metavar="ENDPOINT", help="the ROS 2 router")
    parser.add_argument("--ros-domain", type=int, default=0, metavar="N")
    parser.add_argument("--scenario", default="sample-small", help="shipped name or TOML file")
    parser.add_argument("--send-goal", action="store_true", help="send the scenario's goal")
    parser.add_argument("--tolerance-m", type=float, default=0.5)
    parser.add_argument("--time-limit-s", type=float, default=300.0)
    return parser


class Commands:
    """The newest /cmd_vel (thread-safe)."""

    def __init__(self) -> None:
        self.count = 0
        self._latest: tuple[float, float] | None = None
        self._lock = threading.Lock()

    def on_twist(self, data: bytes) -> None:
        try:
            twist = types.typestore().deserialize_cdr(data, types.TWIST)
        except Exception:  # a stranger's garbage: not a command
            return
        v, w = float(twist.linear.x), float(twist.angular.z)
        if math.isfinite(v) and math.isfinite(w):
            with self._lock:
                self._latest, self.count = (v, w), self.count + 1

    def take(self) -> tuple[float, float] | None:
        with self._lock:
            latest, self._latest = self._latest, None
        return latest


def run(args: argparse.Namespace) -> int:
    from sim.scenario import build_world, scenario_grid
    from sim.shipped import load_named_scenario

    scenario = load_named_scenario(args.scenario)
    if scenario.is_fleet or scenario.goal is None:
        raise ValueError(f"{args.scenario}: one robot with a [goal] is needed")
    world = build_world(scenario)
    known = scenario_grid(scenario)
    goal_x, goal_y = known.cell_center_xy((scenario.goal.cell[0], scenario.goal.cell[1]))
    commands = Commands()
    period_s = world.control_period_s
    with open_ros_session(args.ros2) as session:
        node = RosNode(session, args.ros_domain, "standin_robot")
        maps = node.publisher("/map", types.OCCUPANCY_GRID, latched=True)
        odom = node.publisher("/odom", types.ODOMETRY)
        scans = node.publisher("/scan", types.LASER_SCAN)
        goals = node.publisher("/goal_pose", types.POSE_STAMPED)
        node.subscription("/cmd_vel", types.TWIST, commands.on_twist)
        origin = known.origin_xy_m
        grid = types.GridReading(
            known.blocked, known.cell_size_m, origin[0], origin[1], time.time_ns(), "map"
        )
        maps.publish(types.encode_occupancy_grid(grid))
        began = time.monotonic()
        last_goal = -math.inf
        while True:
            now = time.monotonic()
            asking = args.send_goal and commands.count == 0
            if asking and now - last_goal > GOAL_REPEAT_S:
                goals.publish(types.encode_pose_stamped(goal_x, goal_y, 0.0, time.time_ns(), "map"))
                last_goal = now
            command = commands.take()
            if command is not None:
                world.receive(*command)
            pose = world.advance()
            stamp = time.time_ns()
            reading = types.OdometryReading(
                pose.x, pose.y, pose.theta, stamp, "odom", pose.v, pose.w
            )
            odom.publish(types.encode_odometry(reading))
            footprints = world.obstacle_footprints_at(world.time_s)
            ranges = cast_ranges(world.grid, footprints, (pose.x, pose.y, pose.theta), 4.0, BEAMS)
            scan = Scan(-math.pi, 2 * math.pi / BEAMS, 0.05, 4.0, ranges.astype(np.float32))
            scans.publish(types.encode_laser_scan(types.ScanReading(scan, stamp, "base_scan")))
            reached = math.hypot(pose.x - goal_x, pose.y - goal_y) <= args.tolerance_m
            elapsed = time.monotonic() - began
            if reached or world.collided or elapsed > args.time_limit_s:
                break
            time.sleep(max(0.0, period_s - (time.monotonic() - now)))
        node.undeclare()
    result = {
        "reached": bool(reached), "collided": world.collided,
        "min_clearance_m": world.min_clearance_m, "time_s": round(elapsed, 2),
        "commands": commands.count,
    }  # fmt: skip
    print(json.dumps(result), flush=True)
    return 0 if reached and not world.collided else 3


def main(argv: Sequence[str] | None = None) -> int:
    from common.bus import BusError

    args = build_parser().parse_args(argv)
    try:
        return run(args)
    except BusError as err:
        print(f"ros2_standin: error: {err}", file=sys.stderr)
        return 1
    except ValueError as err:  # a scenario that cannot be a stand-in robot (or a bad file)
        print(f"ros2_standin: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
