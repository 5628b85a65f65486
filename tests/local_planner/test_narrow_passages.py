"""Narrow passages with a footprint: a one-cell zig-zag corridor and a door on 0.25 m cells."""

from __future__ import annotations

import numpy as np
import pytest

from antnav.navigation import navigate
from services.global_planner.planner import plan
from services.local_planner.config import PlannerConfig
from services.local_planner.navigator import Navigator
from services.local_planner.rollout import field_clearance_m
from services.local_planner.tracking import SubgoalTracker
from sim.scenario import SCENARIO_DIR, load_scenario, scenario_grid, start_cell

NARROW = ["zigzag-footprint", "door-quarter-cells"]
FULL_MARGIN_M = PlannerConfig().collision.safety_margin_m


def scenario(name: str):  # type: ignore[no-untyped-def]
    return load_scenario(SCENARIO_DIR / f"{name}.toml")


@pytest.mark.parametrize("name", NARROW)
def test_the_improved_planner_gets_through_without_collision(name: str) -> None:
    outcome = navigate(scenario(name), "improved")
    assert outcome.collisions == 0, outcome.reason
    assert outcome.reached, outcome.reason


@pytest.mark.parametrize(
    ("name", "addition", "what"),
    [
        ("zigzag-footprint", "subgoal_room", "turned at the acceptance radius, wedged at corner 1"),
        ("door-quarter-cells", "room_path", "sent to wall-hugging nodes just past the door"),
    ],
)
def test_without_its_fix_the_improved_planner_gives_up_at_the_first_narrow_place(
    name: str, addition: str, what: str
) -> None:
    config = PlannerConfig.improved().without(addition)
    outcome = navigate(scenario(name), "improved", config=config)
    assert outcome.collisions == 0, what
    assert not outcome.reached, what


def door_navigator(config: PlannerConfig) -> Navigator:
    s = scenario("door-quarter-cells")
    grid = scenario_grid(s)
    nav = Navigator(grid, s.goal.cell, s.robot, config, s.detection_radius_m)
    nav.set_global_path(plan(grid, start_cell(s, grid), s.goal.cell, seed=s.seed).path, 0.0)
    return nav


def test_the_room_path_sends_the_robot_only_to_nodes_its_footprint_reaches() -> None:
    nav = door_navigator(PlannerConfig.improved())
    field = nav.planner.clearance_field(nav.known_grid)
    room_m = nav.limits.radius_m + nav.config.collision.safety_margin_m
    inner = nav.followed_nodes[1:-1]
    assert inner
    for cell in inner:
        assert field_clearance_m(field, *nav.static_grid.cell_center_xy(cell)) > room_m, cell
    # the global path itself hugs the wall: 0.125 m from it, within the 0.2 m radius
    hugging = [
        c for c in nav.global_path
        if field_clearance_m(field, *nav.static_grid.cell_center_xy(c)) < nav.limits.radius_m
    ]  # fmt: skip
    assert hugging


def test_a_route_that_holds_the_full_margin_keeps_it_and_the_full_speed() -> None:
    nav = door_navigator(PlannerConfig.improved())
    assert nav.config.collision.safety_margin_m == FULL_MARGIN_M
    assert nav.planner.config.collision.safety_margin_m == FULL_MARGIN_M
    assert nav.speed_caps.cap_mps is None or nav.speed_caps.cap_mps >= nav.limits.max_speed_mps
    narrowed = door_navigator(PlannerConfig.improved().without("route_margin"))
    assert narrowed.config.collision.safety_margin_m < 0.02  # one-cell passages: 1 cm
    assert narrowed.speed_caps.cap_mps is not None and narrowed.speed_caps.cap_mps <= 0.1 + 1e-9


def test_a_node_the_robot_may_not_leave_yet_is_still_left_once_passed() -> None:
    nodes = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, -3.0]])
    tracker = SubgoalTracker(nodes, 0.5, may_leave=lambda x, y, i: x >= 4.9)
    tracker.update(0.0, 0.0)
    assert tracker.update(4.6, 0.0) == 1  # within 0.5 m of node 1, not allowed yet
    assert tracker.update(4.95, 0.0) == 2  # allowed
    stubborn = SubgoalTracker(nodes, 0.5, may_leave=lambda x, y, i: False)
    stubborn.update(0.0, 0.0)
    assert stubborn.update(4.8, 0.0) == 1
    assert stubborn.update(5.05, 0.0) == 2  # passed along its segment
