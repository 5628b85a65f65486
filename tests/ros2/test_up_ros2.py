"""`antnav up --ros2 ENDPOINT`: the simulated mission, watched and driven from a ROS 2 side."""

from __future__ import annotations

import json
import subprocess
import sys

from rosbags.typesys import Stores, get_typestore

from tests.ros2.test_bridge_service import PATH_KEY, TWIST_KEY, ros_system, samples
from tests.services.helpers import REPO

STORE = get_typestore(Stores.ROS2_JAZZY)
FLEET = "sim/scenarios/fleet/fleet-open-crossing.toml"


def test_a_mission_under_up_publishes_every_command_and_the_plan_to_ros() -> None:
    with ros_system() as (endpoint, peer):
        twists, twist_sub = samples(peer, TWIST_KEY)
        plans, plan_sub = samples(peer, PATH_KEY.format(topic="plan"))
        result = subprocess.run(
            [sys.executable, "-m", "antnav.cli", "up", "--scenario", "sample-small",
             "--ros2", endpoint, "--no-record", "--json", "--quiet"],
            cwd=REPO, capture_output=True, text=True, timeout=600,
        )  # fmt: skip
        twist_sub.undeclare()
        plan_sub.undeclare()
    assert result.returncode == 0, result.stderr[-2000:]
    outcome = json.loads(result.stdout)
    assert outcome["reached"] and outcome["collisions"] == 0
    # every tick's command (a lockstep run drops none), and the first global path
    assert twists.qsize() >= outcome["steps"]
    assert plans.qsize() >= 1
    plan = STORE.deserialize_cdr(plans.get().payload.to_bytes(), "nav_msgs/msg/Path")
    assert len(plan.poses) >= 2 and plan.header.frame_id == "map"
    speeds = [
        STORE.deserialize_cdr(twists.get().payload.to_bytes(), "geometry_msgs/msg/Twist").linear.x
        for _ in range(twists.qsize())
    ]
    assert max(speeds) > 0.1


def test_up_refuses_ros2_for_a_fleet() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "up", "--scenario", FLEET,
         "--ros2", "tcp/127.0.0.1:1", "--no-record"],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2
    assert "--ros2" in result.stderr and "Traceback" not in result.stderr
