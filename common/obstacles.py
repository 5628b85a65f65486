"""What the robot's sensor reports about obstacles that are not on the known map."""

from __future__ import annotations

from typing import Literal

import msgspec

ObstacleShape = Literal["disc", "square"]


class MovingObstacleEstimate(msgspec.Struct, frozen=True):
    """A moving obstacle as sensed: centre, velocity and shape.

    ``size_m`` is the radius of a disc or the half side of an axis-aligned square.
    """

    id: int
    x: float
    y: float
    vx: float
    vy: float
    shape: ObstacleShape
    size_m: float


class SensedObstacles(msgspec.Struct, frozen=True):
    """One sensor reading: blocked cells not on the known map, and moving obstacles.

    ``cells`` are ``(row, col)`` pairs of the map grid.
    """

    time_s: float
    cells: list[tuple[int, int]]
    moving: list[MovingObstacleEstimate]
    cleared: list[tuple[int, int]] = []
    """Cells seen free again (see :class:`common.messages.SensedObstaclesMsg`)."""
