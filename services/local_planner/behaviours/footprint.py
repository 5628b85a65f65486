"""Footprint fitting: pruned segments a robot of radius r can follow (improved DWA)."""

from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable

from common.grid import Cell, OccupancyGrid
from services.local_planner.distance_field import ClearanceField
from services.local_planner.free_space import segment_has_room
from services.local_planner.rollout import field_clearance_m


def fit_footprint(
    nodes: list[Cell],
    path: list[Cell],
    grid: OccupancyGrid,
    field: ClearanceField,
    radius_m: float,
) -> list[Cell]:
    """Pruned ``nodes`` whose segments the robot's footprint fits along.

    Redundant-node deletion (section 4.2.1) tests segments for a point: an
    any-angle segment may graze a blocked corner, which a robot of radius r
    cannot follow.  Decision: a segment that passes closer than r to a blocked
    cell is replaced by the global ``path`` between its ends, pruned greedily
    with the same test (a node kept only where the straight line on would graze).
    """
    fits = _segment_test(grid, field, radius_m)

    def nearest(cell: Cell) -> int:
        return min(range(len(path)), key=lambda i: math.dist(path[i], cell))

    fitted = [nodes[0]]
    for a, b in itertools.pairwise(nodes):
        if fits(a, b):
            fitted.append(b)
            continue
        # this segment grazes an obstacle: follow the global path from a to b instead,
        # keeping its nodes only where the straight line on would graze
        i, end = nearest(a), nearest(b)
        if fitted[-1] != path[i]:
            fitted.append(path[i])
        for node in _pruned(path, i, end, fits)[1:]:
            fitted.append(node)
        if fitted[-1] != b:
            fitted.append(b)
    return fitted


def needs_room_path(
    path: list[Cell], grid: OccupancyGrid, field: ClearanceField, room_m: float
) -> bool:
    """Whether some cell of ``path`` has its centre within ``room_m`` of a blocked cell
    (a node there is out of the robot's reach: see :func:`room_path`)."""
    clearance = _centre_clearance(grid, field)
    return any(clearance(cell) <= room_m for cell in path)


def fit_room_path(
    path: list[Cell],
    grid: OccupancyGrid,
    field: ClearanceField,
    room_m: float,
    tracking_m: float,
) -> tuple[list[Cell], int]:
    """The room path's nodes and how many of its cells lack room (0: it is all drivable).

    ``room_m`` is radius + safety margin.  The :func:`room_path` is pruned
    greedily, each segment as long as one that keeps ``room_m + tracking_m``
    allows (the tracker leaves a node anywhere within ``tracking_m``, its
    acceptance radius, and the segment on from there must still keep
    ``room_m``, see :mod:`.subgoal_room`), or, where no such segment goes past
    the next node, as one that keeps ``room_m``.
    """
    clearance = _centre_clearance(grid, field)
    cells = room_path(path, grid, lambda cell: clearance(cell) > room_m, room_m)
    roomless = sum(clearance(cell) <= room_m for cell in cells[1:-1])
    comfortable = _segment_test(grid, field, room_m + tracking_m)
    enough = _segment_test(grid, field, room_m)
    last = len(cells) - 1
    kept, i = [cells[0]], 0
    while i < last:
        j = _farthest(cells, i, last, comfortable)
        i = _farthest(cells, i, last, enough) if j == i + 1 else j
        kept.append(cells[i])
    return kept, roomless


def _segment_test(
    grid: OccupancyGrid, field: ClearanceField, room_m: float
) -> Callable[[Cell, Cell], bool]:
    """Whether the straight segment between two cell centres keeps more than ``room_m``."""

    def fits(a: Cell, b: Cell) -> bool:
        (xa, ya), (xb, yb) = grid.cell_center_xy(a), grid.cell_center_xy(b)
        return segment_has_room(field, xa, ya, xb, yb, room_m)

    return fits


def _farthest(path: list[Cell], i: int, last: int, fits: Callable[[Cell, Cell], bool]) -> int:
    """The index of the next node kept after ``path[i]``: the farthest up to ``last`` to which
    the straight segments fit, one after the other (at least ``i + 1``)."""
    j = i + 1
    while j < last and fits(path[i], path[j + 1]):
        j += 1
    return j


def _pruned(
    path: list[Cell], first: int, last: int, fits: Callable[[Cell, Cell], bool]
) -> list[Cell]:
    """``path[first..last]`` greedily pruned: from each kept node on to :func:`_farthest`."""
    kept = [path[first]]
    i = first
    while i < last:
        i = _farthest(path, i, last, fits)
        kept.append(path[i])
    return kept


def _centre_clearance(grid: OccupancyGrid, field: ClearanceField) -> Callable[[Cell], float]:
    """Clearance of a cell's centre (memoised)."""
    memo: dict[Cell, float] = {}

    def clearance(cell: Cell) -> float:
        if cell not in memo:
            memo[cell] = field_clearance_m(field, *grid.cell_center_xy(cell))
        return memo[cell]

    return clearance


def room_path(
    path: list[Cell], grid: OccupancyGrid, has_room: Callable[[Cell], bool], room_m: float
) -> list[Cell]:
    """The cell path from ``path[0]`` to ``path[-1]`` through the fewest cells without room,
    then the shortest: Dijkstra over the free cells within a band of ⌈room / cell⌉ + 1
    cells (Chebyshev) around ``path``, 8-connected without cutting a corner of the band.

    Entering a cell without room costs more than any detour through the band, so
    the path leaves such cells only where the band has no roomy way round (the
    global path itself is always in the band: a path always exists).
    """
    band_cells = math.ceil(room_m / grid.cell_size_m) + 1
    band: set[Cell] = set()
    for r, c in path:
        for dr in range(-band_cells, band_cells + 1):
            for dc in range(-band_cells, band_cells + 1):
                cell = (r + dr, c + dc)
                if grid.contains(cell) and grid.is_free(cell):
                    band.add(cell)
    penalty = math.sqrt(2.0) * len(band) + 1.0
    start, goal = path[0], path[-1]
    cost: dict[Cell, float] = {start: 0.0}
    came_from: dict[Cell, Cell] = {}
    queue: list[tuple[float, Cell]] = [(0.0, start)]
    while queue:
        so_far, cell = heapq.heappop(queue)
        if cell == goal:
            break
        if so_far > cost[cell]:
            continue
        r, c = cell
        for dr, dc in itertools.product((-1, 0, 1), repeat=2):
            nxt = (r + dr, c + dc)
            if nxt == cell or nxt not in band:
                continue
            if dr and dc and ((r + dr, c) not in band or (r, c + dc) not in band):
                continue  # no corner cutting
            step = math.hypot(dr, dc) * (1.0 if has_room(nxt) or nxt == goal else penalty)
            if so_far + step < cost.get(nxt, math.inf):
                cost[nxt] = so_far + step
                came_from[nxt] = cell
                heapq.heappush(queue, (so_far + step, nxt))
    cells = [goal]
    while cells[-1] != start:
        cells.append(came_from[cells[-1]])
    return cells[::-1]
