"""Plan requests in the local planner's core: asking, retrying, adopting, giving up.

:class:`PlanRequests` is the part of :class:`~services.local_planner.core.LocalPlannerCore`
that makes :class:`PlanRequest` messages (ids ``{robot}:m{mission}:p{n}``) and takes
their answers: a path is adopted (a mission's first plan, or a replan); a *permanent*
error (:data:`PERMANENT_PLAN_ERRORS`) ends the mission after :data:`PERMANENT_ATTEMPTS`
attempts, a replan's ``no_path`` at once; a transient one (no answer, ``no_map``) is
the service's to bound (:meth:`PlanRequests.end_mission`).
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Literal

from common.grid import Cell
from common.messages import (
    GlobalPath,
    Odometry,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    ReasonCode,
)
from common.robot import Pose
from services.local_planner.goals import Phase, reason_code_for_plan_error

if TYPE_CHECKING:
    from services.local_planner.core import LocalPlannerSettings
    from services.local_planner.navigator import Navigator

PlanReply = PlanResultMsg | GlobalPath | PlanError | None

NO_PATH_REASON = "no path to the goal on the map with the sensed cells"
"""The reason ``navigate`` reports when a replan finds no path."""

PERMANENT_PLAN_ERRORS = frozenset(
    {"bad_cell", "no_path", "too_large", "bad_parameter", "bad_request"}
)
"""PlanError codes that the same request, asked again, cannot escape (only a map change
could): start or goal blocked or off the map, no route, beyond the planner's limits, a
request it cannot use.  ``no_map`` and no answer at all are transient."""

PERMANENT_ATTEMPTS = 3
"""Permanent failures (of the first plan, or of replans since the last adopted plan) that
end the mission: a map update already on its way still gets its chance."""

FIRST_PLAN_FAILED = "first plan failed"
REPLAN_FAILED = "replan failed"

_REQUEST_ID = re.compile(r":m(\d+):p(\d+)$")


def parse_request_id(request_id: str) -> tuple[int, int] | None:
    """``(mission, n)`` of a request id this core made, None for any other id."""
    match = _REQUEST_ID.search(request_id)
    return None if match is None else (int(match[1]), int(match[2]))


class PlanRequests:
    """Requests and answers (mixed into ``LocalPlannerCore``, whose state it uses)."""

    settings: LocalPlannerSettings
    phase: Phase
    mission: int
    navigator: Navigator | None
    plan_failures: int
    _requests: int
    _pending: PlanRequest | None
    _pending_kind: Literal["first", "replan"] | None
    _replan_wanted: bool
    _replan_around_resting: bool
    _plan_id: str
    _first_odom: Odometry | None
    _odom: Odometry | None
    _initial_heading: float | None
    _status_override: tuple[str, str] | None
    _plan_error: str
    _last_plan_error: str
    _permanent_failures: int
    _goal_cell: Cell
    _end_code: ReasonCode

    if TYPE_CHECKING:

        @staticmethod
        def _pose(odom: Odometry) -> Pose: ...

    def retry_first_plan(self) -> PlanRequest | None:
        """A new request for the mission's first plan (None unless in ``planning``, or
        when the robot is off the map)."""
        if self.phase != "planning":
            return None
        assert self.navigator is not None and self._first_odom is not None
        grid = self.navigator.static_grid
        odom = self._first_odom
        start = grid.xy_to_cell(odom.x, odom.y)
        if not grid.contains(start):
            return None
        return self._request("first", start, self.settings.seed, [])

    def _request(
        self, kind: Literal["first", "replan"], start: Cell, seed: int, extra: list[Cell]
    ) -> PlanRequest:
        request = PlanRequest(
            request_id=f"{self.settings.robot}:m{self.mission}:p{self._requests}",
            algorithm=self.settings.algorithm,  # type: ignore[arg-type]
            start=(int(start[0]), int(start[1])),
            goal=(int(self._goal_cell[0]), int(self._goal_cell[1])),
            seed=seed,
            extra_blocked=[(int(r), int(c)) for r, c in extra],
        )
        self._requests += 1
        self._pending, self._pending_kind = request, kind
        return request

    @property
    def pending_request(self) -> PlanRequest | None:
        """The request whose answer ``on_plan`` waits for."""
        return self._pending

    @property
    def pending_is_replan(self) -> bool:
        """Whether :attr:`pending_request` is a replan (not a mission's first plan)."""
        return self._pending is not None and self._pending_kind == "replan"

    @property
    def last_plan_error(self) -> str:
        """The latest failed plan's error (``code: message``, or no answer), "" if none."""
        return self._last_plan_error

    def end_mission(self, reason: str, code: ReasonCode = "stuck") -> None:
        """End the mission now, ``stuck`` with ``reason`` (nothing pending any more).

        What the service calls when a plan keeps failing for longer than it waits
        (a transient failure: its patience is wall time, which the core does not see);
        the core calls it itself for a permanent one.  No-op without a mission.
        """
        if self.phase in ("idle", "done"):
            return
        self._pending, self._pending_kind = None, None
        self._replan_wanted = False
        self._status_override = ("stuck", reason)
        self._end_code = code
        self.phase = "done"

    def defer_replan(self) -> None:
        """Do not ask the pending replan now: it stays wanted, and the next odometry
        makes a new request (the robot keeps braking meanwhile).

        What the service does while it backs off after a failed replan.  The tick's
        command is the one :meth:`on_odometry` made, as if the request had gone
        unanswered, so a replay (which answers it with None) makes the same commands.
        """
        if not self.pending_is_replan:
            return
        self._pending, self._pending_kind = None, None
        self._plan_error = f"{self._last_plan_error}; waiting to ask again"

    def on_plan(self, reply: PlanReply) -> bool:
        """The answer to :attr:`pending_request`; True when its path was adopted.

        A reply for another request id is ignored (False, still pending).
        """
        pending, kind = self._pending, self._pending_kind
        if pending is None:
            return False
        if reply is not None and reply.request_id != pending.request_id:
            return False
        self._pending, self._pending_kind = None, None
        assert self.navigator is not None
        if isinstance(reply, PlanResultMsg | GlobalPath) and len(reply.path) >= 1:
            path = [(int(r), int(c)) for r, c in reply.path]
            self._plan_id = pending.request_id
            if kind == "first":
                odom = self._first_odom
                assert odom is not None
                time_s = odom.tick * self.settings.control_period_s
                pose = None if odom.tick == 0 else self._pose(odom)
                self.navigator.set_global_path(path, time_s, pose)
                self._initial_heading = (
                    self.navigator.initial_heading_rad((odom.x, odom.y))
                    if self.settings.variant == "improved"
                    else None
                )
                self.phase = "ready"
            else:
                assert self._odom is not None
                odom = self._odom
                self.navigator.set_global_path(
                    path, odom.tick * self.settings.control_period_s, self._pose(odom)
                )
                self._replan_wanted = False
            self._replan_around_resting = True
            self._permanent_failures = 0
            return True
        self.plan_failures += 1
        if isinstance(reply, PlanError):
            self._plan_error = f"{reply.code}: {reply.message}"
        else:
            self._plan_error = "no answer from the global planner"
        self._last_plan_error = self._plan_error
        permanent = isinstance(reply, PlanError) and reply.code in PERMANENT_PLAN_ERRORS
        if permanent:
            self._permanent_failures += 1
        if (
            kind == "replan"
            and isinstance(reply, PlanError)
            and reply.code == "no_path"
            and self._replan_around_resting
            and set(map(tuple, pending.extra_blocked)) - self.navigator.sensed_cells
        ):  # the obstacles at rest closed the way, but they may move: ask without them
            self._replan_around_resting = False
            self._replan_wanted = True
            self._permanent_failures -= 1
        elif kind == "replan" and isinstance(reply, PlanError) and reply.code == "no_path":
            self._status_override = ("stuck", NO_PATH_REASON)  # navigate ends here too
            self._end_code = "no_path"
            self.phase = "done"
        elif permanent and self._permanent_failures >= PERMANENT_ATTEMPTS:
            assert isinstance(reply, PlanError)
            what = FIRST_PLAN_FAILED if kind == "first" else REPLAN_FAILED
            self.end_mission(
                f"{what}: {self._plan_error} ({self._permanent_failures} attempts)",
                reason_code_for_plan_error(reply.code),
            )
        return False


__all__ = [
    "FIRST_PLAN_FAILED",
    "NO_PATH_REASON",
    "PERMANENT_ATTEMPTS",
    "PERMANENT_PLAN_ERRORS",
    "REPLAN_FAILED",
    "PlanReply",
    "PlanRequests",
    "parse_request_id",
]
