"""The occupancy grid every antnav process shares (paper section 2.1).

Internal convention: cells are addressed ``(row, col)``, zero-based, row 0 is
the first line of the map file (the top of the picture), columns grow to the
right.  ``blocked[row, col]`` is ``True`` for an impassable cell (the paper's
"1").  The paper numbers cells 1-based with x = row (down) and y = column
(right) (Eq 2.1); :func:`paper_to_cell` and :func:`cell_to_paper` convert.

World coordinates follow ROS map_server: the origin is the world position of
the lower-left corner of the grid, x to the right, y up, so the top row of the
file is the largest y.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

Cell = tuple[int, int]


class GridError(ValueError):
    """A cell or grid argument that cannot be used (off the map, blocked, malformed)."""


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A 2-D occupancy grid with its metric placement.

    ``blocked`` is a C-contiguous boolean array of shape ``(rows, cols)``.
    ``cell_size_m`` is the side of one square cell in metres and
    ``origin_xy_m`` the world position of the grid's lower-left corner.
    """

    blocked: np.ndarray
    cell_size_m: float = 1.0
    origin_xy_m: tuple[float, float] = (0.0, 0.0)
    source: str = field(default="<memory>")

    def __post_init__(self) -> None:
        blocked = np.ascontiguousarray(self.blocked, dtype=np.bool_)
        if blocked.ndim != 2 or blocked.shape[0] == 0 or blocked.shape[1] == 0:
            raise GridError(f"{self.source}: a grid needs at least one row and one column")
        if not (np.isfinite(self.cell_size_m) and self.cell_size_m > 0):
            raise GridError(f"{self.source}: cell size must be a positive number of metres")
        blocked.setflags(write=False)
        object.__setattr__(self, "blocked", blocked)

    @property
    def rows(self) -> int:
        return int(self.blocked.shape[0])

    @property
    def cols(self) -> int:
        return int(self.blocked.shape[1])

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    def contains(self, cell: Cell) -> bool:
        row, col = cell
        return 0 <= row < self.rows and 0 <= col < self.cols

    def is_free(self, cell: Cell) -> bool:
        return self.contains(cell) and not bool(self.blocked[cell[0], cell[1]])

    def require_free(self, cell: Cell, role: str) -> None:
        """Raise :class:`GridError` naming ``role`` (e.g. "start") if ``cell`` is unusable."""
        row, col = cell
        if not self.contains(cell):
            raise GridError(
                f"{role} cell ({row}, {col}) is off the map "
                f"(rows 0..{self.rows - 1}, cols 0..{self.cols - 1})"
            )
        if self.blocked[row, col]:
            raise GridError(f"{role} cell ({row}, {col}) is blocked")

    def with_blocked(self, cells: list[Cell] | np.ndarray) -> OccupancyGrid:
        """A copy with extra cells blocked (sensed or added obstacles)."""
        blocked = self.blocked.copy()
        for row, col in cells:
            if self.contains((int(row), int(col))):
                blocked[int(row), int(col)] = True
        return OccupancyGrid(blocked, self.cell_size_m, self.origin_xy_m, self.source)

    def cell_center_xy(self, cell: Cell) -> tuple[float, float]:
        """World (x, y) in metres of a cell's centre."""
        row, col = cell
        x = self.origin_xy_m[0] + (col + 0.5) * self.cell_size_m
        y = self.origin_xy_m[1] + (self.rows - row - 0.5) * self.cell_size_m
        return (x, y)

    def xy_to_cell(self, x: float, y: float) -> Cell:
        """The cell containing world point (x, y); may be off the map."""
        col = int(np.floor((x - self.origin_xy_m[0]) / self.cell_size_m))
        row = self.rows - 1 - int(np.floor((y - self.origin_xy_m[1]) / self.cell_size_m))
        return (row, col)

    @property
    def extent_xy_m(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the map in world metres (the outer cell edges)."""
        x_min, y_min = self.origin_xy_m
        return (
            x_min,
            x_min + self.cols * self.cell_size_m,
            y_min,
            y_min + self.rows * self.cell_size_m,
        )

    def free_cell_at_xy(self, x: float, y: float, role: str) -> Cell:
        """The free cell containing world point (x, y) in metres.

        :class:`GridError` naming ``role`` (e.g. "start" or "--start-xy") when the point is
        not a finite number, lies off the map (the far edges belong to no cell) or in a
        blocked cell.
        """
        where = f"{role} ({x:g}, {y:g}) m"
        if not (np.isfinite(x) and np.isfinite(y)):
            raise GridError(f"{where} is not a finite point")
        x_min, x_max, y_min, y_max = self.extent_xy_m
        cell = self.xy_to_cell(x, y)
        if not self.contains(cell):
            raise GridError(
                f"{where} is off the map (x {x_min:g} to {x_max:g} m, y {y_min:g} to {y_max:g} m)"
            )
        if self.blocked[cell]:
            raise GridError(f"{where} is in blocked cell ({cell[0]}, {cell[1]})")
        return cell

    def cells_to_xy(self, cells: list[Cell] | tuple[Cell, ...]) -> list[tuple[float, float]]:
        """World (x, y) in metres of each cell's centre, in order (a path in the map frame)."""
        return [self.cell_center_xy(cell) for cell in cells]


def paper_to_cell(x: int, y: int) -> Cell:
    """Paper coordinates (1-based, x = row down, y = column right; Eq 2.1) to ``(row, col)``."""
    return (x - 1, y - 1)


def cell_to_paper(cell: Cell) -> tuple[int, int]:
    """``(row, col)`` to the paper's 1-based ``(x, y)`` (Eq 2.1)."""
    return (cell[0] + 1, cell[1] + 1)


def paper_number_to_cell(n: int, cols: int) -> Cell:
    """The paper's grid number n (1-based, row-major; Eq 2.1) to ``(row, col)``."""
    return ((n - 1) // cols, (n - 1) % cols)
