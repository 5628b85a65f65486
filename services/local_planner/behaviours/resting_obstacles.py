"""Addition: moving obstacles at rest become blocked cells for a replan (a parked robot).

The global planner plans over cells; a moving obstacle is the DWA's business.  One
that stands still on the path (a robot parked at its goal, a stalled cart) leaves
the robot without progress, and every replan leads through it again.  So the cells
its footprint covers while it rests are blocked in the replan's request (for that
plan only: the obstacle may move on) - never the robot's own cell or its goal.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from common.grid import Cell, OccupancyGrid
from common.obstacles import MovingObstacleEstimate


def cells_under(grid: OccupancyGrid, obstacles: Sequence[MovingObstacleEstimate]) -> set[Cell]:
    """The cells whose square meets an obstacle's footprint (a disc of radius ``size_m``;
    a square of half side ``size_m``)."""
    cells: set[Cell] = set()
    half = grid.cell_size_m / 2.0
    for obstacle in obstacles:
        reach = obstacle.size_m
        lo_r, lo_c = grid.xy_to_cell(obstacle.x - reach, obstacle.y + reach)
        hi_r, hi_c = grid.xy_to_cell(obstacle.x + reach, obstacle.y - reach)
        for r in range(max(0, lo_r), min(grid.rows - 1, hi_r) + 1):
            for c in range(max(0, lo_c), min(grid.cols - 1, hi_c) + 1):
                cx, cy = grid.cell_center_xy((r, c))
                dx = max(abs(obstacle.x - cx) - half, 0.0)
                dy = max(abs(obstacle.y - cy) - half, 0.0)
                meets = (
                    max(dx, dy) <= reach
                    if obstacle.shape == "square"
                    else (math.hypot(dx, dy) <= reach)
                )
                if meets:
                    cells.add((r, c))
    return cells


def replan_blocked(
    sensed: Iterable[Cell], resting: Iterable[Cell], keep_free: Iterable[Cell]
) -> list[Cell]:
    """The cells a replan blocks, sorted: the sensed ones, and the resting ones but
    ``keep_free`` (a sensed cell on the goal stays blocked: there is no path)."""
    return sorted(set(sensed) | (set(resting) - set(keep_free)))


def start_cell(grid: OccupancyGrid, x_m: float, y_m: float) -> Cell:
    """The cell a replan starts from: the robot's own, or the nearest free one of ``grid``
    (the robot may stand in a cell sensed blocked since, and a plan must start free)."""
    cell = grid.xy_to_cell(x_m, y_m)
    if grid.is_free(cell):
        return cell
    free = np.argwhere(~grid.blocked)
    centres = np.array([grid.cell_center_xy((r, c)) for r, c in free])
    nearest = int(np.argmin(np.hypot(centres[:, 0] - x_m, centres[:, 1] - y_m)))
    return (int(free[nearest][0]), int(free[nearest][1]))
