"""Every behaviour beyond the paper can be switched off; the paper's DWA is what remains."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate, SensedObstacles
from common.paths import prune_path
from common.robot import Pose, RobotLimits
from services.local_planner.braking_plans import BrakingPlans
from services.local_planner.config import PlannerConfig
from services.local_planner.critics import (
    clearance_critic,
    heading_critic,
    normalise,
    velocity_critic,
)
from services.local_planner.dwa import DWAPlanner
from services.local_planner.navigator import Navigator
from services.local_planner.rollout import pack_moving, rollout
from services.local_planner.window import braking_admissible, dynamic_window, sample_velocities

LIMITS = RobotLimits()
ADDITIONS = sorted(PlannerConfig().additions())


def without(config: PlannerConfig, name: str) -> PlannerConfig:
    return config.without(name)


def open_grid(size: int = 12) -> OccupancyGrid:
    return OccupancyGrid(np.zeros((size, size), dtype=np.bool_))


@pytest.mark.parametrize("variant", ["traditional", "improved"])
@pytest.mark.parametrize("name", ADDITIONS)
def test_each_addition_switches_off_alone_and_the_stack_still_drives(
    variant: str, name: str
) -> None:
    config = without(getattr(PlannerConfig, variant)(), name)
    assert config.additions() == {other: other != name for other in ADDITIONS}
    grid = open_grid().with_blocked([(5, 6)])
    nav = Navigator(grid, (1, 10), LIMITS, config, detection_radius_m=2.5)
    nav.set_global_path([(10, c) for c in range(1, 11)] + [(r, 10) for r in range(9, 0, -1)], 0.0)
    pose = Pose(*grid.cell_center_xy((10, 1)), 0.0, 0.0, 0.0)
    for k in range(20):
        disc = MovingObstacleEstimate(0, 6.0 - 0.4 * 0.1 * k, 1.5, -0.4, 0.0, "disc", 0.3)
        command = nav.step(pose, 0.1 * k, SensedObstacles(time_s=0.1 * k, cells=[], moving=[disc]))
        assert command.status in ("following", "braking")
        pose = Pose(pose.x + command.v_mps * 0.1, pose.y, pose.theta, command.v_mps, command.w_rps)


def test_the_papers_dwa_runs_the_eq_4_3_critics_and_only_braking_as_its_fallback() -> None:
    planner = DWAPlanner(PlannerConfig.paper(), LIMITS)
    assert planner.critic_names == ["heading", "clearance", "velocity"]
    assert planner.fallback_names == ["brake"]
    improved = DWAPlanner(PlannerConfig.paper("improved"), LIMITS)
    assert improved.critic_names == [
        "heading", "clearance", "velocity", "target_distance", "global_path",
    ]  # fmt: skip
    shipped = DWAPlanner(PlannerConfig.improved(), LIMITS)
    assert shipped.critic_names[-2:] == ["moving_way", "passive_safety"]


def test_the_papers_dwa_picks_the_eq_4_3_maximum_over_the_admissible_samples() -> None:
    grid = open_grid(20).with_blocked([(9, 8), (10, 8)])  # a wall ahead, right of the target line
    moving = [MovingObstacleEstimate(0, 9.0, 13.0, 0.0, -0.4, "disc", 0.4)]
    pose, target = Pose(6.3, 10.2, 0.2, 0.6, 0.05), (17.5, 10.5)
    config = PlannerConfig.paper()
    result = DWAPlanner(config, LIMITS).compute_velocity_command(pose, grid, moving, target)

    window = config.window
    box = dynamic_window(pose.v, pose.w, LIMITS, window.control_period_s)
    v, w = sample_velocities(
        box, window.v_samples, window.w_samples, pose.v, pose.w, LIMITS, window.control_period_s
    )
    planner = DWAPlanner(config, LIMITS)
    field = planner.clearance_field(grid)
    trajectories = rollout(
        pose.x, pose.y, pose.theta, v, w, window.rollout_step_s, window.rollout_steps, field,
        pack_moving(moving), LIMITS.radius_m + config.collision.safety_margin_m,
    )  # fmt: skip
    ok = ~trajectories.collided & braking_admissible(v, w, trajectories.free_arc_m, LIMITS)
    assert 0 < ok.sum() < ok.size
    c = config.critics
    total = (
        c.heading.weight * normalise(heading_critic(
            trajectories.end_x_m[ok], trajectories.end_y_m[ok], trajectories.end_theta_rad[ok],
            target,
        ))
        + c.clearance.weight * normalise(clearance_critic(trajectories.min_clearance_m[ok], 2.0))
        + c.velocity.weight * normalise(velocity_critic(v[ok]))
    )  # fmt: skip
    best = int(np.argmax(total))
    assert (result.v_mps, result.w_rps) == (v[ok][best], w[ok][best])
    assert result.total_score == pytest.approx(total[best])
    assert not (result.threatened or result.evasive or result.continued)


def test_without_margin_relief_a_robot_inside_its_margin_keeps_the_whole_margin() -> None:
    relieved = DWAPlanner(PlannerConfig.improved(), LIMITS)
    strict = DWAPlanner(without(PlannerConfig.improved(), "margin_relief"), LIMITS)
    assert relieved.collision_distance_m(0.05) == pytest.approx(0.025)
    assert strict.collision_distance_m(0.05) == pytest.approx(0.1)


def test_without_the_turn_back_prediction_braking_plans_see_only_the_observed_velocity() -> None:
    packed = pack_moving([MovingObstacleEstimate(0, 5.0, 5.0, 0.4, 0.0, "disc", 0.3)])
    field = DWAPlanner(PlannerConfig(), LIMITS).clearance_field(open_grid())
    pose = Pose(1.0, 1.0, 0.0, 0.0, 0.0)
    for config, rows in (
        (PlannerConfig(), 2),
        (without(PlannerConfig(), "turn_back_prediction"), 1),
    ):
        plans = BrakingPlans(config.window, config.braking_plan, LIMITS, pose, field, packed, 0.1)
        assert plans._moving.shape[0] == rows


def test_without_the_escape_search_the_lane_robot_never_follows_a_searched_plan() -> None:
    grid = open_grid(20)
    for name, escapes in (("kept_braking_plan", True), ("escape_search", False)):
        planner = DWAPlanner(without(PlannerConfig.improved(), name), LIMITS)
        pose, t, used = Pose(10.0, 5.0, math.pi / 2, 0.0, 0.0), 0.0, set()
        for _ in range(60):
            disc = MovingObstacleEstimate(0, 13.5 - 0.4 * t, 5.0, -0.4, 0.0, "disc", 0.4)
            result = planner.compute_velocity_command(pose, grid, [disc], (10.0, 15.0))
            used.add(result.fallback)
            theta = pose.theta + result.w_rps * 0.1
            x = pose.x + result.v_mps * 0.1 * math.cos(theta)
            y = pose.y + result.v_mps * 0.1 * math.sin(theta)
            pose, t = Pose(x, y, theta, result.v_mps, result.w_rps), t + 0.1
        assert ("escape_search" in used) == escapes
        assert name not in used


def test_navigator_behaviours_switched_off_leave_the_dwa_as_the_paper_runs_it() -> None:
    small_cells = OccupancyGrid(np.zeros((10, 10), dtype=np.bool_), cell_size_m=0.5)
    robot = RobotLimits(radius_m=0.15)
    on = Navigator(small_cells, (9, 9), robot, PlannerConfig.improved(), detection_radius_m=2.5)
    off = Navigator(small_cells, (9, 9), robot, PlannerConfig.paper("improved"), 2.5)
    assert on.config.collision.safety_margin_m == pytest.approx(0.05)
    assert on.speed_caps.cap_mps is not None
    assert off.config.collision.safety_margin_m == 0.1 and off.speed_caps.cap_mps is None
    pose = Pose(1.0, 1.0, 0.0, 0.0, 0.0)
    assert on.rotate_in_place.max_speed_mps(pose, (-5.0, 1.0), None) == 0.0
    assert off.rotate_in_place.max_speed_mps(pose, (-5.0, 1.0), None) is None


def test_without_footprint_fitting_a_wide_robot_follows_the_plain_pruned_path() -> None:
    blocked = np.zeros((8, 8), dtype=np.bool_)
    blocked[3, 3] = True
    grid = OccupancyGrid(blocked)
    path = [(6, 1), (5, 2), (4, 2), (3, 2), (2, 3), (2, 4), (1, 5)]
    robot = RobotLimits(radius_m=0.4)
    fitted = Navigator(grid, (1, 5), robot, PlannerConfig.improved())
    plain = Navigator(grid, (1, 5), robot, without(PlannerConfig.improved(), "footprint_fitting"))
    fitted.set_global_path(path, 0.0)
    plain.set_global_path(path, 0.0)
    assert plain.followed_nodes == prune_path(blocked, path)
    assert fitted.followed_nodes != plain.followed_nodes


def test_without_recovery_a_stalled_robot_replans_without_turning_away() -> None:
    blocked = np.zeros((10, 10), dtype=np.bool_)
    blocked[4, 5] = True
    grid = OccupancyGrid(blocked)
    wedged, nothing = Pose(4.9, 6.02, 0.68, 0.0, 0.0), SensedObstacles(0.0, [], [])
    statuses = {}
    for config in (PlannerConfig.traditional(), without(PlannerConfig.traditional(), "recovery")):
        nav = Navigator(grid, (0, 9), LIMITS, config)
        path = [(9, 0), (8, 1), (7, 2), (6, 3), (5, 4), (4, 4), (3, 5), (2, 6)]
        nav.set_global_path(path, 0.0)
        nav.step(wedged, 0.0, nothing)
        assert nav.step(wedged, 10.0, nothing).replan_reason == "no progress"
        nav.set_global_path(path, 10.0, wedged)
        statuses[config.navigator.recovery.enabled] = nav.step(wedged, 10.0, nothing).status
    assert statuses == {True: "recovering", False: statuses[False]}
    assert statuses[False] != "recovering"


def test_a_planner_config_and_its_flat_form_drive_identically() -> None:
    from services.local_planner.config import DWAConfig

    grid = open_grid(20).with_blocked([(9, 8)])
    moving = [MovingObstacleEstimate(0, 9.0, 13.0, 0.0, -0.4, "disc", 0.4)]
    flat = DWAPlanner(DWAConfig.traditional(), LIMITS)
    tree = DWAPlanner(PlannerConfig.traditional(), LIMITS)
    assert flat.config == tree.config
    pose = Pose(4.5, 10.0, 0.2, 0.6, 0.05)
    a = flat.compute_velocity_command(pose, grid, moving, (17.5, 10.5))
    b = tree.compute_velocity_command(pose, grid, moving, (17.5, 10.5))
    assert (a.v_mps, a.w_rps, a.fallback) == (b.v_mps, b.w_rps, b.fallback)
    assert msgspec.structs.asdict(flat.config) == msgspec.structs.asdict(tree.config)
