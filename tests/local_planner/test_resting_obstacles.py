"""Behaviour ``resting_obstacles``: the cells under obstacles at rest, blocked in a replan."""

from __future__ import annotations

import numpy as np

from common.grid import OccupancyGrid
from common.obstacles import MovingObstacleEstimate
from services.local_planner.behaviours.resting_obstacles import cells_under, replan_blocked

GRID = OccupancyGrid(np.zeros((3, 4), dtype=bool))  # 1 m cells; row 0 is y in [2, 3]


def _obstacle(x: float, y: float, shape: str, size_m: float) -> MovingObstacleEstimate:
    return MovingObstacleEstimate(0, x, y, 0.0, 0.0, shape, size_m)  # type: ignore[arg-type]


def test_a_disc_covers_the_cells_its_circle_meets_and_a_square_those_its_box_meets() -> None:
    assert cells_under(GRID, [_obstacle(1.5, 1.5, "disc", 0.3)]) == {(1, 1)}
    # centred on a corner, radius 0.4: the four cells round it, not the diagonal ones past
    assert cells_under(GRID, [_obstacle(2.0, 2.0, "disc", 0.4)]) == {(0, 1), (0, 2), (1, 1), (1, 2)}
    # radius 0.6 from (1.5, 1.5): the side neighbours (0.5 m away) but not the diagonal
    # cell (0, 2), whose corner is 0.71 m away; a square of half side 0.6 reaches it
    disc = cells_under(GRID, [_obstacle(1.5, 1.5, "disc", 0.6)])
    assert (0, 2) not in disc and (1, 2) in disc
    square = cells_under(GRID, [_obstacle(1.5, 1.5, "square", 0.6)])
    assert (0, 2) in square  # the box's corner reaches the diagonal cell
    assert cells_under(GRID, [_obstacle(9.0, 9.0, "disc", 0.3)]) == set()  # off the map


def test_a_replan_blocks_the_sensed_cells_and_the_resting_ones_but_start_and_goal() -> None:
    sensed, resting = [(0, 3), (2, 3)], [(1, 1), (1, 2), (2, 3)]
    assert replan_blocked(sensed, resting, [(1, 1)]) == [(0, 3), (1, 2), (2, 3)]
    # a sensed cell stays blocked even on the goal (there is no path there)
    assert replan_blocked(sensed, resting, [(0, 3), (1, 1), (1, 2), (2, 3)]) == [(0, 3), (2, 3)]
