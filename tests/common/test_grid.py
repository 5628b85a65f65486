"""OccupancyGrid's map frame: ROS map_server's x right, y up, origin at the lower-left corner."""

from __future__ import annotations

import numpy as np
import pytest

from common.grid import GridError, OccupancyGrid


@pytest.fixture
def grid() -> OccupancyGrid:
    """3 rows × 4 columns of 0.25 m, origin (-1, 2); cell (1, 2) blocked."""
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[1, 2] = True
    return OccupancyGrid(blocked, 0.25, (-1.0, 2.0))


def test_extent_is_the_outer_cell_edges(grid: OccupancyGrid) -> None:
    assert grid.extent_xy_m == (-1.0, 0.0, 2.0, 2.75)


def test_row_0_is_the_top_of_the_map(grid: OccupancyGrid) -> None:
    assert grid.cell_center_xy((0, 0)) == (-0.875, 2.625)
    assert grid.cell_center_xy((2, 3)) == (-0.125, 2.125)
    assert grid.cells_to_xy([(0, 0), (2, 3)]) == [(-0.875, 2.625), (-0.125, 2.125)]


@pytest.mark.parametrize("cell", [(0, 0), (0, 3), (2, 0), (2, 3), (1, 1)])
def test_free_cell_at_a_cell_centre_is_that_cell(
    grid: OccupancyGrid, cell: tuple[int, int]
) -> None:
    assert grid.free_cell_at_xy(*grid.cell_center_xy(cell), "start") == cell


def test_the_near_edges_belong_to_the_map_the_far_edges_do_not(grid: OccupancyGrid) -> None:
    assert grid.free_cell_at_xy(-1.0, 2.0, "start") == (2, 0)
    with pytest.raises(GridError, match=r"^start \(0, 2\) m is off the map \(x -1 to 0 m"):
        grid.free_cell_at_xy(0.0, 2.0, "start")
    with pytest.raises(GridError, match="off the map"):
        grid.free_cell_at_xy(-0.5, 2.75, "start")


def test_a_point_in_a_blocked_cell_names_the_cell(grid: OccupancyGrid) -> None:
    x, y = grid.cell_center_xy((1, 2))
    with pytest.raises(
        GridError, match=r"^--goal-xy \(-0.375, 2.375\) m is in blocked cell \(1, 2\)$"
    ):
        grid.free_cell_at_xy(x, y, "--goal-xy")


@pytest.mark.parametrize("x", [float("nan"), float("inf")])
def test_a_point_that_is_not_finite_is_refused(grid: OccupancyGrid, x: float) -> None:
    with pytest.raises(GridError, match="not a finite point"):
        grid.free_cell_at_xy(x, 2.1, "start")
