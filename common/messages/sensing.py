"""The robot's state and what it senses: odometry, moving obstacles, a sensor reading."""

from __future__ import annotations

from typing import ClassVar

import msgspec

from common.messages.fields import CellList, Count, Finite, Int32, NonNegative
from common.messages.limits import (
    MAX_COORDINATE_M,
    MAX_SPEED_MPS,
    require_pose,
    require_velocity,
    require_within,
)
from common.messages.stamp import Time
from common.obstacles import ObstacleShape


class Odometry(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The robot's pose (m, m, rad; world frame, theta from +x) and body velocity (m/s, rad/s)."""

    SCHEMA: ClassVar[str] = "antnav.Odometry"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    x: Finite
    y: Finite
    theta: Finite
    v: Finite
    w: Finite

    def __post_init__(self) -> None:
        require_pose(self.x, self.y, self.theta)
        require_velocity(self.v, self.w)


class MovingObstacle(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A moving obstacle: centre (m), velocity (m/s), shape.

    ``size_m`` is the radius of a disc or the half side of an axis-aligned square.
    """

    id: Int32
    x: Finite
    y: Finite
    vx: Finite
    vy: Finite
    shape: ObstacleShape
    size_m: NonNegative

    def __post_init__(self) -> None:
        require_within(self.x, MAX_COORDINATE_M, "x", "m")
        require_within(self.y, MAX_COORDINATE_M, "y", "m")
        require_within(self.vx, MAX_SPEED_MPS, "vx", "m/s")
        require_within(self.vy, MAX_SPEED_MPS, "vy", "m/s")
        require_within(self.size_m, MAX_COORDINATE_M, "size_m", "m")


class SensedObstaclesMsg(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """One sensor reading: blocked cells not on the known map, and moving obstacles in range.

    ``cleared``: cells a sensor that can see through free space (a laser scan) saw free
    again: no longer blocked, though an earlier reading said so (the ideal sensor never
    clears: the paper's appeared cells stay)."""

    SCHEMA: ClassVar[str] = "antnav.SensedObstacles"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    cells: CellList
    moving: list[MovingObstacle]
    cleared: CellList = []
