"""`antnav up --ros2 ENDPOINT --no-sim`: antnav drives a stand-in ROS 2 robot it only sees
through ROS topics, around an obstacle its /map does not have."""

from __future__ import annotations

import contextlib
import json
import math
import queue
import signal
import subprocess
import sys
import threading
import time

import numpy as np
from rosbags.typesys import Stores, get_typestore

from tests.ros2.standin_robot import StandInRobot
from tests.ros2.test_bridge_service import GOAL_KEY, goal_pose_cdr, ros_system
from tests.services.helpers import REPO

STORE = get_typestore(Stores.ROS2_JAZZY)
READY_S = 120.0
MISSION_S = 180.0


def room() -> tuple[np.ndarray, np.ndarray]:
    """A 12 m × 6 m walled room of 0.5 m cells; the true world also has a 1 m box on the
    straight line from the start to the goal."""
    known = np.zeros((12, 24), dtype=bool)
    known[0, :] = known[-1, :] = known[:, 0] = known[:, -1] = True
    world = known.copy()
    world[5:7, 11:13] = True  # x 5.5–6.5 m, y 2.5–3.5 m
    return known, world


def lines(stream: object, into: queue.Queue[str]) -> None:
    for line in stream:  # type: ignore[attr-defined]
        into.put(line)


def test_antnav_drives_a_ros_robot_to_its_goal_around_an_unmapped_box() -> None:
    known, world = room()
    with ros_system() as (endpoint, peer):
        robot = StandInRobot(peer, known, world, 0.5, (1.5, 3.0, 0.0))
        robot.publish_map()  # before antnav starts: the bridge must get it as a late joiner
        robot.start()
        process = subprocess.Popen(
            [sys.executable, "-m", "antnav.cli", "up", "--ros2", endpoint, "--no-sim",
             "--scenario", "sample-small", "--no-record", "--json"],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        out: queue.Queue[str] = queue.Queue()
        err: queue.Queue[str] = queue.Queue()
        for stream, into in ((process.stdout, out), (process.stderr, err)):
            threading.Thread(target=lines, args=(stream, into), daemon=True).start()
        try:
            deadline = time.monotonic() + READY_S
            said: list[str] = []
            while not any("ready; driving" in line for line in said):
                assert time.monotonic() < deadline, "".join(said)
                assert process.poll() is None, "".join(said)
                with contextlib.suppress(queue.Empty):
                    said.append(err.get(timeout=1.0))
            peer.put(GOAL_KEY, goal_pose_cdr(10.5, 3.0))
            ended = json.loads(out.get(timeout=MISSION_S))
        finally:
            process.send_signal(signal.SIGINT)
            code = process.wait(timeout=60)
            robot.stop()
    assert ended["status"] == "reached", ended
    assert math.hypot(robot.x - 10.5, robot.y - 3.0) < 0.6
    assert robot.closest_m > 0.1  # never touched a wall or the unmapped box
    assert code == 0
