"""Seeded random fleets (``sim.random_fleet``) and the shipped warehouse map they use."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from services.global_planner.astar import astar, octile_distance_field
from sim.collision import footprint_hits_grid
from sim.random_fleet import (
    DEFAULT_MARGIN_M,
    DEFAULT_MIN_TRAVEL_M,
    DEFAULT_RADIUS_M,
    WAREHOUSE_MAP,
    RandomFleetError,
    random_fleet,
)
from sim.scenario import build_fleet, parse_scenario, scenario_grid
from sim.shipped import load_named_map, resolve_map

APART_M = 2 * DEFAULT_RADIUS_M + DEFAULT_MARGIN_M


# --- the warehouse map ---------------------------------------------------------------


def test_the_warehouse_map_is_shipped_and_loads_by_name() -> None:
    grid = load_named_map(WAREHOUSE_MAP)
    assert grid.shape == (64, 64) and grid.cell_size_m == 1.0
    assert resolve_map(WAREHOUSE_MAP).name == "warehouse-64x64.txt"


def test_the_warehouse_has_shelves_aisles_cross_aisles_and_a_border_lane() -> None:
    blocked = load_named_map(WAREHOUSE_MAP).blocked
    lane = [0, 1, 2, 61, 62, 63]
    assert not blocked[lane, :].any() and not blocked[:, lane].any()
    cross = [16, 17, 31, 32, 46, 47]
    assert not blocked[:, cross].any()
    racks = [c for c in range(3, 61) if c not in cross]
    shelves = [r for k in range(15) for r in (3 + 4 * k, 4 + 4 * k)]
    aisles = [r for k in range(14) for r in (5 + 4 * k, 6 + 4 * k)]
    assert blocked[np.ix_(shelves, racks)].all()
    assert not blocked[aisles, :].any()
    assert blocked.sum() == len(shelves) * len(racks)


def test_every_free_warehouse_cell_is_reachable_from_every_other() -> None:
    grid = load_named_map(WAREHOUSE_MAP)
    reachable = np.isfinite(octile_distance_field(grid, (0, 0)))
    np.testing.assert_array_equal(reachable, ~grid.blocked)


def test_a_scenario_file_takes_the_warehouse_map(tmp_path: Path) -> None:
    text = f"""
name = "warehouse-two"
time_limit_s = 60
[map]
file = "{resolve_map(WAREHOUSE_MAP).resolve()}"
[robot]
radius_m = 0.25
[[robots]]
name = "a"
start = {{ cell = [1, 1] }}
goal = {{ cell = [62, 62] }}
[[robots]]
name = "b"
start = {{ cell = [5, 10] }}
goal = {{ cell = [0, 40] }}
"""
    scenario = parse_scenario(text, base_dir=tmp_path)
    assert scenario_grid(scenario).shape == (64, 64)


# --- random fleets -------------------------------------------------------------------


def test_the_same_seed_gives_the_same_fleet_and_another_seed_another() -> None:
    assert random_fleet(WAREHOUSE_MAP, 8, 3) == random_fleet(WAREHOUSE_MAP, 8, 3)
    assert random_fleet(WAREHOUSE_MAP, 8, 3).robots != random_fleet(WAREHOUSE_MAP, 8, 4).robots


def test_a_smaller_fleet_is_the_start_of_a_larger_one_with_the_same_seed() -> None:
    small, large = random_fleet(WAREHOUSE_MAP, 4, 1), random_fleet(WAREHOUSE_MAP, 16, 1)
    assert small.robots == large.robots[:4]


@pytest.mark.parametrize("seed", [0, 1])
def test_starts_and_goals_are_free_apart_reachable_and_far_enough(seed: int) -> None:
    scenario = random_fleet(WAREHOUSE_MAP, 32, seed)
    grid = scenario_grid(scenario)
    assert scenario.is_fleet and len(scenario.robots) == 32 and scenario.seed == seed
    assert [r.name for r in scenario.robots] == [f"r{i:02d}" for i in range(32)]
    assert scenario.robot.radius_m == DEFAULT_RADIUS_M
    starts, goals = [], []
    for spec in scenario.robots:
        assert spec.start.cell is not None and spec.goal is not None
        start, goal = spec.start.cell, spec.goal.cell
        for cell in (start, goal):
            assert grid.is_free(cell)
            assert not footprint_hits_grid(grid, *grid.cell_center_xy(cell), DEFAULT_RADIUS_M)
        assert astar(grid, start, goal) is not None
        assert math.dist(start, goal) >= DEFAULT_MIN_TRAVEL_M  # 1 m cells
        assert -math.pi <= spec.start.theta_rad < math.pi
        starts.append(grid.cell_center_xy(start))
        goals.append(grid.cell_center_xy(goal))
    for points in (starts, goals):
        assert all(math.dist(a, b) >= APART_M for a, b in itertools.combinations(points, 2))
    world = build_fleet(scenario)  # the simulator takes it as it is
    assert len(world.worlds) == 32


def test_more_robots_than_the_map_holds_is_an_error_naming_the_count() -> None:
    with pytest.raises(RandomFleetError, match=r"cannot place 3000 robots: only 2536 starts"):
        random_fleet(WAREHOUSE_MAP, 3000, 0)


def test_a_map_without_room_for_the_goals_is_an_error_naming_the_robot(tmp_path: Path) -> None:
    corridor = tmp_path / "corridor.txt"
    corridor.write_text("......\n")  # 6 cells of 1 m: no two centres 6 m apart
    with pytest.raises(
        RandomFleetError, match=r"no goal for robot 0 .*at least 6 m from its start"
    ):
        random_fleet(corridor, 2, 0, min_travel_m=6.0)
    walled = tmp_path / "walled.txt"
    walled.write_text(".#.....\n")  # cell (0, 0) is walled off from the rest
    errors = []
    for seed in range(20):
        try:
            random_fleet(walled, 1, seed, min_travel_m=0.5)
        except RandomFleetError as err:
            errors.append(str(err))
    assert errors, "no seed started the robot in the walled-off cell"
    assert all("no goal for robot 0 (start cell (0, 0)) that is reachable" in e for e in errors)


@pytest.mark.parametrize(
    ("robots", "options", "problem"),
    [
        (0, {}, "needs at least 1 robot"),
        (2, {"margin_m": -0.1}, "must be >= 0"),
        (2, {"time_limit_s": 0.0}, "> 0"),
        (2, {"radius_m": 5e-4}, "radius_m"),
    ],
)
def test_bad_parameters_are_one_line_errors(
    robots: int, options: dict[str, float], problem: str
) -> None:
    with pytest.raises(RandomFleetError, match=problem) as err:
        random_fleet(WAREHOUSE_MAP, robots, 0, **options)
    assert "\n" not in str(err.value)
