"""DWAPlanner: rejection, braking, closed-loop driving, moving obstacles, sub-goals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate
from common.robot import Pose, RobotLimits
from services.local_planner.config import DWAConfig
from services.local_planner.dwa import (
    DWAPlanner,
    SubgoalTracker,
    initial_heading,
    nodes_within_lookahead,
    warm_up,
)
from services.local_planner.rollout import field_clearance_m, pack_moving, pose_clearance_m, rollout

LIMITS = RobotLimits()


def open_grid(size: int = 20) -> OccupancyGrid:
    return OccupancyGrid(np.zeros((size, size), dtype=np.bool_))


def drive(pose: Pose, v_mps: float, w_rps: float, dt_s: float) -> Pose:
    """Exact arc integration of one control period (independent of the planner's code)."""
    if abs(w_rps) < 1e-12:
        x = pose.x + v_mps * dt_s * math.cos(pose.theta)
        y = pose.y + v_mps * dt_s * math.sin(pose.theta)
    else:
        x = pose.x + v_mps / w_rps * (math.sin(pose.theta + w_rps * dt_s) - math.sin(pose.theta))
        y = pose.y - v_mps / w_rps * (math.cos(pose.theta + w_rps * dt_s) - math.cos(pose.theta))
    return Pose(x, y, pose.theta + w_rps * dt_s, v_mps, w_rps)


def command_collides(
    planner: DWAPlanner,
    grid: OccupancyGrid,
    pose: Pose,
    v: float,
    w: float,
    moving: list[MovingObstacleEstimate],
    collision_m: float,
) -> bool:
    window = planner.config.window
    result = rollout(
        pose.x,
        pose.y,
        pose.theta,
        np.array([v]),
        np.array([w]),
        window.rollout_step_s,
        window.rollout_steps,
        planner.clearance_field(grid),
        pack_moving(moving),
        collision_m,
    )
    return bool(result.collided[0])


def test_a_colliding_trajectory_is_never_chosen_even_when_its_other_scores_are_best() -> None:
    grid = open_grid().with_blocked([open_grid().xy_to_cell(4.5, 10.5)])  # square x ∈ [4, 5]
    # Only heading and velocity count: driving straight at full speed is best on both.
    config = DWAConfig(c2_clearance=0.0, c4_target_distance=0.0, c5_global_path=0.0)
    planner = DWAPlanner(config, LIMITS)
    pose = Pose(2.5, 10.5, 0.0, 0.5, 0.0)
    result = planner.compute_velocity_command(pose, grid, [], (10.5, 10.5))
    best_otherwise = (0.5 + LIMITS.accel_mps2 * config.control_period_s, 0.0)
    assert command_collides(planner, grid, pose, *best_otherwise, [], result.collision_distance_m)
    assert result.admissible
    assert 0 < result.admissible_count < result.samples_evaluated
    assert (result.v_mps, result.w_rps) != pytest.approx(best_otherwise)
    assert not command_collides(
        planner, grid, pose, result.v_mps, result.w_rps, [], result.collision_distance_m
    )


def test_nothing_admissible_gives_the_maximum_braking_command() -> None:
    blocked = np.zeros((20, 20), dtype=np.bool_)
    blocked[:, 4] = True  # a wall x ∈ [4, 5] across the map, 1 m ahead
    planner = DWAPlanner(DWAConfig.improved(), LIMITS)
    pose = Pose(3.0, 10.5, 0.0, 1.0, 0.05)
    result = planner.compute_velocity_command(pose, OccupancyGrid(blocked), [], (18.5, 10.5))
    assert not result.admissible
    assert result.admissible_count == 0
    assert result.samples_evaluated >= 441
    assert (result.v_mps, result.w_rps) == (pytest.approx(0.95), 0.0)
    assert result.trajectory.shape == (31, 3)


def test_scores_of_the_chosen_trajectory_are_reported_per_term() -> None:
    planner = DWAPlanner(DWAConfig.improved(), LIMITS)
    nodes = np.array([[i + 0.5, i + 0.5] for i in range(20)])
    result = planner.compute_velocity_command(
        Pose(0.5, 0.5, 0.78, 0.3, 0.0), open_grid(), [], (19.5, 19.5), nodes[1:]
    )
    weights = planner.config.critics.weights()
    normalised = vars(result.normalised_scores)
    assert all(0.0 <= value <= 1.0 for value in normalised.values())
    assert result.total_score == pytest.approx(sum(weights[n] * normalised[n] for n in weights))
    assert result.raw_scores.velocity == result.v_mps
    assert result.raw_scores.target_distance < 0.0


@pytest.mark.parametrize("variant", ["improved", "traditional"])
def test_closed_loop_crosses_an_open_map_corner_to_corner_without_touching_blocked_cells(
    variant: str,
) -> None:
    grid = open_grid()
    limits = RobotLimits(radius_m=0.2)
    planner = DWAPlanner(
        DWAConfig.improved() if variant == "improved" else DWAConfig.traditional(), limits
    )
    start, goal = (0.5, 0.5), (19.5, 19.5)
    cell_path = np.array([[i + 0.5, i + 0.5] for i in range(20)])  # the global planner's diagonal
    cell_tracker = SubgoalTracker(cell_path, acceptance_radius_m=0.5)
    if variant == "improved":
        heading_tracker = SubgoalTracker(np.array([start, goal]), acceptance_radius_m=0.5)
        theta0 = initial_heading(start, goal)
    else:
        heading_tracker, theta0 = cell_tracker, 0.0  # unpruned path, fixed initial heading
    pose = Pose(*start, theta0)
    field = planner.clearance_field(grid)
    for _ in range(2000):
        cell_tracker.update(pose.x, pose.y)
        heading_tracker.update(pose.x, pose.y)
        result = planner.compute_velocity_command(
            pose, grid, [], heading_tracker.current_xy_m, cell_tracker.nodes_ahead()
        )
        assert result.admissible
        pose = drive(pose, result.v_mps, result.w_rps, planner.config.window.control_period_s)
        assert grid.is_free(grid.xy_to_cell(pose.x, pose.y))
        assert field_clearance_m(field, pose.x, pose.y) > limits.radius_m
        if math.hypot(pose.x - goal[0], pose.y - goal[1]) <= 0.5:
            break
    else:
        pytest.fail(f"{variant} DWA did not reach the goal; stopped at {pose}")


def test_moving_obstacle_prediction_changes_the_chosen_command() -> None:
    grid = open_grid()
    planner = DWAPlanner(DWAConfig.improved(), LIMITS)
    pose = Pose(2.5, 10.5, 0.0, 0.5, 0.0)
    target = (17.5, 10.5)
    nodes = np.array([[x + 0.5, 10.5] for x in range(3, 18)])
    # A disc 1.5 m ahead, just beside the path: parked, it blocks driving straight; driving
    # north at 0.4 m/s it is long gone when the robot gets there.
    parked = MovingObstacleEstimate(7, 4.0, 10.3, 0.0, 0.0, "disc", 0.2)
    leaving = MovingObstacleEstimate(7, 4.0, 10.3, 0.0, 0.4, "disc", 0.2)
    if_parked = planner.compute_velocity_command(pose, grid, [parked], target, nodes)
    if_leaving = planner.compute_velocity_command(pose, grid, [leaving], target, nodes)
    assert if_parked.admissible and if_leaving.admissible
    assert if_leaving.w_rps == 0.0
    assert command_collides(planner, grid, pose, if_leaving.v_mps, 0.0, [parked], 0.1)
    assert if_parked.w_rps > 0.0  # turns away, north
    assert not command_collides(
        planner, grid, pose, if_parked.v_mps, if_parked.w_rps, [parked], 0.1
    )


def test_an_obstacle_predicted_to_cross_the_path_is_avoided_before_it_arrives() -> None:
    grid = open_grid()
    planner = DWAPlanner(DWAConfig.improved(), LIMITS)
    pose = Pose(2.5, 10.5, 0.0, 0.5, 0.0)
    target = (17.5, 10.5)
    nodes = np.array([[x + 0.5, 10.5] for x in range(3, 18)])
    # 1.4 m north of the path now; driving south at 0.4 m/s it crosses just ahead of the robot.
    crossing = MovingObstacleEstimate(7, 3.7, 11.9, 0.0, -0.4, "disc", 0.5)
    parked = MovingObstacleEstimate(7, 3.7, 11.9, 0.0, 0.0, "disc", 0.5)
    if_parked = planner.compute_velocity_command(pose, grid, [parked], target, nodes)
    if_crossing = planner.compute_velocity_command(pose, grid, [crossing], target, nodes)
    assert if_parked.admissible and if_parked.w_rps == 0.0
    assert command_collides(planner, grid, pose, if_parked.v_mps, 0.0, [crossing], 0.1)
    # No sampled arc escapes it within the window, so the robot brakes now.
    assert not if_crossing.admissible
    assert if_crossing.v_mps == pytest.approx(0.45)


def test_a_robot_already_inside_its_margin_can_still_drive_out() -> None:
    grid = open_grid().with_blocked([open_grid().xy_to_cell(10.5, 10.5)])  # square x ∈ [10, 11]
    planner = DWAPlanner(DWAConfig.improved(), LIMITS)  # point robot, 0.1 m margin
    pose = Pose(9.95, 10.5, math.pi, 0.0, 0.0)  # 0.05 m from the square, facing away
    assert pose_clearance_m(planner.clearance_field(grid), pack_moving([]), pose.x, pose.y) == (
        pytest.approx(0.05)
    )
    result = planner.compute_velocity_command(pose, grid, [], (2.5, 10.5))
    assert result.admissible
    assert result.collision_distance_m == pytest.approx(0.025)
    assert result.v_mps > 0.0


def test_the_clearance_field_is_cached_by_grid_identity() -> None:
    planner = DWAPlanner(DWAConfig.improved(), LIMITS)
    grid = open_grid()
    field = planner.clearance_field(grid)
    assert planner.clearance_field(grid) is field
    sensed = grid.with_blocked([(5, 5)])
    assert planner.clearance_field(sensed) is not field


def test_traditional_dwa_ignores_the_global_path_nodes() -> None:
    planner = DWAPlanner(DWAConfig.traditional(), LIMITS)
    pose = Pose(5.5, 5.5, 0.3, 0.6, 0.1)
    without = planner.compute_velocity_command(pose, open_grid(), [], (15.5, 8.5))
    with_nodes = planner.compute_velocity_command(
        pose, open_grid(), [], (15.5, 8.5), np.array([[5.5, 15.5], [6.5, 16.5]])
    )
    assert (without.v_mps, without.w_rps) == (with_nodes.v_mps, with_nodes.w_rps)
    assert without.raw_scores.global_path == 0.0


def test_initial_heading_points_from_the_start_to_the_first_subgoal() -> None:
    assert initial_heading((1.0, 1.0), (2.0, 2.0)) == pytest.approx(math.pi / 4)
    assert initial_heading((1.0, 1.0), (0.0, 1.0)) == pytest.approx(math.pi)
    assert initial_heading((1.0, 1.0), (1.0, -3.0)) == pytest.approx(-math.pi / 2)


def test_subgoal_tracker_advances_on_reaching_or_passing_a_node_and_stops_at_the_last() -> None:
    tracker = SubgoalTracker(np.array([[0.5, 0.5], [5.5, 0.5], [5.5, 5.5]]), 0.5)
    assert tracker.update(0.5, 0.5) == 1  # on the start node
    assert tracker.update(3.0, 0.9) == 1
    assert tracker.update(5.2, 0.6) == 2  # within the acceptance radius
    tracker = SubgoalTracker(np.array([[0.5, 0.5], [5.5, 0.5], [5.5, 5.5]]), 0.5)
    assert tracker.update(5.7, -0.6) == 2  # passed node 1 (beyond it along the segment)
    assert tracker.update(5.5, 9.0) == 2  # the goal is never skipped
    assert tracker.is_final
    assert tracker.current_xy_m == (5.5, 5.5)
    assert tracker.nodes_ahead().tolist() == [[5.5, 5.5]]


def test_nodes_within_lookahead_keep_the_leading_part_of_the_path() -> None:
    nodes = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [2.0, 5.0]])
    assert nodes_within_lookahead(nodes, 3.0).tolist() == nodes[:4].tolist()
    assert nodes_within_lookahead(nodes[:1], 0.0).tolist() == [[0.0, 0.0]]


def test_warm_up_compiles_and_runs() -> None:
    warm_up()


def test_a_robot_at_rest_in_a_lane_escapes_an_oncoming_obstacle_by_speeding_up() -> None:
    # At rest on y = 5, facing north; a disc comes along y = 5 from the east at 0.4 m/s.
    # No window sample (≤ 0.02 m/s from rest) held for 3 s leaves the lane, and braking
    # is run into: only a plan that speeds up north (the escape search) gets out.
    grid = open_grid()
    planner = DWAPlanner(DWAConfig.improved(), LIMITS)
    pose, t, dt = Pose(10.0, 5.0, math.pi / 2, 0.0, 0.0), 0.0, 0.1
    escaped = False
    for _ in range(120):
        disc = MovingObstacleEstimate(0, 13.5 - 0.4 * t, 5.0, -0.4, 0.0, "disc", 0.4)
        assert math.hypot(pose.x - disc.x, pose.y - disc.y) > 0.4, f"run over at t = {t:.1f}"
        result = planner.compute_velocity_command(pose, grid, [disc], (10.0, 15.0))
        escaped |= result.continued
        pose = drive(pose, result.v_mps, result.w_rps, dt)
        t += dt
    assert escaped
    assert pose.y > 6.0
