"""Navigator: a goal pose (point, tolerance, heading) instead of the goal cell's centre."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.grid import OccupancyGrid
from common.obstacles import SensedObstacles
from common.robot import Pose, RobotLimits
from services.local_planner.config import NavigatorConfig, PlannerConfig
from services.local_planner.navigator import NavCommand, Navigator

NOTHING = SensedObstacles(time_s=0.0, cells=[], moving=[])
LIMITS = RobotLimits()
DT = 0.1
HEADING_TOLERANCE_RAD = math.radians(NavigatorConfig().goal_heading_tolerance_deg)


def open_grid(size: int = 10) -> OccupancyGrid:
    return OccupancyGrid(np.zeros((size, size), dtype=np.bool_))


def _drive(pose: Pose, v: float, w: float) -> Pose:
    theta = pose.theta + w * DT
    return Pose(pose.x + v * DT * math.cos(theta), pose.y + v * DT * math.sin(theta), theta, v, w)


def run(nav: Navigator, pose: Pose, steps: int = 900) -> tuple[Pose, list[NavCommand]]:
    """Step the navigator with an ideal unicycle until it reports reached (or stuck); a
    replan is answered with the same global path."""
    commands = []
    for k in range(steps):
        command = nav.step(pose, k * DT, NOTHING)
        commands.append(command)
        if command.status in ("reached", "stuck"):
            break
        if command.replan_reason is not None:
            nav.set_global_path(nav.global_path, k * DT, pose)
        pose = _drive(pose, command.v_mps, command.w_rps)
    return pose, commands


def navigator(variant: str = "improved", **goal: object) -> tuple[Navigator, Pose]:
    grid = open_grid()
    config = getattr(PlannerConfig, variant)()
    nav = Navigator(grid, (2, 7), LIMITS, config, 2.5, **goal)  # type: ignore[arg-type]
    path = [(7, 2), (6, 3), (5, 4), (4, 5), (3, 6), (2, 7)]
    nav.set_global_path(path, 0.0)
    start_xy = grid.cell_center_xy((7, 2))
    heading = nav.initial_heading_rad(start_xy) if variant == "improved" else 0.0
    return nav, Pose(*start_xy, heading, 0.0, 0.0)


@pytest.mark.parametrize("variant", ["traditional", "improved"])
def test_the_goal_cell_centre_given_as_a_pose_drives_exactly_as_the_default(variant: str) -> None:
    plain, pose = navigator(variant)
    centre = plain.static_grid.cell_center_xy((2, 7))
    explicit, _ = navigator(variant, goal_xy_m=centre, goal_tolerance_m=0.3)
    _, by_default = run(plain, pose)
    _, as_pose = run(explicit, pose)
    assert [(c.v_mps, c.w_rps, c.status) for c in by_default] == [
        (c.v_mps, c.w_rps, c.status) for c in as_pose
    ]
    assert by_default[-1].status == "reached"


@pytest.mark.parametrize("variant", ["traditional", "improved"])
def test_the_robot_stops_within_the_tolerance_of_the_goal_point_not_the_cell_centre(
    variant: str,
) -> None:
    goal_xy = (7.85, 7.2)  # in cell (2, 7), 0.42 m from its centre (7.5, 7.5)
    nav, pose = navigator(variant, goal_xy_m=goal_xy, goal_tolerance_m=0.1)
    end, commands = run(nav, pose)
    assert commands[-1].status == "reached"
    assert math.dist((end.x, end.y), goal_xy) <= 0.1
    assert math.dist((end.x, end.y), nav.static_grid.cell_center_xy((2, 7))) > 0.3
    assert nav.goal_xy() == goal_xy


def test_a_wider_tolerance_ends_the_mission_farther_from_the_point() -> None:
    nav, pose = navigator(goal_tolerance_m=1.0)
    end, commands = run(nav, pose)
    assert commands[-1].status == "reached"
    centre = nav.static_grid.cell_center_xy((2, 7))
    assert 0.3 < math.dist((end.x, end.y), centre) <= 1.0


@pytest.mark.parametrize("variant", ["traditional", "improved"])
@pytest.mark.parametrize("heading", [math.pi, -math.pi / 2, 0.3])
def test_with_a_goal_heading_the_robot_turns_in_place_to_it_before_reaching(
    variant: str, heading: float
) -> None:
    goal_xy = (7.5, 7.5)
    nav, pose = navigator(variant, goal_xy_m=goal_xy, goal_theta_rad=heading)
    end, commands = run(nav, pose)
    assert commands[-1].status == "reached"
    error = (end.theta - heading + math.pi) % (2 * math.pi) - math.pi
    assert abs(error) <= HEADING_TOLERANCE_RAD
    assert abs(end.w) <= LIMITS.yaw_accel_rps2 * DT + 1e-9 and end.v == 0.0
    assert math.dist((end.x, end.y), goal_xy) <= 0.3 + 0.05  # the approach stops at the point
    turning = [c for c in commands if c.status == "following" and c.v_mps == 0.0]
    assert turning, "the robot turned in place at the goal"
    assert all(abs(c.w_rps) <= LIMITS.max_yaw_rate_rps + 1e-9 for c in commands)
