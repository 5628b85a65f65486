"""Exact clearance from any point to the known blocked cells, for the DWA rollout.

Decision (clearance accuracy): an EDT sampled at cell centres is off by up to
half a cell, and the world's collision model is a disc against *closed*
squares.  So the clearance of a point is computed **exactly**: the Euclidean
distance from the point to the nearest blocked cell's closed square (0 on its
boundary or inside), capped at a horizon ``horizon_m``.  To keep that cheap,
each free cell stores the short list of blocked cells that can be the nearest
one for *some* point of that cell; a query is then one cell lookup plus a
point-to-square distance per listed cell.

How the list is built (once per grid, cached by the planner):

1. ``scipy.ndimage.distance_transform_edt`` on the free mask, with indices,
   gives for every free cell c the blocked cell b0 whose centre is nearest to
   c's centre.
2. U_c = max over c's four corners of dist(corner, square b0) bounds the
   clearance of every point of c from above (distance to a convex set is
   convex, so its maximum over the cell is at a corner).
3. The nearest blocked square b* of a point p in c satisfies
   gap(c, b*) ≤ dist(p, b*) ≤ U_c, where gap is the distance between the two
   squares; and if dist(p, b*) ≤ horizon then gap(c, b*) ≤ horizon.  Listing
   every blocked b with gap(c, b) ≤ min(U_c, horizon) therefore makes
   min(listed distances, horizon) = min(true clearance, horizon) exactly.

The query itself (:func:`services.local_planner.kernels.static_clearance_m`)
lives beside the rollout kernels that inline it: numba's on-disk cache only
notices edits to the file of the cached function, so every kernel the rollout
calls is kept in that one file.

Decision (map edge): outside the map counts as blocked.  The grid is padded with
one ring of blocked cells, which gives the exact distance to the map edge for
points on the map; a point beyond the ring has clearance 0.  The robot must not
leave the map the global planner planned on, so this is the conservative choice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.ndimage import distance_transform_edt

from common.grid import OccupancyGrid

_GAP_TOL_CELLS = 1e-9


@dataclass(frozen=True, eq=False)
class ClearanceField:
    """Candidate lists for exact, horizon-capped clearance queries on one grid.

    The field covers the grid plus one ring of blocked cells (``rows``, ``cols``
    include the ring); ``origin_xy_m`` is the ring's lower-left corner.  Cells
    are row-major with row 0 at the top, as in :class:`OccupancyGrid`.
    ``candidate_start[i]:candidate_start[i + 1]`` indexes the centres
    ``candidate_x_m`` / ``candidate_y_m`` of the blocked cells listed for cell i;
    ``cell_floor_m[i]`` bounds the capped clearance of every point of cell i
    from below, so a query that only needs to beat a smaller value can skip it.
    """

    origin_xy_m: tuple[float, float]
    cell_size_m: float
    rows: int
    cols: int
    horizon_m: float
    cell_blocked: np.ndarray
    cell_floor_m: np.ndarray
    candidate_start: np.ndarray
    candidate_x_m: np.ndarray
    candidate_y_m: np.ndarray


def build_clearance_field(grid: OccupancyGrid, horizon_m: float) -> ClearanceField:
    """The :class:`ClearanceField` of ``grid`` for clearances up to ``horizon_m``."""
    if not (math.isfinite(horizon_m) and horizon_m > 0):
        raise ValueError(f"horizon_m must be a positive number, got {horizon_m}")
    padded = np.ones((grid.rows + 2, grid.cols + 2), dtype=np.bool_)
    padded[1:-1, 1:-1] = grid.blocked
    _, nearest = distance_transform_edt(~padded, return_indices=True)
    nearest_row = np.ascontiguousarray(nearest[0], dtype=np.int64)
    nearest_col = np.ascontiguousarray(nearest[1], dtype=np.int64)
    horizon_cells = horizon_m / grid.cell_size_m
    start, cand_row, cand_col, floor = _candidate_lists(
        padded, nearest_row, nearest_col, horizon_cells
    )
    size = grid.cell_size_m
    origin_x = grid.origin_xy_m[0] - size
    origin_y = grid.origin_xy_m[1] - size
    rows = padded.shape[0]
    cand_x = origin_x + (cand_col + 0.5) * size
    cand_y = origin_y + (rows - cand_row - 0.5) * size
    return ClearanceField(
        origin_xy_m=(origin_x, origin_y),
        cell_size_m=size,
        rows=rows,
        cols=padded.shape[1],
        horizon_m=float(horizon_m),
        cell_blocked=np.ascontiguousarray(padded.ravel()),
        cell_floor_m=np.ascontiguousarray(floor * size),
        candidate_start=start,
        candidate_x_m=np.ascontiguousarray(cand_x, dtype=np.float64),
        candidate_y_m=np.ascontiguousarray(cand_y, dtype=np.float64),
    )


@njit(cache=True, nogil=True)
def _corner_bound_cells(row: int, col: int, b_row: int, b_col: int) -> float:
    """Max over the corners of cell (row, col) of the distance to square (b_row, b_col).

    In cells.
    """
    worst = 0.0
    for corner_dr in (-0.5, 0.5):
        for corner_dc in (-0.5, 0.5):
            dy = max(abs(row + corner_dr - b_row) - 0.5, 0.0)
            dx = max(abs(col + corner_dc - b_col) - 0.5, 0.0)
            worst = max(worst, math.sqrt(dx * dx + dy * dy))
    return worst


@njit(cache=True, nogil=True)
def _scan_cell(
    blocked: np.ndarray,
    row: int,
    col: int,
    reach_cells: float,
    out_row: np.ndarray,
    out_col: np.ndarray,
    offset: int,
    write: bool,
) -> tuple[int, float]:
    """Count (and if ``write``, store from ``offset``) the blocked cells with gap ≤ reach.

    Also returns the smallest gap found (inf if none), in cells.
    """
    rows, cols = blocked.shape
    half = math.floor(reach_cells) + 1
    found = 0
    nearest_gap = math.inf
    for b_row in range(max(row - half, 0), min(row + half, rows - 1) + 1):
        gap_r = max(abs(b_row - row) - 1, 0)
        for b_col in range(max(col - half, 0), min(col + half, cols - 1) + 1):
            if not blocked[b_row, b_col]:
                continue
            gap_c = max(abs(b_col - col) - 1, 0)
            gap = math.sqrt(gap_r * gap_r + gap_c * gap_c)
            if gap <= reach_cells:
                if write:
                    out_row[offset + found] = b_row
                    out_col[offset + found] = b_col
                found += 1
                nearest_gap = min(nearest_gap, gap)
    return found, nearest_gap


@njit(cache=True, nogil=True)
def _candidate_lists(
    blocked: np.ndarray,
    nearest_row: np.ndarray,
    nearest_col: np.ndarray,
    horizon_cells: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """CSR lists of the blocked cells with gap(c, b) ≤ min(U_c, horizon) per cell (see module doc).

    Also the floor of each cell, in cells: the smallest listed gap (0 for a
    blocked cell, the horizon for an empty list), a lower bound of the capped
    clearance of every point in the cell.
    """
    rows, cols = blocked.shape
    reach = np.full(rows * cols, -1.0)
    floor = np.zeros(rows * cols)
    start = np.zeros(rows * cols + 1, dtype=np.int64)
    no_output = np.empty(0, dtype=np.int64)
    for row in range(rows):
        for col in range(cols):
            cell = row * cols + col
            count = 0
            if not blocked[row, col]:
                bound = _corner_bound_cells(row, col, nearest_row[row, col], nearest_col[row, col])
                reach[cell] = min(bound, horizon_cells) + _GAP_TOL_CELLS
                count, nearest_gap = _scan_cell(
                    blocked, row, col, reach[cell], no_output, no_output, 0, False
                )
                floor[cell] = min(nearest_gap, horizon_cells)
            start[cell + 1] = start[cell] + count
    cand_row = np.empty(start[-1], dtype=np.int64)
    cand_col = np.empty(start[-1], dtype=np.int64)
    for row in range(rows):
        for col in range(cols):
            cell = row * cols + col
            if reach[cell] >= 0.0:
                _scan_cell(blocked, row, col, reach[cell], cand_row, cand_col, start[cell], True)
    return start, cand_row, cand_col, floor
