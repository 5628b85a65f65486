"""The simulator on the wire: its clock, its truth at each tick, and how a mission ended."""

from __future__ import annotations

from typing import Annotated, ClassVar

import msgspec

from common.messages.fields import CellList, ClockMode, Count, Finite, NonNegative, ShortText, Text
from common.messages.limits import require_pose, require_velocity
from common.messages.sensing import MovingObstacle
from common.messages.stamp import Time


class ClockTick(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The simulator's clock: tick ``tick`` begins at simulated time ``stamp``."""

    SCHEMA: ClassVar[str] = "antnav.ClockTick"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    mode: ClockMode


class RobotState(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A robot's true pose (m, m, rad) and body velocity (m/s, rad/s)."""

    x: Finite
    y: Finite
    theta: Finite
    v: Finite
    w: Finite

    def __post_init__(self) -> None:
        require_pose(self.x, self.y, self.theta)
        require_velocity(self.v, self.w)


class GroundTruth(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The simulator's truth at a tick: robot, every moving obstacle, contact, and the
    cells that have appeared so far (all of them, so a late reader needs no history)."""

    SCHEMA: ClassVar[str] = "antnav.GroundTruth"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    robot: RobotState
    moving: list[MovingObstacle]
    collided: bool
    appeared: CellList


class MissionOutcome(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """How a run ended; the fields of ``antnav navigate --json`` (without the traces).

    ``min_clearance_m`` is None when nothing was ever in range,
    ``time_to_goal_s`` None when the goal was not reached.
    """

    SCHEMA: ClassVar[str] = "antnav.MissionOutcome"
    VERSION: ClassVar[int] = 1

    stamp: Time
    reached: bool
    collisions: Count
    min_clearance_m: Finite | None
    trajectory_length_m: NonNegative
    time_to_goal_s: NonNegative | None
    steps: Count
    replans: Count
    compute_ms_per_step: NonNegative
    samples_per_step: NonNegative
    reason: Text
    scenario: ShortText = ""
    planner: ShortText = ""
    seed: Count = 0
    goal_id: Annotated[str, msgspec.Meta(max_length=128)] = ""
    """The goal this mission drove to."""
    reason_code: ShortText = ""
    """The local planner's reason code for the end (``ReasonCode``), or ``collision`` /
    ``time_limit`` when the simulator ended it."""
