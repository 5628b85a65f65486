"""From a scenario to a :class:`sim.world.World`: start pose, moving obstacles, phases."""

from __future__ import annotations

import math
from collections.abc import Mapping

import msgspec
import numpy as np

from common.grid import Cell, OccupancyGrid
from common.robot import Pose
from sim.fleet import Fleet
from sim.routes import MovingObstacle
from sim.scenario.file_format import Scenario
from sim.scenario.static_map import scenario_grid
from sim.scenario.validation import validate_scenario
from sim.world import TimedCells, World


def start_pose(scenario: Scenario, grid: OccupancyGrid, theta_rad: float | None = None) -> Pose:
    """The robot's initial pose (at rest); ``theta_rad`` overrides the file's heading."""
    start = scenario.start_spec()
    if start.cell is not None:
        x_m, y_m = grid.cell_center_xy(start.cell)
    else:
        assert start.x is not None and start.y is not None
        x_m, y_m = start.x, start.y
    return Pose(x_m, y_m, start.theta_rad if theta_rad is None else theta_rad)


def start_cell(scenario: Scenario, grid: OccupancyGrid) -> Cell:
    """The cell the robot starts in (what a global planner starts from)."""
    start = scenario.start_spec()
    if start.cell is not None:
        return start.cell
    pose = start_pose(scenario, grid)
    return grid.xy_to_cell(pose.x, pose.y)


def moving_obstacles(scenario: Scenario, grid: OccupancyGrid) -> list[MovingObstacle]:
    """The scenario's moving obstacles, ids 0, 1, ... in file order.

    Routes are in metres; ``route_cells`` become cell centres.
    """
    built: list[MovingObstacle] = []
    for i, spec in enumerate(scenario.moving_obstacles):
        if spec.route is not None:
            route = tuple((float(x), float(y)) for x, y in spec.route)
        else:
            assert spec.route_cells is not None
            route = tuple(grid.cell_center_xy(cell) for cell in spec.route_cells)
        built.append(
            MovingObstacle(
                i, spec.shape, spec.size_m, spec.speed_mps, route, spec.mode, spec.phase_s
            )
        )
    return built


def with_sensor(scenario: Scenario, kind: str | None) -> Scenario:
    """``scenario`` with its ``[sensor] kind`` set to ``kind`` (None: as the file says)."""
    if kind is None or kind == scenario.sensor.kind:
        return scenario
    sensor = msgspec.structs.replace(scenario.sensor, kind=kind)
    return msgspec.structs.replace(scenario, sensor=sensor)


def randomized_phases(scenario: Scenario, seed: int) -> Scenario:
    """A copy whose moving obstacles start at phases drawn uniformly over their route periods.

    The only randomness in ``sim``: ``numpy.random.default_rng(seed)``, one draw
    per obstacle in order.  A stationary obstacle keeps phase 0.
    """
    rng = np.random.default_rng(seed)
    phases_s = []
    for obstacle in moving_obstacles(scenario, scenario_grid(scenario)):
        draw = float(rng.random())
        phases_s.append(draw * obstacle.period_s if math.isfinite(obstacle.period_s) else 0.0)
    return scenario.with_obstacle_phases(phases_s)


def build_world(scenario: Scenario, *, theta_rad: float | None = None) -> World:
    """The :class:`World` a scenario describes, at time 0.

    ``theta_rad`` overrides the start heading (the improved DWA's Eq 4.4 heading).

    The scenario is validated again (it may have been built in code or
    overridden), so a bad one raises :class:`ScenarioError` here too.
    """
    source = f"scenario {scenario.name!r}"
    grid = scenario_grid(scenario, source=source)
    validate_scenario(scenario, source=source, grid=grid)
    return World(
        grid,
        start_pose(scenario, grid, theta_rad),
        scenario.robot,
        added_cells=[TimedCells(a.time_s, tuple(a.cells)) for a in scenario.added_cells],
        moving_obstacles=moving_obstacles(scenario, grid),
        detection_radius_m=scenario.detection_radius_m,
        control_period_s=scenario.control_period_s,
    )


def build_fleet(
    scenario: Scenario, *, headings_rad: Mapping[str, float | None] | None = None
) -> Fleet:
    """Every robot of ``scenario`` (a fleet, or the one robot of a single-robot file) in
    one :class:`~sim.fleet.Fleet`; ``headings_rad`` overrides start headings by name."""
    headings_rad = headings_rad or {}
    return Fleet(
        {
            spec.name: build_world(
                scenario.for_robot(spec.name), theta_rad=headings_rad.get(spec.name)
            )
            for spec in scenario.fleet()
        }
    )
