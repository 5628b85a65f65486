"""Random dynamic scenarios on a shipped map: the recipe of the sweeps and the ablation.

Scenario k (``numpy.random.default_rng(1000 + k)``) keeps the map, start and
goal of its base scenario and replaces its dynamics:

* 1–2 grey-cell clusters (one or two cells) on the A* path, present from the
  start but unknown to the planners until sensed, each kept only if the goal
  stays reachable;
* 1–3 moving obstacles (disc or square, 0.25–0.45 m, 0.2–0.5 m/s) going back
  and forth at a random phase on a straight route of up to 9 free cells that
  crosses the A* path, with no route end within 3 cells of the start or 2 of
  the goal.

Same ``k``, same scenario (``benchmarks/random_scenarios.py`` runs a sweep,
``antnav experiment ablation --count N`` uses the first N).
"""

from __future__ import annotations

import math

import msgspec
import numpy as np

from common.grid import Cell, OccupancyGrid
from sim.scenario import AddedCellsSpec, MovingObstacleSpec, Scenario, scenario_grid

ROUTE_HALF_CELLS = 5
"""A route reaches up to this many cells either side of where it crosses the path."""
VARIANTS = ("improved", "traditional")


def _free_run(blocked: np.ndarray, cell: Cell, step: Cell, cells: int) -> Cell:
    """The last free cell of up to ``cells`` cells from ``cell`` in direction ``step``."""
    r, c = cell
    for _ in range(cells - 1):
        nr, nc = r + step[0], c + step[1]
        inside = 0 <= nr < blocked.shape[0] and 0 <= nc < blocked.shape[1]
        if not inside or blocked[nr, nc]:
            break
        r, c = nr, nc
    return (r, c)


def random_scenario(base: Scenario, k: int) -> Scenario:
    """Scenario ``k`` on ``base``'s map (see the module docstring)."""
    rng = np.random.default_rng(1000 + k)
    blocked = scenario_grid(base).blocked.copy()
    start_row, start_col = base.start_spec().cell or (0, 0)
    start = (int(start_row), int(start_col))
    goal = (int(base.goal_spec().cell[0]), int(base.goal_spec().cell[1]))
    from services.global_planner.astar import astar  # the planners' A*: paths agree

    path = astar(OccupancyGrid(blocked), start, goal)
    assert path is not None, f"{base.name}: no path"
    added = []
    for _ in range(int(rng.integers(1, 3))):
        i = int(rng.integers(4, len(path) - 4))
        cells = [path[i]] + ([path[i + 1]] if rng.random() < 0.5 else [])
        trial = blocked.copy()
        for cell in cells:
            trial[cell] = True
        if astar(OccupancyGrid(trial), start, goal) is None:
            continue
        blocked = trial
        added.append(AddedCellsSpec(time_s=0.0, cells=[(int(r), int(c)) for r, c in cells]))
    moving = []
    for _ in range(int(rng.integers(1, 4))):
        crossing = path[int(rng.integers(3, len(path) - 3))]
        step = [(0, 1), (1, 0)][int(rng.integers(0, 2))]
        a = _free_run(blocked, crossing, step, ROUTE_HALF_CELLS)
        b = _free_run(blocked, crossing, (-step[0], -step[1]), ROUTE_HALF_CELLS)
        near_start = min(math.dist(a, start), math.dist(b, start)) < 3
        near_goal = min(math.dist(a, goal), math.dist(b, goal)) < 2
        if a == b or near_start or near_goal:
            continue
        moving.append(
            MovingObstacleSpec(
                shape=("disc", "square")[int(rng.integers(0, 2))],
                size_m=float(rng.uniform(0.25, 0.45)),
                speed_mps=float(rng.uniform(0.2, 0.5)),
                route_cells=[a, b],
                mode="pingpong",
                phase_s=float(rng.uniform(0.0, 20.0)),
            )
        )
    return msgspec.structs.replace(
        base, name=f"{base.name}-random{k}", added_cells=added, moving_obstacles=moving,
        time_limit_s=300.0,
    )  # fmt: skip
