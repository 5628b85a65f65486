"""Exact contact between the robot's circular footprint and the world's obstacles.

Definitions (the simulator is the referee, so they are strict):

- The footprint is the closed disc of radius ``radius_m >= 0`` around the robot
  centre; ``radius_m = 0`` is the paper's point robot.
- A blocked cell is its CLOSED square (edges and corners included), as in
  :mod:`common.geometry`'s line-of-sight test.
- Everything outside the map rectangle is blocked.
- A moving obstacle is a closed disc (``size_m`` = radius) or a closed
  axis-aligned square (``size_m`` = half side).
- TOUCHING COUNTS AS COLLISION: the footprint collides when the distance from
  its centre to an obstacle is ``<= radius_m`` (a point robot collides on a
  blocked cell's boundary).  So :func:`clearance_m` ``<= 0`` exactly when
  :func:`footprint_collides` is true.

The swept check (:func:`first_contact_on_arc`) samples the exact arc of one
control period (Eq 4.1 integrated, :mod:`sim.kinematics`) at a spacing no coarser
than :func:`sweep_spacing_m` in robot-relative motion, plus the end pose.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from common.grid import Cell, OccupancyGrid
from common.obstacles import ObstacleShape
from sim.kinematics import arc_poses

MAX_SWEEP_SPACING_M = 0.05
"""The swept check tests poses at most this far apart (and at most r/2 for r > 0)."""


class ObstacleFootprint(NamedTuple):
    """A moving obstacle's shape at one instant: closed disc or closed axis-aligned square."""

    shape: ObstacleShape
    x_m: float
    y_m: float
    size_m: float
    """Radius of a disc, half side of a square."""
    id: int = -1


class Contact(NamedTuple):
    """What a footprint touched: ``kind`` is "cell", "off_map" or "moving"."""

    kind: str
    cell: Cell | None = None
    obstacle_id: int | None = None


def distance_to_box_m(
    px_m: float, py_m: float, x_lo_m: float, y_lo_m: float, x_hi_m: float, y_hi_m: float
) -> float:
    """Euclidean distance from a point to a closed axis-aligned box (0 inside or on it)."""
    dx = max(x_lo_m - px_m, 0.0, px_m - x_hi_m)
    dy = max(y_lo_m - py_m, 0.0, py_m - y_hi_m)
    return math.hypot(dx, dy)


def distance_to_obstacle_m(obstacle: ObstacleFootprint, px_m: float, py_m: float) -> float:
    """Distance from a point to a moving obstacle's closed shape (0 inside or on it)."""
    if obstacle.shape == "disc":
        return max(math.hypot(px_m - obstacle.x_m, py_m - obstacle.y_m) - obstacle.size_m, 0.0)
    h = obstacle.size_m
    return distance_to_box_m(
        px_m, py_m, obstacle.x_m - h, obstacle.y_m - h, obstacle.x_m + h, obstacle.y_m + h
    )


def cell_box_m(grid: OccupancyGrid, cell: Cell) -> tuple[float, float, float, float]:
    """``(x_lo, y_lo, x_hi, y_hi)`` of a cell's closed square (the cell may be off the map)."""
    row, col = cell
    s = grid.cell_size_m
    x_lo = grid.origin_xy_m[0] + col * s
    y_lo = grid.origin_xy_m[1] + (grid.rows - 1 - row) * s
    return (x_lo, y_lo, x_lo + s, y_lo + s)


def cells_meeting_disc(
    grid: OccupancyGrid, x_m: float, y_m: float, radius_m: float, *, on_map_only: bool = True
) -> list[Cell]:
    """Every cell whose closed square meets the closed disc ``(x, y, radius_m)``.

    With ``on_map_only=False`` off-map cells (row or col outside the grid) are
    included too, but only the ring of them next to the map: a disc that
    reaches past the map touches that ring first, and a huge disc (a sensor
    range of 10⁶ m) must not mean 10¹² candidates.  The candidate window is one
    cell wider than needed on each side, so floating-point rounding of the
    division cannot drop a cell; the exact distance test decides.
    """
    s = grid.cell_size_m
    ox, oy = grid.origin_xy_m
    ring = 0 if on_map_only else 1
    col_lo = max(math.floor((x_m - radius_m - ox) / s) - 1, -ring)
    col_hi = min(math.floor((x_m + radius_m - ox) / s) + 1, grid.cols - 1 + ring)
    y_lo_index = max(math.floor((y_m - radius_m - oy) / s) - 1, -ring)  # from the bottom
    y_hi_index = min(math.floor((y_m + radius_m - oy) / s) + 1, grid.rows - 1 + ring)
    found: list[Cell] = []
    for y_index in range(y_lo_index, y_hi_index + 1):
        row = grid.rows - 1 - y_index
        for col in range(col_lo, col_hi + 1):
            if on_map_only and not grid.contains((row, col)):
                continue
            if distance_to_box_m(x_m, y_m, *cell_box_m(grid, (row, col))) <= radius_m:
                found.append((row, col))
    return found


def grid_contact(grid: OccupancyGrid, x_m: float, y_m: float, radius_m: float) -> Contact | None:
    """The first blocked or off-map cell the closed footprint touches, or None."""
    centre = grid.xy_to_cell(x_m, y_m)
    if not grid.contains(centre):  # beyond the ring cells_meeting_disc looks at
        return Contact("off_map", cell=centre)
    for row, col in cells_meeting_disc(grid, x_m, y_m, radius_m, on_map_only=False):
        if not grid.contains((row, col)):
            return Contact("off_map", cell=(row, col))
        if grid.blocked[row, col]:
            return Contact("cell", cell=(row, col))
    return None


def footprint_hits_grid(grid: OccupancyGrid, x_m: float, y_m: float, radius_m: float) -> bool:
    """Whether the closed footprint touches a blocked cell or leaves the map (touching counts)."""
    return grid_contact(grid, x_m, y_m, radius_m) is not None


def footprint_hits_obstacle(
    obstacle: ObstacleFootprint, x_m: float, y_m: float, radius_m: float
) -> bool:
    """Whether the closed footprint touches a moving obstacle's closed shape."""
    return distance_to_obstacle_m(obstacle, x_m, y_m) <= radius_m


def footprint_contact(
    grid: OccupancyGrid,
    obstacles: Sequence[ObstacleFootprint],
    x_m: float,
    y_m: float,
    radius_m: float,
    *,
    static_m: float | None = None,
) -> Contact | None:
    """The first thing the footprint touches (grid first, then moving obstacles), or None.

    ``static_m``: the point's :func:`static_distance_m`, if known; the grid's cells are
    then only searched when it is within reach of the footprint (a hair more, for
    rounding: the search decides).
    """
    if static_m is None or static_m <= radius_m + 1e-9:
        contact = grid_contact(grid, x_m, y_m, radius_m)
        if contact is not None:
            return contact
    for obstacle in obstacles:
        if footprint_hits_obstacle(obstacle, x_m, y_m, radius_m):
            return Contact("moving", obstacle_id=obstacle.id)
    return None


def footprint_collides(
    grid: OccupancyGrid,
    obstacles: Sequence[ObstacleFootprint],
    x_m: float,
    y_m: float,
    radius_m: float,
) -> bool:
    """Whether the footprint touches anything: blocked cell, off-map, or moving obstacle."""
    return footprint_contact(grid, obstacles, x_m, y_m, radius_m) is not None


def blocked_cell_boxes_m(grid: OccupancyGrid) -> np.ndarray:
    """``(n, 4)`` array of ``(x_lo, y_lo, x_hi, y_hi)`` for every blocked cell (for clearance)."""
    rows, cols = np.nonzero(grid.blocked)
    s = grid.cell_size_m
    x_lo = grid.origin_xy_m[0] + cols * s
    y_lo = grid.origin_xy_m[1] + (grid.rows - 1 - rows) * s
    return np.stack([x_lo, y_lo, x_lo + s, y_lo + s], axis=1).astype(np.float64)


def clearance_m(
    grid: OccupancyGrid,
    obstacles: Sequence[ObstacleFootprint],
    x_m: float,
    y_m: float,
    radius_m: float,
    *,
    cell_boxes_m: np.ndarray | None = None,
    static_m: float | None = None,
) -> float:
    """Distance from the footprint's edge to the nearest obstacle (metric, Tables 3–4).

    The nearest obstacle is any blocked cell, the outside of the map, or a
    moving obstacle.  The value is ``distance(centre, obstacle) - radius_m``; it
    is ``<= 0`` exactly when the footprint collides (``-radius_m`` when the centre
    is inside an obstacle).  ``cell_boxes_m`` may pass a precomputed
    :func:`blocked_cell_boxes_m` of ``grid``, ``static_m`` the point's
    :func:`static_distance_m` if the caller has it.
    """
    if static_m is None:
        static_m = static_distance_m(grid, x_m, y_m, cell_boxes_m=cell_boxes_m)
    nearest_m = static_m
    for obstacle in obstacles:
        nearest_m = min(nearest_m, distance_to_obstacle_m(obstacle, x_m, y_m))
    return nearest_m - radius_m


def static_distance_m(
    grid: OccupancyGrid, x_m: float, y_m: float, *, cell_boxes_m: np.ndarray | None = None
) -> float:
    """Distance from the point to the nearest blocked cell or the outside of the map (the
    static part of :func:`clearance_m`, before the footprint's radius comes off)."""
    boxes = blocked_cell_boxes_m(grid) if cell_boxes_m is None else cell_boxes_m
    map_x_lo, map_y_lo = grid.origin_xy_m
    map_x_hi = map_x_lo + grid.cols * grid.cell_size_m
    map_y_hi = map_y_lo + grid.rows * grid.cell_size_m
    nearest_m = max(
        min(x_m - map_x_lo, map_x_hi - x_m, y_m - map_y_lo, map_y_hi - y_m), 0.0
    )  # distance to the off-map region
    if len(boxes):
        dx = np.maximum(np.maximum(boxes[:, 0] - x_m, x_m - boxes[:, 2]), 0.0)
        dy = np.maximum(np.maximum(boxes[:, 1] - y_m, y_m - boxes[:, 3]), 0.0)
        nearest_m = min(nearest_m, float(np.sqrt(np.min(dx * dx + dy * dy))))
    return nearest_m


def sweep_spacing_m(radius_m: float) -> float:
    """Largest allowed distance between tested poses: ``min(0.05 m, r/2)`` (0.05 m for a point)."""
    return min(MAX_SWEEP_SPACING_M, radius_m / 2.0) if radius_m > 0.0 else MAX_SWEEP_SPACING_M


def sweep_times_s(
    v_mps: float, dt_s: float, radius_m: float, obstacle_speed_mps: float = 0.0
) -> np.ndarray:
    """Elapsed times in ``(0, dt_s]`` at which the swept check tests the footprint.

    Evenly spaced, ending with ``dt_s`` (the end pose).  Their number is chosen so
    that neither the robot (``|v| dt``) nor a moving obstacle relative to it
    (``(|v| + obstacle_speed) dt``) moves more than :func:`sweep_spacing_m`
    between two samples.  The start pose (elapsed 0) is the previous period's
    end pose and is not repeated.
    """
    travel_m = (abs(v_mps) + abs(obstacle_speed_mps)) * dt_s
    # The 1e-9 keeps e.g. 0.15 / 0.05 = 3.0000000000000004 at 3 samples.
    n = max(1, math.ceil(travel_m / sweep_spacing_m(radius_m) - 1e-9))
    return np.arange(1, n + 1, dtype=np.float64) / n * dt_s  # last is exactly dt_s


def first_contact_on_arc(
    grid: OccupancyGrid,
    obstacles_at: Callable[[float], Sequence[ObstacleFootprint]],
    x_m: float,
    y_m: float,
    theta_rad: float,
    v_mps: float,
    w_rps: float,
    dt_s: float,
    radius_m: float,
    obstacle_speed_mps: float = 0.0,
) -> tuple[float, Contact] | None:
    """Swept check over one period: the first sampled contact along the exact arc, or None.

    ``obstacles_at(elapsed_s)`` gives the moving obstacles' shapes ``elapsed_s``
    after the start of the period; ``obstacle_speed_mps`` is their largest speed
    (it refines the sampling, see :func:`sweep_times_s`).  Returns the elapsed
    time of the first colliding sample and what was touched.
    """
    times_s = sweep_times_s(v_mps, dt_s, radius_m, obstacle_speed_mps)
    xs, ys, _ = arc_poses(x_m, y_m, theta_rad, v_mps, w_rps, times_s)
    for t_s, px, py in zip(times_s, xs, ys, strict=True):
        contact = footprint_contact(grid, obstacles_at(float(t_s)), float(px), float(py), radius_m)
        if contact is not None:
            return (float(t_s), contact)
    return None


def swept_collision(
    grid: OccupancyGrid,
    obstacles_at: Callable[[float], Sequence[ObstacleFootprint]],
    x_m: float,
    y_m: float,
    theta_rad: float,
    v_mps: float,
    w_rps: float,
    dt_s: float,
    radius_m: float,
    obstacle_speed_mps: float = 0.0,
) -> bool:
    """Whether driving ``(v, w)`` for ``dt_s`` from the pose touches anything.

    Same sampling as :func:`first_contact_on_arc`.
    """
    return (
        first_contact_on_arc(
            grid,
            obstacles_at,
            x_m,
            y_m,
            theta_rad,
            v_mps,
            w_rps,
            dt_s,
            radius_m,
            obstacle_speed_mps,
        )
        is not None
    )
