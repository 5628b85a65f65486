"""The local planner process's pure core: bus messages in, bus messages out (no network).

:class:`LocalPlannerCore` wraps :class:`~services.local_planner.navigator.Navigator`
and is the local planner of the one mission loop (:func:`antnav.mission.run_in_process`):
the service (:mod:`services.local_planner.service`) feeds it what arrives on the
bus, and :func:`antnav.replay_check.replay_commands` feeds it a
recording.  Both call, for each message:

* :meth:`~LocalPlannerCore.on_map` (``MapMsg``), :meth:`~LocalPlannerCore.on_sensed`
  (``SensedObstaclesMsg``, kept per tick until its odometry comes);
* :meth:`~LocalPlannerCore.on_odometry` → ``(command, plan_request)``: the
  velocity command of the tick (None when the tick is not answered) and the
  :class:`PlanRequest` to send first, if any;
* :meth:`~LocalPlannerCore.on_plan` with the answer to that request — a
  ``PlanResultMsg`` (the live reply), a ``GlobalPath`` carrying the request's id
  (a recording), a ``PlanError``, or None (no answer: timeout, planner down);
* :meth:`~LocalPlannerCore.outputs`: the ``VelocityCommand``, ``LocalPlan``
  and ``NavigationStatus`` to publish for the tick (in that order).

Mission phases (``phase``):

``idle``
    No mission.  The first odometry starts one (tick 0 from the simulator's
    start-up probe): a fresh Navigator on the latest map, and the first
    PlanRequest (from the odometry's cell to the goal, the configured seed).
    That odometry is *not* answered.
``planning``
    Waiting for the first plan.  A failed answer leaves the core here;
    :meth:`~LocalPlannerCore.retry_first_plan` gives a new request, and so
    does a later odometry (from its pose; a tick 0 starts a new mission) —
    until the mission ends (below).
``ready``
    The first plan is adopted; the status of the probe tick is ``ready`` with
    the start heading (Eq 4.4 for the improved DWA, None for the traditional
    one, as ``navigate`` sets it).  The next odometry — the simulator's tick 0
    of the rebuilt world — is answered, and the mission runs.
``running``
    Each odometry: ``Navigator.step(pose, k · dt, sensed of tick k)``; on a
    replan request a PlanRequest from ``navigator.replan_start(pose)`` with
    ``extra_blocked = sorted(navigator.sensed_cells)`` and ``seed + replans``;
    the reply is adopted with ``set_global_path(path, t_k, pose)``.  A failed
    replan keeps the robot braking (``Navigator`` itself brakes while it waits)
    and is asked again on a later tick (the next one, unless the service backs
    off with :meth:`~LocalPlannerCore.defer_replan`); ``no_path`` ends the mission as
    ``navigate`` does (status ``stuck``, its reason).  An odometry of tick 0
    starts a new mission; one of a tick already answered is ignored.
``done``
    ``reached`` or ``stuck`` was reported: odometry gets a zero command and the
    final status again, until a tick 0 starts a new mission.

Every mission ends (issue 9).  A plan that fails with a *permanent* error
(:data:`PERMANENT_PLAN_ERRORS`: ``bad_cell``, ``no_path``, ``too_large``,
``bad_parameter``, ``bad_request`` — asking the same again cannot succeed unless
the map changes meanwhile) is asked at most :data:`PERMANENT_ATTEMPTS` times in
a mission between two adopted plans; then the mission ends ``stuck`` with a
reason that names the error, e.g. ``first plan failed: bad_cell: start cell (8,
1) is blocked (map revision 1) (3 attempts)``.  A replan's ``no_path`` still
ends it at once, as ``navigate`` does.  A first odometry off the mission's map
ends it at once (``first plan failed: the robot at (x, y) m is off the map
…``).  A *transient* failure (no answer, ``no_map``) depends on wall time, so
the service bounds it (:meth:`~LocalPlannerCore.end_mission`, see
:mod:`services.local_planner.service`).  The ``stuck`` status of a mission that
ended before its first plan answers the odometry it planned from (the
simulator's probe), with no command: the simulator ends the mission on it.

Plan request ids are ``{robot}:m{mission}:p{n}`` (the mission's number and the
request's, counting every attempt), so a replay of a recording makes the same
ids (it sets ``next_mission`` to the recording's), and each ``NavigationStatus``
names the plan followed (``plan_request_id``): the recording tells which
answers were adopted.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, NamedTuple

import msgspec

from common.grid import Cell, OccupancyGrid
from common.messages import (
    GlobalPath,
    GoalCancel,
    LocalPlan,
    MapMsg,
    NavigationGoal,
    NavigationStatus,
    Odometry,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    ReasonCode,
    SensedObstaclesMsg,
    Time,
    VelocityCommand,
    msg_to_grid,
    msg_to_sensed,
)
from common.obstacles import SensedObstacles
from common.robot import CONTROL_PERIOD_S, Pose, RobotLimits
from services.local_planner.config import DWAConfig
from services.local_planner.navigator import NavCommand, Navigator

Variant = Literal["traditional", "improved"]
Phase = Literal["idle", "planning", "ready", "running", "done"]
FINAL_STATES = frozenset({"reached", "stuck", "canceled"})
"""Statuses that end a goal."""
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

SENSED_TICKS_KEPT = 64
"""Sensor readings kept for odometry not yet arrived (older ones are dropped)."""

ENDED_GOALS_KEPT = 64
"""Ids of ended goals remembered, so a sender repeating a goal does not start it again."""

WAITING_FOR_A_GOAL = "waiting for a goal"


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

    def describe(self) -> str:
        where = (
            f"({self.xy_m[0]:.2f}, {self.xy_m[1]:.2f}) m" if self.xy_m is not None
            else f"cell {self.cell}"
        )  # fmt: skip
        return f"goal {self.goal_id} at {where}" if self.goal_id else f"the goal at {where}"


def reason_code_for_plan_error(code: str) -> ReasonCode:
    """The goal's reason code when plans keep failing with PlanError ``code``."""
    return "no_path" if code in ("bad_cell", "no_path") else "planner_error"


_REQUEST_ID = re.compile(r":m(\d+):p(\d+)$")


def parse_request_id(request_id: str) -> tuple[int, int] | None:
    """``(mission, n)`` of a request id this core made, None for any other id."""
    match = _REQUEST_ID.search(request_id)
    return None if match is None else (int(match[1]), int(match[2]))


@dataclass(frozen=True)
class LocalPlannerSettings:
    """What the local planner needs beyond the messages: goal, robot, DWA, planning."""

    goal: Cell | None
    """The standing goal (an in-process run, a replay of an old recording): a mission
    starts on the first odometry without any NavigationGoal.  None: goals come from
    :meth:`LocalPlannerCore.on_goal` only (the service)."""
    limits: RobotLimits
    variant: Variant = "improved"
    algorithm: str = "improved-aco"
    seed: int = 0
    control_period_s: float = CONTROL_PERIOD_S
    robot: str = "robot"
    detection_radius_m: float | None = None
    """The robot's sensor range (caps the speed, see ``sensing_speed_limit_mps``)."""

    @classmethod
    def from_scenario(
        cls,
        scenario: object,
        variant: Variant = "improved",
        *,
        algorithm: str = "improved-aco",
        seed: int | None = None,
        robot: str = "robot",
        standing_goal: bool = True,
    ) -> LocalPlannerSettings:
        """The settings ``navigate(scenario, variant, seed)`` uses; with ``standing_goal``
        False, without the scenario's goal (goals come from :meth:`LocalPlannerCore.on_goal`)."""
        from sim.scenario import Scenario

        assert isinstance(scenario, Scenario)
        return cls(
            goal=tuple(scenario.goal.cell) if standing_goal else None,  # type: ignore[arg-type]
            limits=scenario.robot,
            variant=variant,
            algorithm=algorithm,
            seed=scenario.seed if seed is None else seed,
            control_period_s=scenario.control_period_s,
            robot=robot,
            detection_radius_m=scenario.detection_radius_m,
        )

    def dwa_config(self) -> DWAConfig:
        return DWAConfig.improved() if self.variant == "improved" else DWAConfig.traditional()


class OdometryDecision(NamedTuple):
    """What one odometry message leads to."""

    command: VelocityCommand | None
    """The tick's command (None: this odometry is not answered)."""
    plan_request: PlanRequest | None
    """Ask the global planner this first, then pass the answer to ``on_plan``."""


@dataclass(frozen=True)
class TickOutputs:
    """The messages to publish for the odometry just handled (None: nothing)."""

    command: VelocityCommand | None = None
    local_plan: LocalPlan | None = None
    status: NavigationStatus | None = None


class LocalPlannerCore:
    """The local planner without the network; see the module docstring.

    ``clock`` times ``Navigator.step`` for ``compute_ms`` (the only value that
    differs between two runs of the same messages).
    """

    def __init__(
        self,
        settings: LocalPlannerSettings,
        *,
        first_mission: int = 0,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.settings = settings
        self.grid: OccupancyGrid | None = None
        self.map_revision: int | None = None
        self.phase: Phase = "idle"
        self.mission = first_mission - 1
        self.next_mission: int | None = None
        """If set, the number the next mission takes (a replay aligns its numbers with the
        recording's); otherwise missions count up from ``first_mission``."""
        self.navigator: Navigator | None = None
        self.plan_failures = 0
        self.odometry_rejected = 0
        """Odometry off the mission's map (see :meth:`accepts_odometry`)."""
        self._clock = clock
        self._config = settings.dwa_config()
        self._sensed: dict[int, SensedObstaclesMsg] = {}
        self._requests = 0
        self._pending: PlanRequest | None = None
        self._pending_kind: Literal["first", "replan"] | None = None
        self._replan_wanted = False
        self._plan_id = ""
        self._last_tick: int | None = None
        self._final: NavigationStatus | None = None
        self._initial_heading: float | None = None
        self._first_odom: Odometry | None = None
        # what outputs() reports for the odometry just handled
        self._odom: Odometry | None = None
        self._nav: NavCommand | None = None
        self._command: VelocityCommand | None = None
        self._compute_ms: float | None = None
        self._status_override: tuple[str, str] | None = None
        self._plan_error = ""
        self._last_plan_error = ""
        self._permanent_failures = 0
        """Permanent plan failures since the mission began or last adopted a plan."""
        self.goal: Goal | None = None
        """The goal of the current (or last) mission."""
        self._next_goal: Goal | None = None
        """A goal received and not started yet (the next odometry starts it)."""
        self._ended_goals: list[str] = []
        self._goal_began_s = 0.0
        self.latest_odometry: Odometry | None = None
        """The newest odometry accepted (a goal arriving while idle starts from it)."""
        self.goals_received = 0
        self.goals_repeated = 0
        self._goal_cell: Cell = (0, 0)
        self._end_code: ReasonCode = "stuck"

    # --- inputs ------------------------------------------------------------------

    def on_map(self, msg: MapMsg) -> None:
        """Keep the latest map (a running mission keeps the map it started with)."""
        if self.map_revision is not None and msg.revision < self.map_revision:
            return
        self.grid = msg_to_grid(msg)
        self.map_revision = msg.revision

    def on_sensed(self, msg: SensedObstaclesMsg) -> None:
        """Keep a sensor reading until the odometry of its tick arrives."""
        self._sensed[msg.tick] = msg
        if len(self._sensed) > SENSED_TICKS_KEPT:
            for tick in sorted(self._sensed)[: len(self._sensed) - SENSED_TICKS_KEPT]:
                del self._sensed[tick]

    def has_sensed(self, tick: int) -> bool:
        """Whether the reading of ``tick`` has arrived."""
        return tick in self._sensed

    def reset(self, *, keep_sensed: bool = False, keep_goal: bool = True) -> None:
        """Forget the mission (the simulator went away, or restarted its world); the next
        odometry starts a new one — for the same goal, unless it ended or ``keep_goal`` is
        False."""
        if keep_goal and self.phase in ("planning", "ready", "running") and self._next_goal is None:
            self._next_goal = self.goal
        if not keep_sensed:
            self.latest_odometry = None
        self.phase = "idle"
        self.navigator = None
        self._pending = None
        self._pending_kind = None
        self._replan_wanted = False
        self._last_tick = None
        self._final = None
        self._permanent_failures = 0
        if not keep_sensed:
            self._sensed.clear()
        self._clear_tick()

    # --- goals -------------------------------------------------------------------------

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

    def _clear_tick(self) -> None:
        self._odom = None
        self._nav = None
        self._command = None
        self._compute_ms = None
        self._status_override = None
        self._plan_error = ""

    # --- odometry --------------------------------------------------------------------

    def accepts_odometry(self, msg: Odometry) -> bool:
        """Whether ``msg`` can be this mission's robot: once a mission has its first plan,
        a pose off its map cannot (the simulator ends a mission at the map's edge), so
        such an odometry is garbage and must neither be answered nor count as a tick."""
        if self.phase not in ("ready", "running", "done") or self.navigator is None:
            return True
        grid = self.navigator.static_grid
        return grid.contains(grid.xy_to_cell(msg.x, msg.y))

    def on_odometry(self, msg: Odometry) -> OdometryDecision:
        """Handle the odometry of tick ``msg.tick``; see the module docstring."""
        self._clear_tick()
        if not self.accepts_odometry(msg):
            self.odometry_rejected += 1
            return OdometryDecision(None, None)
        self.latest_odometry = msg
        if msg.tick == 0 and self.phase in ("planning", "running", "done"):
            self.reset(keep_sensed=True)  # a new tick 0: a new world, the goal again
        if self.phase in ("idle", "planning"):
            return self._start_mission(msg)
        if self._last_tick is not None and msg.tick <= self._last_tick:
            return OdometryDecision(None, None)  # a tick already answered
        self._odom = msg
        self._last_tick = msg.tick
        sensed_msg = self._sensed.pop(msg.tick, None)
        for tick in [t for t in self._sensed if t < msg.tick]:
            del self._sensed[tick]
        if self.phase == "done":
            self._command = self._velocity(msg, 0.0, 0.0)
            return OdometryDecision(self._command, None)
        self.phase = "running"
        assert self.navigator is not None
        time_s = msg.tick * self.settings.control_period_s
        pose = Pose(msg.x, msg.y, msg.theta, msg.v, msg.w)
        sensed = (
            msg_to_sensed(sensed_msg)
            if sensed_msg is not None
            else SensedObstacles(time_s=time_s, cells=[], moving=[])
        )
        goal = self.goal
        if (
            goal is not None
            and goal.time_limit_s is not None
            and time_s - self._goal_began_s >= goal.time_limit_s - 1e-9
        ):
            self._command = self._velocity(msg, 0.0, 0.0)
            self.end_mission(f"the goal's time limit of {goal.time_limit_s:g} s passed", "timeout")
            return OdometryDecision(self._command, None)
        began = self._clock()
        nav = self.navigator.step(pose, time_s, sensed)
        self._compute_ms = 1000.0 * (self._clock() - began)
        self._nav = nav
        self._command = self._velocity(msg, nav.v_mps, nav.w_rps)
        if nav.status in ("reached", "stuck"):
            return OdometryDecision(self._command, None)
        if nav.replan_reason is not None:
            self._replan_wanted = True
        request = None
        if self._replan_wanted:
            request = self._request(
                "replan",
                self.navigator.replan_start(pose),
                self.settings.seed + self.navigator.replans,
                sorted(self.navigator.sensed_cells),
            )
        return OdometryDecision(self._command, request)

    def _start_mission(self, msg: Odometry) -> OdometryDecision:
        if self.phase == "idle":
            goal = self._next_goal
            if goal is None and self.settings.goal is not None:
                goal = Goal("", cell=self.settings.goal)
            if goal is None:
                self._status_override = ("idle", WAITING_FOR_A_GOAL)
                self._odom = msg
                return OdometryDecision(None, None)
            if self.grid is None:
                self._status_override = ("replanning", "waiting for the map")
                self._odom = msg
                return OdometryDecision(None, None)
            self.mission = self.mission + 1 if self.next_mission is None else self.next_mission
            self.next_mission = None
            self._requests = 0
            self.goal, self._next_goal = goal, None
            self._end_code = "stuck"
            self._goal_began_s = msg.tick * self.settings.control_period_s
            goal_cell = goal.cell_on(self.grid)
            self._goal_cell = goal_cell
            self.navigator = Navigator(
                self.grid, goal_cell, self.settings.limits, self._config,
                self.settings.detection_radius_m,
            )  # fmt: skip
            self._plan_id = ""
            self._final = None
            self._last_tick = None
            self._permanent_failures = 0
            self.phase = "planning"
            self._first_odom, self._odom = msg, msg
            if not self.grid.contains(goal_cell):
                self.end_mission(
                    f"{FIRST_PLAN_FAILED}: {goal.describe()} is off the map "
                    f"({self.grid.rows}×{self.grid.cols} cells, map revision {self.map_revision})",
                    "no_path",
                )
                return OdometryDecision(None, None)
            if self.grid.blocked[goal_cell]:
                self.end_mission(
                    f"{FIRST_PLAN_FAILED}: {goal.describe()} is in blocked cell {goal_cell} "
                    f"(map revision {self.map_revision})",
                    "no_path",
                )
                return OdometryDecision(None, None)
        self._first_odom = msg  # plan from the newest pose
        self._odom = msg
        request = self.retry_first_plan()
        if request is None:  # the simulator's robot is not on this map: nothing to plan
            grid = self.navigator.static_grid if self.navigator is not None else self.grid
            assert grid is not None
            self.end_mission(
                f"{FIRST_PLAN_FAILED}: the robot at ({msg.x:.2f}, {msg.y:.2f}) m is off the "
                f"map ({grid.rows}×{grid.cols} cells, map revision {self.map_revision})",
                "off_map",
            )
        return OdometryDecision(None, request)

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

    # --- plans -------------------------------------------------------------------------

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
        if kind == "replan" and isinstance(reply, PlanError) and reply.code == "no_path":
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

    # --- outputs -------------------------------------------------------------------------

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
        poses = [(float(x), float(y), float(t)) for x, y, t in dwa.trajectory[:, :3]]
        return LocalPlan(
            stamp=stamp,
            tick=tick,
            poses=poses,
            admissible=int(dwa.admissible_count),
            samples=int(dwa.samples_evaluated),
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


__all__ = [
    "FIRST_PLAN_FAILED",
    "NO_PATH_REASON",
    "PERMANENT_ATTEMPTS",
    "PERMANENT_PLAN_ERRORS",
    "REPLAN_FAILED",
    "LocalPlannerCore",
    "LocalPlannerSettings",
    "OdometryDecision",
    "PlanReply",
    "TickOutputs",
    "parse_request_id",
]
