"""What the local planner's core publishes for each odometry it handled.

:class:`TickReporting` (mixed into :class:`~services.local_planner.core.LocalPlannerCore`)
turns the tick just handled into its ``VelocityCommand``, ``LocalPlan`` and
``NavigationStatus`` — the status naming the goal, the plan followed
(``plan_request_id``) and, when the goal ended, its ``reason_code``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import msgspec

from common.grid import OccupancyGrid
from common.messages import (
    LocalPlan,
    NavigationStatus,
    Odometry,
    ReasonCode,
    Time,
    VelocityCommand,
)
from common.robot import Pose
from services.local_planner.goals import Goal, Phase

if TYPE_CHECKING:
    from services.local_planner.navigator import NavCommand, Navigator


@dataclass(frozen=True)
class TickOutputs:
    """The messages to publish for the odometry just handled (None: nothing)."""

    command: VelocityCommand | None = None
    local_plan: LocalPlan | None = None
    status: NavigationStatus | None = None


class TickReporting:
    """The tick's messages (mixed into ``LocalPlannerCore``, whose state it uses)."""

    phase: Phase
    grid: OccupancyGrid | None
    navigator: Navigator | None
    goal: Goal | None
    _next_goal: Goal | None
    _odom: Odometry | None
    _nav: NavCommand | None
    _command: VelocityCommand | None
    _compute_ms: float | None
    _status_override: tuple[str, str] | None
    _plan_error: str
    _plan_id: str
    _final: NavigationStatus | None
    _initial_heading: float | None
    _end_code: ReasonCode

    if TYPE_CHECKING:

        def _remember_ended(self, goal_id: str) -> None: ...

    def outputs(self) -> TickOutputs:
        """The messages for the odometry just handled (after any ``on_plan``)."""
        odom = self._odom
        if odom is None:
            return TickOutputs()
        stamp = odom.stamp
        distance = self._distance_to_goal(odom)
        replans = self.navigator.replans if self.navigator is not None else 0
        if self._status_override is not None and self._status_override[0] == "stuck":
            status = self._status(odom, "stuck", self._status_override[1], replans, distance)
            self._finish(status)
            if self._command is None:  # ended before its first plan: no tick to answer
                return TickOutputs(status=status)
            return TickOutputs(self._command, self._local_plan(stamp, odom.tick), status)
        if self.phase == "idle" and self._status_override is not None:
            state, reason = self._status_override
            return TickOutputs(status=self._status(odom, state, reason, replans, distance))
        if self.phase in ("idle", "planning"):
            reason = (
                self._status_override[1]
                if self._status_override is not None
                else f"first plan failed ({self._plan_error})"
            )
            return TickOutputs(status=self._status(odom, "replanning", reason, replans, distance))
        if self.phase == "ready":
            status = self._status(odom, "ready", "", replans, distance)
            return TickOutputs(
                status=msgspec.structs.replace(status, initial_heading_rad=self._initial_heading)
            )
        if self._nav is None:  # "done" re-reported, or a tick already answered
            if self.phase == "done" and self._command is not None and self._final is not None:
                final = msgspec.structs.replace(self._final, stamp=stamp, tick=odom.tick)
                return TickOutputs(self._command, None, final)
            return TickOutputs()
        nav = self._nav
        reason = nav.replan_reason or ""
        if self._plan_error and nav.status == "replanning":
            failed = f"replan failed ({self._plan_error})"
            reason = f"{reason}; {failed}" if reason else failed
        status = self._status(
            odom,
            nav.status,
            reason,
            replans,
            distance,
            compute_ms=self._compute_ms,
            samples=nav.dwa.samples_evaluated if nav.dwa is not None else 0,
        )
        if nav.status in ("reached", "stuck"):
            self._finish(status)
        return TickOutputs(self._command, self._local_plan(stamp, odom.tick), status)

    def _finish(self, status: NavigationStatus) -> None:
        self.phase, self._final = "done", status
        if self.goal is not None:
            self._remember_ended(self.goal.goal_id)

    def _status(
        self,
        odom: Odometry,
        state: str,
        reason: str,
        replans: int,
        distance: float,
        *,
        compute_ms: float | None = None,
        samples: int | None = None,
    ) -> NavigationStatus:
        code: ReasonCode = ""
        if state == "reached":
            code = "reached"
        elif state == "stuck":
            code = self._end_code
        goal = self.goal if self.phase != "idle" else None
        return NavigationStatus(
            stamp=odom.stamp,
            tick=odom.tick,
            status=state,  # type: ignore[arg-type]
            reason=reason[:4096],
            replans=replans,
            distance_to_goal_m=distance,
            compute_ms=compute_ms,
            samples=samples,
            plan_request_id=self._plan_id,
            goal_id=goal.goal_id if goal is not None else "",
            reason_code=code,
        )

    def _local_plan(self, stamp: Time, tick: int) -> LocalPlan:
        dwa = self._nav.dwa if self._nav is not None else None
        if dwa is None:
            return LocalPlan(stamp=stamp, tick=tick, poses=[], admissible=0, samples=0)
        poses = [tuple(pose) for pose in dwa.trajectory[:, :3].tolist()]  # Python floats
        navigator = self.navigator
        assert navigator is not None
        return LocalPlan(
            stamp=stamp,
            tick=tick,
            poses=poses,
            admissible=int(dwa.admissible_count),
            samples=int(dwa.samples_evaluated),
            step_s=navigator.planner.config.window.rollout_step_s,
            radius_m=navigator.limits.radius_m,
        )

    def _distance_to_goal(self, odom: Odometry) -> float:
        grid = self.navigator.static_grid if self.navigator is not None else self.grid
        goal = self.goal if self.phase != "idle" else self._next_goal
        if grid is None or goal is None:
            return 0.0
        gx, gy = goal.xy_m if goal.xy_m is not None else grid.cell_center_xy(goal.cell_on(grid))
        distance = math.hypot(odom.x - gx, odom.y - gy)
        return distance if math.isfinite(distance) else 0.0

    @staticmethod
    def _pose(odom: Odometry) -> Pose:
        return Pose(odom.x, odom.y, odom.theta, odom.v, odom.w)

    @staticmethod
    def _velocity(odom: Odometry, v: float, w: float) -> VelocityCommand:
        return VelocityCommand(stamp=odom.stamp, tick=odom.tick, v_mps=v, w_rps=w)


__all__ = ["TickOutputs", "TickReporting"]
