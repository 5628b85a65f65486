"""Seeded random fleet scenarios on a map: N robots, each with a random start and goal.

:func:`random_fleet` draws, with ``numpy.random.default_rng(seed)``:

* the starts: free cells in a random order, each kept when its centre is at least
  ``2 · radius_m + margin_m`` from every start kept before (so no two footprints
  start closer than ``margin_m``), until there are ``robots`` of them;
* the goals, robot by robot in name order: the first free cell of a second random
  order that is at least ``min_travel_m`` from the robot's own start, reachable
  from it (the planners' 8-connected moves, no corner cutting) and at least
  ``2 · radius_m + margin_m`` from every goal chosen before (goals are distinct,
  and robots parked on their goals do not touch);
* each start heading, uniform in [-π, π).

Every cell used is free and the robot's footprint (radius ``radius_m``) at its
centre is clear of blocked cells and the map edge.  Robots are named ``r00``,
``r01``, … (key segments, sorted as numbered).  Same map, ``robots`` and ``seed``:
the same scenario; and robot i of a fleet of N has the start, goal and heading of robot
i of any larger fleet with the same seed (each draw depends only on the ones before it),
so the sizes of an experiment grow by adding robots to the same world.  When the draw
cannot place every robot, :class:`RandomFleetError` says how many it placed and what
stopped it.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from common.grid import Cell, OccupancyGrid
from common.robot import RobotLimits
from sim.collision import footprint_hits_grid
from sim.scenario import (
    GoalSpec,
    MapSpec,
    RobotSpec,
    Scenario,
    ScenarioError,
    StartSpec,
    validate_scenario,
)
from sim.shipped import load_named_map, resolve_map

WAREHOUSE_MAP = "warehouse-64x64"
"""The shipped warehouse floor (``common/data/maps/warehouse-64x64.txt``)."""
DEFAULT_RADIUS_M = 0.25
DEFAULT_MARGIN_M = 0.1
"""Extra room between two starts' (or two goals') footprints."""
DEFAULT_MIN_TRAVEL_M = 5.0
"""A goal at least this far (straight line) from its robot's start: no trivial missions."""
DEFAULT_TIME_LIMIT_S = 300.0
DEFAULT_DETECTION_RADIUS_M = 4.0


class RandomFleetError(ValueError):
    """The draw cannot make the asked-for fleet; ``str()`` is one line naming why."""


def random_fleet(
    map_name: str | os.PathLike[str],
    robots: int,
    seed: int,
    *,
    radius_m: float = DEFAULT_RADIUS_M,
    margin_m: float = DEFAULT_MARGIN_M,
    min_travel_m: float = DEFAULT_MIN_TRAVEL_M,
    time_limit_s: float = DEFAULT_TIME_LIMIT_S,
    detection_radius_m: float = DEFAULT_DETECTION_RADIUS_M,
) -> Scenario:
    """Fleet scenario number ``seed`` of ``robots`` robots on ``map_name`` (a shipped map's
    name or a map file), see the module docstring; the scenario's planning seed is ``seed``.

    Raises :class:`RandomFleetError` for a fleet it cannot place (or ``robots`` < 1, a
    negative margin or travel), :class:`common.map_formats.MapFormatError` for a bad map.
    """
    path = resolve_map(map_name)
    name = f"fleet-{path.stem}-{robots}r-seed{seed}"
    if robots < 1:
        raise RandomFleetError(f"{name}: needs at least 1 robot, got {robots}")
    if seed < 0:
        raise RandomFleetError(f"{name}: the seed must be >= 0, got {seed}")
    if min(radius_m, margin_m, min_travel_m) < 0 or min(time_limit_s, detection_radius_m) <= 0:
        raise RandomFleetError(
            f"{name}: radius_m, margin_m, min_travel_m must be >= 0 and time_limit_s, "
            f"detection_radius_m > 0 (got {radius_m:g}, {margin_m:g}, {min_travel_m:g}, "
            f"{time_limit_s:g}, {detection_radius_m:g})"
        )
    grid = load_named_map(path)
    rng = np.random.default_rng(seed)
    free = _clear_cells(grid, radius_m)
    apart_m = 2.0 * radius_m + margin_m
    starts = _starts(grid, free[rng.permutation(len(free))], robots, apart_m, name)
    goals = _goals(grid, free[rng.permutation(len(free))], starts, apart_m, min_travel_m, name)
    headings = rng.uniform(-math.pi, math.pi, size=robots)
    width = max(2, len(str(robots - 1)))
    specs = [
        RobotSpec(
            name=f"r{i:0{width}d}",
            start=StartSpec(cell=start, theta_rad=float(heading)),
            goal=GoalSpec(cell=goal),
        )
        for i, (start, goal, heading) in enumerate(zip(starts, goals, headings, strict=True))
    ]
    scenario = Scenario(
        name=name,
        map=MapSpec(file=str(Path(path).resolve()), cell_size_m=grid.cell_size_m),
        robots=specs,
        time_limit_s=time_limit_s,
        robot=RobotLimits(radius_m=radius_m),
        detection_radius_m=detection_radius_m,
        seed=seed,
    )
    try:
        validate_scenario(scenario, source=name, grid=grid)
    except ScenarioError as err:  # a limit beyond what scenarios allow (radius, time)
        raise RandomFleetError(str(err)) from None
    return scenario


def _clear_cells(grid: OccupancyGrid, radius_m: float) -> np.ndarray:
    """Every free cell (rows of ``[row, col]``) whose centre holds the footprint."""
    cells = np.argwhere(~grid.blocked)
    keep = [
        not footprint_hits_grid(grid, *grid.cell_center_xy((int(r), int(c))), radius_m)
        for r, c in cells
    ]
    return cells[np.array(keep, dtype=bool)] if len(cells) else cells


def _far_from(xy: tuple[float, float], placed: list[tuple[float, float]], apart_m: float) -> bool:
    return all(math.dist(xy, other) >= apart_m for other in placed)


def _starts(
    grid: OccupancyGrid, order: np.ndarray, robots: int, apart_m: float, name: str
) -> list[Cell]:
    starts: list[Cell] = []
    centres: list[tuple[float, float]] = []
    for r, c in order:
        cell = (int(r), int(c))
        xy = grid.cell_center_xy(cell)
        if _far_from(xy, centres, apart_m):
            starts.append(cell)
            centres.append(xy)
            if len(starts) == robots:
                return starts
    raise RandomFleetError(
        f"{name}: cannot place {robots} robots: only {len(starts)} starts at least "
        f"{apart_m:g} m apart fit on the {len(order)} free cells that hold a footprint"
    )


def _goals(
    grid: OccupancyGrid,
    order: np.ndarray,
    starts: list[Cell],
    apart_m: float,
    min_travel_m: float,
    name: str,
) -> list[Cell]:
    # the planners' moves (a lazy import, as sim.random_scenarios does: the sim stays cheap)
    from services.global_planner.astar import octile_distance_field

    goals: list[Cell] = []
    centres: list[tuple[float, float]] = []
    for i, start in enumerate(starts):
        reachable = np.isfinite(octile_distance_field(grid, start))
        start_xy = grid.cell_center_xy(start)
        for r, c in order:
            cell = (int(r), int(c))
            xy = grid.cell_center_xy(cell)
            if (
                reachable[cell]
                and math.dist(xy, start_xy) >= min_travel_m
                and _far_from(xy, centres, apart_m)
            ):
                goals.append(cell)
                centres.append(xy)
                break
        else:
            raise RandomFleetError(
                f"{name}: cannot place {len(starts)} robots: no goal for robot {i} (start "
                f"cell {start}) that is reachable, at least {min_travel_m:g} m from its start "
                f"and {apart_m:g} m from the {len(goals)} goals before it"
            )
    return goals


__all__ = [
    "DEFAULT_MARGIN_M",
    "DEFAULT_MIN_TRAVEL_M",
    "DEFAULT_RADIUS_M",
    "WAREHOUSE_MAP",
    "RandomFleetError",
    "random_fleet",
]
