"""antnav as a library: maps, scenarios, global plans and whole runs; numpy in, small results out.

``from antnav import plan, navigate, load_map, load_scenario`` (the package imports this
module only when one of them is first used).  Positions are world metres in the map
frame (ROS map_server: x right, y up, origin at the map's lower-left corner;
``start_xy_m=(x, y)``) or cells (``start=(row, col)``, row 0 the top row); results
carry both.  Failures are the typed errors of the cores: :class:`GridError` (a cell or
point off the map or blocked), :class:`NoPathError`, :class:`PlanTooLargeError`,
:class:`MapFormatError`, :class:`ScenarioError`.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from common.grid import Cell, GridError, OccupancyGrid

if TYPE_CHECKING:
    from antnav.navigation import NavigationOutcome
    from sim.scenario import Scenario

XY = tuple[float, float]
PathLike = str | os.PathLike[str]
GridLike = OccupancyGrid | np.ndarray


@dataclass(frozen=True)
class GlobalPlan:
    """A global path from start to goal, in cells and in metres (cell centres, map frame)."""

    algorithm: str
    path: list[Cell]
    path_xy_m: list[XY]
    length_m: float
    length_cells: float
    """The length in cell units (1 per straight step, √2 per diagonal): the paper's."""
    pruned_path: list[Cell]
    """After redundant-node deletion (section 4.2.1)."""
    pruned_path_xy_m: list[XY]
    pruned_length_m: float
    turning_points: int
    convergence_iteration: int | None
    """None for A*."""
    runtime_s: float
    """Planning only: the kernels are compiled (or loaded from numba's cache) beforehand."""


@dataclass(frozen=True)
class NavigationRun:
    """One run to its end: global plan, then the DWA against the simulated world."""

    scenario: str
    planner: str
    seed: int
    reached: bool
    reason: str
    collisions: int
    time_to_goal_s: float | None
    """Simulated seconds; None when the goal was not reached."""
    trajectory_length_m: float
    min_clearance_m: float | None
    steps: int
    replans: int
    trajectory_xy_m: list[XY]
    trajectory: list[list[float]]
    """``[t_s, x_m, y_m, theta_rad, v_mps, w_rps]`` per control step."""
    global_path: list[Cell]
    """The first global path, in cells."""
    global_path_xy_m: list[XY]


def as_grid(
    grid: GridLike, cell_size_m: float | None = None, origin_xy_m: XY | None = None
) -> OccupancyGrid:
    """``grid`` as an :class:`OccupancyGrid`: a boolean array (True = blocked, row 0 on top)
    placed with ``cell_size_m`` (default 1) and ``origin_xy_m`` (default (0, 0)), or a grid
    as it is (then neither may be given: it has its own)."""
    if isinstance(grid, OccupancyGrid):
        if cell_size_m is not None or origin_xy_m is not None:
            raise ValueError("an OccupancyGrid has its own cell size and origin; give neither")
        return grid
    array = np.asarray(grid)
    if array.dtype != np.bool_:
        raise GridError(f"a grid array must be boolean (True = blocked), got dtype {array.dtype}")
    origin = (0.0, 0.0) if origin_xy_m is None else (float(origin_xy_m[0]), float(origin_xy_m[1]))
    return OccupancyGrid(array, 1.0 if cell_size_m is None else float(cell_size_m), origin)


def load_map(name_or_path: PathLike, cell_size_m: float | None = None) -> OccupancyGrid:
    """A shipped map by name (``"paper-20x20"``) or any map file antnav reads (text grid,
    MovingAI ``.map``, ROS ``.yaml``); ``cell_size_m`` overrides the file's."""
    from sim.shipped import load_named_map

    return load_named_map(name_or_path, cell_size_m)


def load_scenario(name_or_path: PathLike) -> Scenario:
    """A shipped scenario by name (``"paper-20x20-dynamic"``) or a scenario TOML file."""
    from sim.shipped import load_named_scenario

    return load_named_scenario(name_or_path)


def _endpoint(grid: OccupancyGrid, cell: Cell | None, xy_m: XY | None, end: str) -> Cell:
    if (cell is None) == (xy_m is None):
        raise ValueError(f"give exactly one of {end}=(row, col) or {end}_xy_m=(x, y)")
    if xy_m is not None:
        return grid.free_cell_at_xy(float(xy_m[0]), float(xy_m[1]), f"{end}_xy_m")
    assert cell is not None
    return cell


@functools.cache
def _warm_up_planner() -> None:
    from services.global_planner.planner import warm_up

    warm_up()


def plan(
    grid: GridLike,
    start: Cell | None = None,
    goal: Cell | None = None,
    *,
    start_xy_m: XY | None = None,
    goal_xy_m: XY | None = None,
    algorithm: Literal["astar", "aco", "improved-aco", "improved-aco-paper"] = "improved-aco",
    seed: int = 0,
    cell_size_m: float | None = None,
    origin_xy_m: XY | None = None,
    allow_corner_cutting: bool = False,
    iterations: int | None = None,
    ants: int | None = None,
) -> GlobalPlan:
    """A global path on ``grid`` (see :func:`as_grid`) from the start to the goal, each
    given as a cell or as a point in metres; ``iterations``/``ants`` override the ACO's
    (the paper: 100 and 50)."""
    from services.global_planner.planner import params_for
    from services.global_planner.planner import plan as plan_on_grid

    grid = as_grid(grid, cell_size_m, origin_xy_m)
    start_cell = _endpoint(grid, start, start_xy_m, "start")
    goal_cell = _endpoint(grid, goal, goal_xy_m, "goal")
    overrides = {k: v for k, v in (("iterations", iterations), ("ants", ants)) if v is not None}
    aco_params = None if algorithm == "astar" else params_for(algorithm, **overrides)
    _warm_up_planner()
    result = plan_on_grid(
        grid,
        start_cell,
        goal_cell,
        algorithm,
        seed=seed,
        allow_corner_cutting=allow_corner_cutting,
        aco_params=aco_params,
    )
    size = grid.cell_size_m
    return GlobalPlan(
        algorithm=result.algorithm,
        path=list(result.path),
        path_xy_m=grid.cells_to_xy(result.path),
        length_m=result.length * size,
        length_cells=result.length,
        pruned_path=list(result.pruned_path),
        pruned_path_xy_m=grid.cells_to_xy(result.pruned_path),
        pruned_length_m=result.pruned_length * size,
        turning_points=result.turning_points,
        convergence_iteration=result.convergence_iteration,
        runtime_s=result.runtime_s,
    )


def scenario_from_grid(
    grid: GridLike,
    start: Cell | None = None,
    goal: Cell | None = None,
    *,
    start_xy_m: XY | None = None,
    goal_xy_m: XY | None = None,
    theta_rad: float = 0.0,
    time_limit_s: float = 120.0,
    cell_size_m: float | None = None,
    name: str = "grid",
    seed: int = 0,
) -> Scenario:
    """A static scenario on ``grid`` (no grey cells, nothing moving) for :func:`navigate`;
    the robot has the paper's limits.  The scenario format has no map origin, so the grid's
    must be (0, 0).  :class:`ScenarioError` for what a scenario file could not hold either."""
    import msgspec

    from common.map_formats import format_text_grid
    from sim.scenario import Scenario, validate_scenario

    grid = as_grid(grid, cell_size_m)
    if grid.origin_xy_m != (0.0, 0.0):
        raise ValueError(
            f"a scenario's map has its origin at (0, 0); this grid's is {grid.origin_xy_m}"
        )
    if not (math.isfinite(time_limit_s) and time_limit_s > 0):
        raise ValueError(f"time_limit_s must be a positive number of seconds, got {time_limit_s}")
    goal_cell = _endpoint(grid, goal, goal_xy_m, "goal")
    if (start is None) == (start_xy_m is None):
        raise ValueError("give exactly one of start=(row, col) or start_xy_m=(x, y)")
    start_spec: dict[str, object] = {"theta_rad": float(theta_rad)}
    if start_xy_m is not None:
        grid.free_cell_at_xy(float(start_xy_m[0]), float(start_xy_m[1]), "start_xy_m")
        start_spec.update(x=float(start_xy_m[0]), y=float(start_xy_m[1]))
    else:
        start_spec["cell"] = start
    try:
        scenario = msgspec.convert(
            {
                "name": name,
                "map": {"inline": format_text_grid(grid), "cell_size_m": grid.cell_size_m},
                "start": start_spec,
                "goal": {"cell": goal_cell},
                "time_limit_s": float(time_limit_s),
                "seed": seed,
            },
            Scenario,
        )
    except msgspec.ValidationError as err:
        raise ValueError(f"scenario {name!r}: {err}") from None
    validate_scenario(scenario, source=f"scenario {name!r}", grid=grid)
    return scenario


def navigate(
    scenario: Scenario | PathLike,
    planner: Literal["traditional", "improved"] = "improved",
    seed: int | None = None,
) -> NavigationRun:
    """Run a scenario (a :class:`Scenario`, a shipped scenario's name or a TOML file) to its
    end with the ``planner`` DWA variant; ``seed`` overrides the scenario's ACO seed.
    A fleet scenario (``[[robots]]``) is :func:`navigate_fleet`'s: ValueError here."""
    from antnav.navigation import navigate as navigate_scenario
    from sim.scenario import Scenario, scenario_grid

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if scenario.is_fleet:
        raise ValueError(
            f"scenario {scenario.name!r} is a fleet of {len(scenario.robots)}: use navigate_fleet"
        )
    return _run_of(navigate_scenario(scenario, planner, seed), scenario_grid(scenario))


@dataclass(frozen=True)
class FleetNavigation:
    """A fleet's run: each robot's :class:`NavigationRun` by name, and the fleet's figures."""

    robots: dict[str, NavigationRun]
    reached: int
    robot_collisions: int
    """Robots whose mission ended touching another robot."""
    obstacle_collisions: int
    makespan_s: float
    """Simulated time until the last robot's mission ended."""


def navigate_fleet(
    scenario: Scenario | PathLike,
    planner: Literal["traditional", "improved"] = "improved",
    seed: int | None = None,
) -> FleetNavigation:
    """Every robot of a scenario (a fleet, or the one robot of a single-robot file) in one
    world, each with its own local planner, to the end of every robot's mission."""
    from antnav.navigation import navigate_fleet as navigate_robots
    from sim.scenario import Scenario, scenario_grid

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    fleet = navigate_robots(scenario, planner, seed)
    grid = scenario_grid(scenario)
    return FleetNavigation(
        robots={name: _run_of(outcome, grid) for name, outcome in fleet.robots},
        reached=fleet.reached,
        robot_collisions=fleet.robot_collisions,
        obstacle_collisions=fleet.obstacle_collisions,
        makespan_s=fleet.makespan_s,
    )


def _run_of(outcome: NavigationOutcome, grid: OccupancyGrid) -> NavigationRun:
    return NavigationRun(
        scenario=outcome.scenario,
        planner=outcome.planner,
        seed=outcome.seed,
        reached=outcome.reached,
        reason=outcome.reason,
        collisions=outcome.collisions,
        time_to_goal_s=outcome.time_to_goal_s,
        trajectory_length_m=outcome.trajectory_length_m,
        min_clearance_m=outcome.min_clearance_m,
        steps=outcome.steps,
        replans=outcome.replans,
        trajectory_xy_m=[(row[1], row[2]) for row in outcome.trajectory],
        trajectory=outcome.trajectory,
        global_path=list(outcome.global_path),
        global_path_xy_m=grid.cells_to_xy(outcome.global_path),
    )
