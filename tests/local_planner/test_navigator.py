"""Navigator: the no-progress recovery (turn away, back off) and giving up as stuck."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate, SensedObstacles
from common.robot import Pose, RobotLimits
from services.local_planner.behaviours.cooperation import PeerPrediction
from services.local_planner.config import DWAConfig, NavigatorConfig
from services.local_planner.kernels import MOVING_COLUMNS
from services.local_planner.navigator import Navigator

DEFAULTS = NavigatorConfig()
MAX_STALLS = DEFAULTS.progress.max_stalls
PROGRESS_WINDOW_S = DEFAULTS.progress.window_s
RECOVERY_DISTANCE_M = DEFAULTS.recovery.distance_m

NOTHING = SensedObstacles(time_s=0.0, cells=[], moving=[])


def grid_with_block(size: int = 10) -> OccupancyGrid:
    blocked = np.zeros((size, size), dtype=np.bool_)
    blocked[4, 5] = True  # the square x ∈ [5, 6], y ∈ [5, 6] (rows count down from the top)
    return OccupancyGrid(blocked)


def navigator(variant: str = "traditional") -> Navigator:
    grid = grid_with_block()
    config = DWAConfig.traditional() if variant == "traditional" else DWAConfig.improved()
    nav = Navigator(grid, (0, 9), RobotLimits(), config)
    nav.set_global_path([(9, 0), (8, 1), (7, 2), (6, 3), (5, 4), (4, 4), (3, 5), (2, 6)], 0.0)
    return nav


def test_the_escape_heading_points_away_from_the_nearest_obstacle() -> None:
    nav = navigator()
    x0, x1, y0, y1 = 5.0, 6.0, 5.0, 6.0
    assert nav.static_grid.xy_to_cell(5.5, 5.5) == (4, 5)
    left = nav.escape_heading_rad(x0 - 0.2, 0.5 * (y0 + y1))
    above = nav.escape_heading_rad(0.5 * (x0 + x1), y1 + 0.2)
    corner = nav.escape_heading_rad(x0 - 0.1, y1 + 0.1)
    assert left == pytest.approx(math.pi, abs=0.05)
    assert above == pytest.approx(math.pi / 2, abs=0.05)
    assert corner == pytest.approx(3 * math.pi / 4, abs=0.1)
    assert nav.escape_heading_rad(1.5, 1.5) == pytest.approx(math.pi / 4)  # off the map edges
    open_map = Navigator(
        OccupancyGrid(np.zeros((20, 20), dtype=np.bool_)), (0, 19), RobotLimits(),
        DWAConfig.traditional(),
    )  # fmt: skip
    assert open_map.escape_heading_rad(10.0, 10.0) is None  # nothing within the field's horizon


def test_after_no_progress_the_robot_replans_turns_away_and_backs_off() -> None:
    nav = navigator()
    wedged = Pose(4.9, 6.02, 0.68, 0.0, 0.0)  # at the square's corner, facing past it
    nav.step(wedged, 0.0, NOTHING)
    command = nav.step(wedged, PROGRESS_WINDOW_S, NOTHING)
    assert command.status == "replanning" and command.replan_reason == "no progress"
    escape = nav.escape_heading_rad(wedged.x, wedged.y)
    assert escape is not None and math.cos(escape) < 0.0  # away from the square, to the left
    nav.set_global_path(nav.global_path, PROGRESS_WINDOW_S, wedged)

    pose, t, dt = wedged, PROGRESS_WINDOW_S, 0.1
    statuses = []
    for _ in range(200):
        command = nav.step(pose, t, NOTHING)
        statuses.append(command.status)
        if command.status != "recovering":
            break
        pose = _drive(pose, command.v_mps, command.w_rps, dt)
        t += dt
    assert statuses[0] == "recovering" and statuses[-1] != "recovering"
    turned = (pose.theta - escape + math.pi) % (2 * math.pi) - math.pi
    assert abs(turned) <= math.radians(10.0) + 0.05
    assert math.dist((pose.x, pose.y), (wedged.x, wedged.y)) >= RECOVERY_DISTANCE_M - 0.05
    field = nav.planner.clearance_field(nav.known_grid)
    from services.local_planner.rollout import field_clearance_m

    assert field_clearance_m(field, pose.x, pose.y) > field_clearance_m(field, wedged.x, wedged.y)


def test_a_recovery_cut_short_by_a_moving_obstacle_leaves_the_next_one_its_turn() -> None:
    from common.obstacles import MovingObstacleEstimate

    nav = navigator()
    wedged = Pose(4.9, 6.02, 0.68, 0.0, 0.0)
    nav.step(wedged, 0.0, NOTHING)
    nav.step(wedged, PROGRESS_WINDOW_S, NOTHING)
    nav.set_global_path(nav.global_path, PROGRESS_WINDOW_S, wedged)
    pose, t = wedged, PROGRESS_WINDOW_S
    while nav.recovery.from_xy is None:  # turn until the back-off starts
        command = nav.step(pose, t, NOTHING)
        pose, t = _drive(pose, command.v_mps, command.w_rps, 0.1), t + 0.1
    far = MovingObstacleEstimate(0, 9.0, 1.0, 0.0, 0.1, "disc", 0.2)
    nav.step(pose, t, SensedObstacles(time_s=t, cells=[], moving=[far]))
    assert not nav.recovery.active and nav.recovery.from_xy is None
    wedged_again = Pose(4.9, 6.02, 0.68, 0.0, 0.0)  # back at the corner, facing past it
    nav.progress.stall_xy = None
    nav.progress.anchor_xy = None
    nav.step(wedged_again, t, NOTHING)
    nav.step(wedged_again, t + PROGRESS_WINDOW_S, NOTHING)
    nav.set_global_path(nav.global_path, t + PROGRESS_WINDOW_S, wedged_again)
    command = nav.step(wedged_again, t + PROGRESS_WINDOW_S, NOTHING)
    assert command.status == "recovering" and command.v_mps == 0.0 and command.w_rps != 0.0


def test_no_progress_again_and_again_at_one_place_gives_up_as_stuck_and_says_where() -> None:
    nav = navigator()
    still = Pose(2.5, 2.5, 0.0, 0.0, 0.0)
    t = 0.0
    nav.step(still, t, NOTHING)
    for stall in range(1, MAX_STALLS + 1):
        t += PROGRESS_WINDOW_S
        command = nav.step(still, t, NOTHING)
        if stall < MAX_STALLS:
            assert command.status == "replanning", stall
            nav.set_global_path(nav.global_path, t, still)
    assert command.status == "stuck"
    assert command.replan_reason is not None
    assert "(2.50, 2.50)" in command.replan_reason


def test_stalls_while_another_robot_moves_near_do_not_count_toward_stuck() -> None:
    """A fleet's congestion passes: waiting while robots drive by near the robot (found
    in random 16-robot fleets: a robot given up as stuck 2 m from its goal in open space,
    after stalls among robots passing, its own path through a parked robot's cell)."""
    nav = navigator()
    still = Pose(2.5, 2.5, 0.0, 0.0, 0.0)
    passer = MovingObstacleEstimate(id=7, x=3.5, y=3.0, vx=0.6, vy=0.0, shape="disc", size_m=0.2)
    passing = SensedObstacles(time_s=0.0, cells=[], moving=[passer])
    fleet = PeerPrediction([], np.empty((0, MOVING_COLUMNS)), ("other",))
    t = 0.0
    nav.step(still, t, NOTHING, fleet)
    for stall in range(1, 2 * MAX_STALLS + 1):
        nav.step(still, t + 1.0, passing, fleet)  # a robot drives by within the window
        t += PROGRESS_WINDOW_S
        command = nav.step(still, t, NOTHING, fleet)
        assert command.status == "replanning", stall
        nav.set_global_path(nav.global_path, t, still)
    for stall in range(1, MAX_STALLS + 1):  # nothing moves near any more: they count
        t += PROGRESS_WINDOW_S
        command = nav.step(still, t, NOTHING, fleet)
        if stall < MAX_STALLS:
            assert command.status == "replanning", stall
            nav.set_global_path(nav.global_path, t, still)
    assert command.status == "stuck"
    single = navigator()  # no fleet: an obstacle moving near is no excuse
    single.step(still, 0.0, NOTHING)
    for stall in range(1, MAX_STALLS + 1):
        single.step(still, (stall - 1) * PROGRESS_WINDOW_S + 1.0, passing)
        command = single.step(still, stall * PROGRESS_WINDOW_S, NOTHING)
        if stall < MAX_STALLS:
            single.set_global_path(single.global_path, stall * PROGRESS_WINDOW_S, still)
    assert command.status == "stuck"


def _drive(pose: Pose, v: float, w: float, dt: float) -> Pose:
    if abs(w) < 1e-12:
        return Pose(
            pose.x + v * dt * math.cos(pose.theta), pose.y + v * dt * math.sin(pose.theta),
            pose.theta, v, w,
        )  # fmt: skip
    x = pose.x + v / w * (math.sin(pose.theta + w * dt) - math.sin(pose.theta))
    y = pose.y - v / w * (math.cos(pose.theta + w * dt) - math.cos(pose.theta))
    return Pose(x, y, pose.theta + w * dt, v, w)


def test_a_cell_sensed_on_the_segment_being_driven_blocks_the_path_of_the_improved_dwa() -> None:
    grid = OccupancyGrid(np.zeros((10, 10), dtype=np.bool_))
    nav = Navigator(grid, (9, 9), RobotLimits(), DWAConfig.improved())
    nav.set_global_path([(r, r) for r in range(10)], 0.0)  # pruned: one straight segment
    assert nav.followed_nodes == [(0, 0), (9, 9)]
    nav.step(Pose(*grid.cell_center_xy((1, 1)), -math.pi / 4, 0.0, 0.0), 0.0, NOTHING)
    ahead = SensedObstacles(time_s=0.1, cells=[(5, 5)], moving=[])  # on the diagonal, ahead
    command = nav.step(Pose(*grid.cell_center_xy((1, 1)), -math.pi / 4, 0.0, 0.0), 0.1, ahead)
    assert command.status == "replanning"
    assert command.replan_reason == "path blocked by a newly sensed cell"


def test_the_sensing_speed_limit_stops_the_robot_within_the_detection_radius() -> None:
    from services.local_planner.navigator import sensing_speed_limit_mps

    limits = RobotLimits()  # 1.5 m/s, braking 0.5 m/s²
    v = sensing_speed_limit_mps(2.5, limits, 0.1, obstacle_speed_mps=0.5)
    stop_s = v / limits.decel_mps2
    assert v * v / (2 * limits.decel_mps2) + 0.5 * stop_s + 0.1 == pytest.approx(2.5)
    assert v == pytest.approx(1.128, abs=1e-3)
    assert sensing_speed_limit_mps(5.0, limits, 0.1) == limits.max_speed_mps  # far enough
    assert sensing_speed_limit_mps(0.05, limits, 0.1) == 0.0


def test_the_safety_margin_gives_way_in_one_cell_passages_and_the_speed_follows() -> None:
    from services.local_planner.navigator import margin_speed_limit_mps, passage_margin_m

    assert passage_margin_m(1.0, 0.0, 0.1) == 0.1  # the paper: unchanged
    assert passage_margin_m(0.5, 0.15, 0.1) == pytest.approx(0.05)  # half the 0.1 m slack
    assert passage_margin_m(0.5, 0.3, 0.1) == 0.01  # a robot wider than the cell: floor
    # poses checked every 0.1 s cover the swept path: (v + 0.5)·0.1/2 ≤ 0.05 → v ≤ 0.5
    assert margin_speed_limit_mps(0.05, 0.1) == pytest.approx(0.5)
    grid = OccupancyGrid(np.zeros((10, 10), dtype=np.bool_), cell_size_m=0.5)
    nav = Navigator(grid, (9, 9), RobotLimits(radius_m=0.15), DWAConfig.improved())
    assert nav.config.collision.safety_margin_m == pytest.approx(0.05)
    assert nav.planner.config.collision.safety_margin_m == pytest.approx(0.05)
    paper = Navigator(grid_with_block(), (0, 9), RobotLimits(), DWAConfig.improved())
    assert paper.config.collision.safety_margin_m == 0.1 and paper.speed_caps.cap_mps is None
