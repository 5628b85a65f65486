"""Footprint fitting: pruned segments a robot of radius r can follow (improved DWA)."""

from __future__ import annotations

import itertools
import math

from common.grid import Cell, OccupancyGrid
from services.local_planner.distance_field import ClearanceField
from services.local_planner.free_space import segment_has_room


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

    def fits(a: Cell, b: Cell) -> bool:
        (xa, ya), (xb, yb) = grid.cell_center_xy(a), grid.cell_center_xy(b)
        return segment_has_room(field, xa, ya, xb, yb, radius_m)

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
        while i < end:
            j = i + 1
            while j < end and fits(path[i], path[j + 1]):
                j += 1
            fitted.append(path[j])
            i = j
        if fitted[-1] != b:
            fitted.append(b)
    return fitted
