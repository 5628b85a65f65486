"""Goals at runtime in the local planner's core: which goal runs, which waits, which ended.

:class:`Goal` is a mission's target (a ``NavigationGoal`` in metres, or the standing goal
of an in-process run, a cell); :class:`GoalHandling` is the part of
:class:`~services.local_planner.core.LocalPlannerCore` that takes goals and cancels:
a new goal preempts the current one (its final ``canceled`` status, reason code
``preempted``), a repeated id changes nothing, a cancel ends the goal or is answered
``idle`` when there is nothing to cancel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import msgspec

from common.grid import Cell, OccupancyGrid
from common.messages import GoalCancel, NavigationGoal, NavigationStatus, Odometry, ReasonCode, Time

if TYPE_CHECKING:
    from services.local_planner.navigator import Navigator

ENDED_GOALS_KEPT = 64
"""Ids of ended goals remembered, so a sender repeating a goal does not start it again."""

WAITING_FOR_A_GOAL = "waiting for a goal"

Phase = Literal["idle", "planning", "ready", "running", "done"]


@dataclass(frozen=True)
class Goal:
    """Where a mission drives to: a :class:`NavigationGoal`, or the standing goal of the
    settings (a cell, id "")."""

    goal_id: str
    xy_m: tuple[float, float] | None = None
    """The goal in metres in the map frame (None: the centre of ``cell``)."""
    cell: Cell | None = None
    theta_rad: float | None = None
    tolerance_m: float | None = None
    time_limit_s: float | None = None

    @classmethod
    def from_msg(cls, msg: NavigationGoal) -> Goal:
        return cls(
            goal_id=msg.goal_id,
            xy_m=(msg.x, msg.y),
            theta_rad=msg.theta_rad,
            tolerance_m=msg.tolerance_m,
            time_limit_s=msg.time_limit_s,
        )

    def cell_on(self, grid: OccupancyGrid) -> Cell:
        """The goal's cell on ``grid`` (possibly off it)."""
        if self.cell is not None:
            return self.cell
        assert self.xy_m is not None
        return grid.xy_to_cell(*self.xy_m)

    def exact_xy_on(self, grid: OccupancyGrid) -> tuple[float, float] | None:
        """The goal point where it is not its cell's centre (None: the centre, which the
        navigator takes by default)."""
        if self.xy_m is None:
            return None
        cx, cy = grid.cell_center_xy(self.cell_on(grid))
        x, y = self.xy_m
        return None if abs(x - cx) <= 1e-9 and abs(y - cy) <= 1e-9 else (x, y)

    def describe(self) -> str:
        where = (
            f"({self.xy_m[0]:.2f}, {self.xy_m[1]:.2f}) m" if self.xy_m is not None
            else f"cell {self.cell}"
        )  # fmt: skip
        return f"goal {self.goal_id} at {where}" if self.goal_id else f"the goal at {where}"


def reason_code_for_plan_error(code: str) -> ReasonCode:
    """The goal's reason code when plans keep failing with PlanError ``code``."""
    return "no_path" if code in ("bad_cell", "no_path") else "planner_error"


class GoalHandling:
    """Goals and cancels (mixed into ``LocalPlannerCore``, whose state it uses)."""

    phase: Phase
    goal: Goal | None
    _next_goal: Goal | None
    _ended_goals: list[str]
    latest_odometry: Odometry | None
    navigator: Navigator | None
    goals_received: int
    goals_repeated: int
    _plan_id: str

    if TYPE_CHECKING:

        def reset(self, *, keep_sensed: bool = False, keep_goal: bool = True) -> None: ...
        def _distance_to_goal(self, odom: Odometry) -> float: ...

    def on_goal(self, msg: NavigationGoal) -> list[NavigationStatus]:
        """A new goal: it preempts the current one (whose final ``canceled`` status, reason
        code ``preempted``, is returned to publish now) and starts on the next odometry
        (the service hands it :attr:`latest_odometry` at once).  A goal with the id of the
        current, pending or a recently ended goal changes nothing (a repeat)."""
        ids = {g.goal_id for g in (self.goal, self._next_goal) if g is not None and self._live(g)}
        if msg.goal_id in ids or msg.goal_id in self._ended_goals:
            self.goals_repeated += 1
            return []
        self.goals_received += 1
        ended = self._abandon("preempted", f"preempted by goal {msg.goal_id}")
        self._next_goal = Goal.from_msg(msg)
        return ended

    def on_cancel(self, msg: GoalCancel) -> list[NavigationStatus]:
        """Cancel the current or pending goal (``goal_id`` "" = whichever there is)."""
        wanted = msg.goal_id
        pending = self._next_goal
        if pending is not None and wanted in ("", pending.goal_id):
            self._next_goal = None
            self._remember_ended(pending.goal_id)
            status = self._final_status_for(pending, "canceled", "canceled before it started")
            return [status]
        current = self.goal
        if current is None or not self._live(current) or wanted not in ("", current.goal_id):
            return [self._nothing_to_cancel(wanted)]
        return self._abandon("canceled", "canceled")

    def _nothing_to_cancel(self, goal_id: str) -> NavigationStatus:
        """The answer to a cancel with nothing to cancel (so the sender hears back)."""
        what = f"goal {goal_id} is not running" if goal_id else "no goal is running"
        status = self._final_status_for(Goal(""), "idle", f"nothing to cancel: {what}", "")
        return msgspec.structs.replace(status, goal_id=goal_id)

    def _live(self, goal: Goal) -> bool:
        return goal is self._next_goal or self.phase in ("planning", "ready", "running")

    def _abandon(self, code: ReasonCode, reason: str) -> list[NavigationStatus]:
        """End the current mission ``canceled`` (if one runs); the statuses to publish."""
        if self.phase == "done":
            self.reset(keep_sensed=True, keep_goal=False)
        if self.phase == "idle" or self.goal is None:
            return []
        goal = self.goal
        self._remember_ended(goal.goal_id)
        status = self._final_status_for(goal, "canceled", reason, code)
        self.reset(keep_sensed=True, keep_goal=False)
        return [status]

    def _final_status_for(
        self, goal: Goal, state: str, reason: str, code: ReasonCode = "canceled"
    ) -> NavigationStatus:
        odom = self.latest_odometry
        return NavigationStatus(
            stamp=odom.stamp if odom is not None else Time.now(),
            tick=odom.tick if odom is not None else 0,
            status=state,  # type: ignore[arg-type]
            reason=reason,
            replans=self.navigator.replans if self.navigator is not None else 0,
            distance_to_goal_m=self._distance_to_goal(odom) if odom is not None else 0.0,
            plan_request_id=self._plan_id,
            goal_id=goal.goal_id,
            reason_code=code,
        )

    def _remember_ended(self, goal_id: str) -> None:
        if goal_id:
            self._ended_goals.append(goal_id)
            del self._ended_goals[:-ENDED_GOALS_KEPT]

    @property
    def has_goal(self) -> bool:
        """Whether a mission runs or a goal waits to start."""
        return self._next_goal is not None or self.phase in ("planning", "ready", "running")


__all__ = [
    "ENDED_GOALS_KEPT",
    "WAITING_FOR_A_GOAL",
    "Goal",
    "GoalHandling",
    "Phase",
    "reason_code_for_plan_error",
]
