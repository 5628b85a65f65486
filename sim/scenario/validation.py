"""The checks a scenario's types cannot express: map choice, cells on the map and free,
routes, robot limits, timing and the bounds messages carry (:mod:`sim.scenario.limits`)."""

from __future__ import annotations

from common.grid import OccupancyGrid
from common.messages import MAX_COORDINATE_M, MAX_SPEED_MPS, MIN_CELL_SIZE_M
from common.robot import RobotLimits
from sim.scenario.errors import MISSING, ScenarioError
from sim.scenario.file_format import Scenario
from sim.scenario.limits import MAX_CONTROL_PERIOD_S, MAX_ROBOT_LIMIT, MAX_TICKS
from sim.scenario.robot_starts import (
    require_on_map,
    require_within,
    validate_radius,
    validate_robots,
)
from sim.scenario.static_map import scenario_grid


def validate_scenario(
    scenario: Scenario, *, source: str, grid: OccupancyGrid | None = None
) -> None:
    """Checks the types cannot express: map choice, cells on the map and free, routes, limits."""
    _validate_robot(scenario.robot, source)
    _validate_timing(scenario, source)
    _validate_planner_table(scenario, source)
    grid = grid if grid is not None else scenario_grid(scenario, source=source)
    _validate_extent(grid, scenario, source)
    if scenario.detection_radius_m > MAX_COORDINATE_M:
        raise ScenarioError(
            source,
            "detection_radius_m",
            scenario.detection_radius_m,
            f"must be <= {MAX_COORDINATE_M:g} m",
        )
    validate_robots(scenario, grid, source)
    for i, added in enumerate(scenario.added_cells):
        for j, cell in enumerate(added.cells):
            field = f"added_cells[{i}].cells[{j}]"
            require_on_map(grid, cell, field, source)
            if grid.blocked[cell]:
                raise ScenarioError(source, field, cell, "is already blocked on the static map")
    for i, obstacle in enumerate(scenario.moving_obstacles):
        prefix = f"moving_obstacles[{i}]"
        if (obstacle.route is None) == (obstacle.route_cells is None):
            given = {"route": obstacle.route, "route_cells": obstacle.route_cells}
            raise ScenarioError(
                source, prefix, given, "give exactly one of `route` or `route_cells`"
            )
        require_within(obstacle.speed_mps, MAX_SPEED_MPS, f"{prefix}.speed_mps", source)
        require_within(obstacle.size_m, MAX_COORDINATE_M, f"{prefix}.size_m", source)
        require_within(
            obstacle.phase_s, MAX_TICKS * MAX_CONTROL_PERIOD_S, f"{prefix}.phase_s", source
        )
        name = "route" if obstacle.route is not None else "route_cells"
        waypoints = obstacle.route if obstacle.route is not None else obstacle.route_cells
        assert waypoints is not None
        for j, point in enumerate(obstacle.route or []):
            for axis, value in zip("xy", point, strict=True):
                require_within(value, MAX_COORDINATE_M, f"{prefix}.route[{j}].{axis}", source)
        if len(waypoints) < 2:
            raise ScenarioError(
                source, f"{prefix}.{name}", waypoints, "a route needs at least 2 waypoints"
            )
        if obstacle.route_cells is not None:
            for j, cell in enumerate(obstacle.route_cells):
                require_on_map(grid, cell, f"{prefix}.route_cells[{j}]", source)


def _validate_planner_table(scenario: Scenario, source: str) -> None:
    """``[planner]`` decodes over both variants' presets (the variant is chosen at run time)."""
    if not scenario.planner:
        return
    # the local planner owns the schema; a lazy import keeps loading scenarios cheap
    from services.local_planner.config import files

    if "variant" in scenario.planner:
        raise ScenarioError(
            source, "planner.variant", scenario.planner["variant"],
            "is chosen when the scenario runs (--planner), not in the scenario",
        )  # fmt: skip
    preset = scenario.planner.get("preset")
    if preset not in (None, "paper"):
        raise ScenarioError(
            source, "planner.preset", preset,
            "must be \"paper\" (the paper's DWA of the variant run) or left out "
            "(the variant's full preset): the variant itself is chosen when the scenario runs",
        )  # fmt: skip
    for variant in ("improved", "traditional"):
        try:
            files.scenario_planner_config(scenario.planner, variant, source=source)
        except files.PlannerConfigError as err:
            value = err.value if err.has_value else MISSING
            raise ScenarioError(source, f"planner.{err.field}", value, err.problem) from None


def _validate_robot(robot: RobotLimits, source: str) -> None:
    for name in (
        "max_speed_mps",
        "max_yaw_rate_rps",
        "accel_mps2",
        "decel_mps2",
        "yaw_accel_rps2",
        "radius_m",
    ):
        value = getattr(robot, name)
        if value < 0:
            raise ScenarioError(source, f"robot.{name}", value, "must be >= 0")
        if value > MAX_ROBOT_LIMIT:
            raise ScenarioError(source, f"robot.{name}", value, f"must be <= {MAX_ROBOT_LIMIT:g}")
    validate_radius(robot.radius_m, "robot.radius_m", source)
    if abs(robot.min_speed_mps) > MAX_ROBOT_LIMIT:
        raise ScenarioError(
            source,
            "robot.min_speed_mps",
            robot.min_speed_mps,
            f"must be within ±{MAX_ROBOT_LIMIT:g}",
        )
    if robot.min_speed_mps > robot.max_speed_mps:
        raise ScenarioError(
            source,
            "robot.min_speed_mps",
            robot.min_speed_mps,
            f"must be <= robot.max_speed_mps ({robot.max_speed_mps})",
        )


def _validate_timing(scenario: Scenario, source: str) -> None:
    period_s = scenario.control_period_s
    if period_s > MAX_CONTROL_PERIOD_S:
        raise ScenarioError(
            source, "control_period_s", period_s, f"must be <= {MAX_CONTROL_PERIOD_S:g} s"
        )
    ticks = scenario.time_limit_s / period_s
    if ticks > MAX_TICKS:
        raise ScenarioError(
            source,
            "time_limit_s",
            scenario.time_limit_s,
            f"is {ticks:.3g} control ticks of {period_s:g} s; a scenario lasts at most "
            f"{MAX_TICKS} ticks",
        )


def _validate_extent(grid: OccupancyGrid, scenario: Scenario, source: str) -> None:
    """The map must fit inside the coordinates messages carry (``±MAX_COORDINATE_M``), with
    cells no smaller than :data:`~common.messages.MIN_CELL_SIZE_M`."""
    if grid.cell_size_m < MIN_CELL_SIZE_M:
        raise ScenarioError(
            source, "map.cell_size_m", grid.cell_size_m, f"must be >= {MIN_CELL_SIZE_M:g} m"
        )
    reach_m = max(abs(grid.origin_xy_m[0]), abs(grid.origin_xy_m[1])) + (
        max(grid.rows, grid.cols) * grid.cell_size_m
    )
    if reach_m > MAX_COORDINATE_M:
        raise ScenarioError(
            source,
            "map.cell_size_m",
            scenario.map.cell_size_m if scenario.map.cell_size_m is not None else grid.cell_size_m,
            f"a {grid.rows}×{grid.cols} map of these cells reaches beyond ±{MAX_COORDINATE_M:g} m",
        )
