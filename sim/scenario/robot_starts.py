"""The robots of a scenario: ``[start]``/``[goal]`` or ``[[robots]]``, each start free.

A single-robot file needs ``[start]`` (without ``[goal]`` its goals come at runtime:
``antnav navigate`` refuses it, the services take it); a fleet gives ``[[robots]]``
instead, each with a name that is a usable key segment (``{ns}/{name}/odom``),
unique, a start whose footprint is free and overlaps no other robot's, an optional
goal on a free cell where the robot does not overlap another's goal (both could not
stand there), and an optional radius.  Errors name the table and field
(``robots[1].start.cell``), as every :class:`ScenarioError` does.
"""

from __future__ import annotations

import math
from typing import Any

import msgspec

from common.grid import Cell, OccupancyGrid
from common.messages import MAX_ANGLE_RAD
from common.robot import MIN_RADIUS_M
from common.topics import TopicError, Topics
from sim.collision import footprint_hits_grid
from sim.scenario.errors import MISSING, ScenarioError
from sim.scenario.file_format import Scenario, StartSpec
from sim.scenario.limits import MAX_ROBOT_LIMIT


def validate_robots(scenario: Scenario, grid: OccupancyGrid, source: str) -> None:
    """Either form's robots, see the module docstring."""
    if not scenario.robots:
        if scenario.start is None:
            raise ScenarioError(
                source, "start", MISSING, "needs [start] (and [goal]), or [[robots]] tables"
            )
        validate_start(grid, scenario.start, scenario.robot.radius_m, "start", source)
        if scenario.goal is not None:  # none: goals come at runtime
            require_free_cell(grid, scenario.goal.cell, "goal.cell", source)
        return
    for table in ("start", "goal"):
        if getattr(scenario, table) is not None:
            raise ScenarioError(
                source, table, MISSING,
                "a fleet gives each robot its own start and goal in [[robots]]: "
                f"remove [{table}]",
            )  # fmt: skip
    placed: list[tuple[str, float, float, float]] = []
    goals: list[tuple[str, float, float, float]] = []
    for i, spec in enumerate(scenario.robots):
        prefix = f"robots[{i}]"
        try:
            Topics(robot=spec.name)
        except TopicError as err:
            raise ScenarioError(source, f"{prefix}.name", spec.name, str(err)) from None
        if any(spec.name == name for name, *_ in placed):
            raise ScenarioError(source, f"{prefix}.name", spec.name, "is already a robot's name")
        radius_m = scenario.robot.radius_m if spec.radius_m is None else spec.radius_m
        validate_radius(radius_m, f"{prefix}.radius_m", source)
        x_m, y_m = validate_start(grid, spec.start, radius_m, f"{prefix}.start", source)
        for name, other_x, other_y, other_radius in placed:
            if math.hypot(x_m - other_x, y_m - other_y) <= radius_m + other_radius:
                raise ScenarioError(
                    source, f"{prefix}.start", _start_value(spec.start),
                    f"overlaps the start of robot {name!r} (centres "
                    f"{math.hypot(x_m - other_x, y_m - other_y):.3g} m apart, radii "
                    f"{radius_m:g} + {other_radius:g} m)",
                )  # fmt: skip
        placed.append((spec.name, x_m, y_m, radius_m))
        if spec.goal is not None:
            field = f"{prefix}.goal.cell"
            require_free_cell(grid, spec.goal.cell, field, source)
            goal_x, goal_y = grid.cell_center_xy(spec.goal.cell)
            for name, other_x, other_y, other_radius in goals:
                apart_m = math.hypot(goal_x - other_x, goal_y - other_y)
                if apart_m <= radius_m + other_radius:  # both cannot stand there
                    raise ScenarioError(
                        source, field, spec.goal.cell,
                        f"overlaps the goal of robot {name!r} (centres {apart_m:.3g} m "
                        f"apart, radii {radius_m:g} + {other_radius:g} m)",
                    )  # fmt: skip
            goals.append((spec.name, goal_x, goal_y, radius_m))


def validate_start(
    grid: OccupancyGrid, start: StartSpec, radius_m: float, field: str, source: str
) -> tuple[float, float]:
    """The start's centre (m) if it is one form, on the map and its footprint free."""
    require_within(start.theta_rad, MAX_ANGLE_RAD, f"{field}.theta_rad", source)
    start_as_given: object
    if start.cell is not None:
        if start.x is not None or start.y is not None:
            raise ScenarioError(
                source, field, _start_value(start), "give `cell` or `x`/`y`, not both"
            )
        require_free_cell(grid, start.cell, f"{field}.cell", source)
        x_m, y_m = grid.cell_center_xy(start.cell)
        start_field, start_as_given = f"{field}.cell", start.cell
    elif start.x is not None and start.y is not None:
        x_m, y_m = start.x, start.y
        start_field, start_as_given = field, (start.x, start.y)
    else:
        raise ScenarioError(source, field, _start_value(start), "needs `cell` or both `x` and `y`")
    if footprint_hits_grid(grid, x_m, y_m, radius_m):
        raise ScenarioError(
            source,
            start_field,
            start_as_given,
            f"robot footprint (radius {radius_m} m) touches a blocked cell or the map edge",
        )
    return x_m, y_m


def validate_radius(radius_m: float, field: str, source: str) -> None:
    """A footprint radius: 0 (a point robot) or from MIN_RADIUS_M to MAX_ROBOT_LIMIT."""
    if radius_m > MAX_ROBOT_LIMIT:
        raise ScenarioError(source, field, radius_m, f"must be <= {MAX_ROBOT_LIMIT:g}")
    if 0.0 < radius_m < MIN_RADIUS_M:
        raise ScenarioError(
            source, field, radius_m, f"must be 0 (a point robot) or >= {MIN_RADIUS_M:g} m"
        )


def _start_value(start: StartSpec) -> dict[str, Any]:
    return {k: v for k, v in msgspec.structs.asdict(start).items() if v is not None}


def require_within(value: float, limit: float, field: str, source: str) -> None:
    if abs(value) > limit:
        raise ScenarioError(source, field, value, f"must be within ±{limit:g}")


def require_on_map(grid: OccupancyGrid, cell: Cell, field: str, source: str) -> None:
    if not grid.contains(cell):
        raise ScenarioError(
            source, field, cell, f"off the map (rows 0..{grid.rows - 1}, cols 0..{grid.cols - 1})"
        )


def require_free_cell(grid: OccupancyGrid, cell: Cell, field: str, source: str) -> None:
    require_on_map(grid, cell, field, source)
    if grid.blocked[cell]:
        raise ScenarioError(source, field, cell, "is a blocked cell")
