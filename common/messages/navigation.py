"""Local planning and goals on the wire: the velocity command, the chosen trajectory, the
navigator's status, and the goals that start and cancel a navigation."""

from __future__ import annotations

from typing import Annotated, ClassVar

import msgspec

from common.messages.fields import (
    Count,
    Finite,
    GoalId,
    NavState,
    NonNegative,
    ReasonCode,
    Text,
)
from common.messages.limits import MAX_POSES, require_pose, require_poses, require_velocity
from common.messages.stamp import Time


class VelocityCommand(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The local planner's command for control tick ``tick``."""

    SCHEMA: ClassVar[str] = "antnav.VelocityCommand"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    v_mps: Finite
    w_rps: Finite

    def __post_init__(self) -> None:
        require_velocity(self.v_mps, self.w_rps, "v_mps", "w_rps")


class LocalPlan(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The chosen DWA trajectory as ``[x_m, y_m, theta_rad]`` poses, and how many samples
    were evaluated (``samples``) and survived the obstacle check (``admissible``).

    The poses start at the robot's pose at ``stamp`` and are ``step_s`` apart (0: not
    said; old recordings); ``radius_m`` is the robot's.  A fleet's robots predict each
    other from these (issue 11, ``navigator.cooperation``).
    """

    SCHEMA: ClassVar[str] = "antnav.LocalPlan"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    poses: Annotated[list[tuple[Finite, Finite, Finite]], msgspec.Meta(max_length=MAX_POSES)]
    admissible: Count
    samples: Count
    step_s: NonNegative = 0.0
    radius_m: NonNegative = 0.0

    def __post_init__(self) -> None:
        require_poses(self.poses)


class NavigationStatus(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """What the local planner is doing, and why (``reason`` is empty when there is none).

    ``initial_heading_rad`` (only in a ``ready`` status): the start heading the
    simulator gives the robot, None = keep the scenario's.  ``compute_ms`` and
    ``samples``: the wall time of this tick's navigator step and the DWA samples
    it evaluated (None when no step ran).  ``plan_request_id``: the
    :class:`PlanRequest` whose global path the robot follows now (empty before
    the first plan), so a recording tells which plan replies were adopted.
    """

    SCHEMA: ClassVar[str] = "antnav.NavigationStatus"
    VERSION: ClassVar[int] = 1

    stamp: Time
    tick: Count
    status: NavState
    reason: Text
    replans: Count
    distance_to_goal_m: NonNegative
    initial_heading_rad: Finite | None = None
    compute_ms: NonNegative | None = None
    samples: Count | None = None
    plan_request_id: Annotated[str, msgspec.Meta(max_length=128)] = ""
    goal_id: Annotated[str, msgspec.Meta(max_length=128)] = ""
    """The goal this status is about ("" when idle, or for the standing goal of an
    in-process run)."""
    reason_code: ReasonCode = ""
    """Why the goal ended (in a ``reached``, ``stuck`` or ``canceled`` status), else ""."""


class NavigationGoal(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Drive to ``(x, y)`` m in the map frame, like Nav2's NavigateToPose goal.

    ``goal_id`` names the goal: the statuses and the outcome about it carry it, and a
    goal with the id of the current one changes nothing (a sender may repeat it until
    it sees a status).  A new id preempts the current goal.  ``theta_rad``: the heading
    to turn to once there (None: any).  ``tolerance_m``: how close counts as reached
    (None: the local planner's default).  ``time_limit_s``: simulated seconds after
    which the goal ends ``stuck`` / ``timeout`` (None: no limit).
    """

    SCHEMA: ClassVar[str] = "antnav.NavigationGoal"
    VERSION: ClassVar[int] = 1

    stamp: Time
    goal_id: GoalId
    x: Finite
    y: Finite
    theta_rad: Finite | None = None
    tolerance_m: Annotated[float, msgspec.Meta(gt=0.0, le=1.0e3)] | None = None
    time_limit_s: Annotated[float, msgspec.Meta(gt=0.0, le=1.0e7)] | None = None

    def __post_init__(self) -> None:
        require_pose(self.x, self.y, 0.0 if self.theta_rad is None else self.theta_rad)


class GoalCancel(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Cancel goal ``goal_id`` ("" = whatever goal is current); the robot brakes."""

    SCHEMA: ClassVar[str] = "antnav.GoalCancel"
    VERSION: ClassVar[int] = 1

    stamp: Time
    goal_id: Annotated[str, msgspec.Meta(max_length=128)] = ""
