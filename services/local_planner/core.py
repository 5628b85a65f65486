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

Mission phases (``phase``): ``idle`` (no mission: with no goal the odometry gets an
``idle`` status and no command; with a goal it starts one — a fresh Navigator on the
latest map and the first PlanRequest, that odometry not answered); ``planning`` (waiting
for the first plan, asked again until adopted or the mission ends: see
:mod:`services.local_planner.plan_requests`); ``ready`` (the first plan adopted: the
status is ``ready`` with the start heading, Eq 4.4 for the improved DWA; the next
odometry, the simulator's tick of the rebuilt world, is answered); ``running`` (each
odometry: ``Navigator.step(pose, k · dt, sensed of tick k)``, replans from
``navigator.replan_start(pose)`` with the sensed cells blocked and ``seed + replans``; a
a tick 0 after later ticks restarts the goal in a new world, a tick already answered is
ignored: the service sends its answer again); ``done``
(``reached``, ``stuck`` or ``canceled`` reported: a zero command and the final status
again).  Goals and cancels: :mod:`services.local_planner.goals`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, NamedTuple

from common.grid import Cell, OccupancyGrid
from common.messages import (
    LocalPlan,
    MapMsg,
    NavigationStatus,
    Odometry,
    PlanRequest,
    ReasonCode,
    SensedObstaclesMsg,
    VelocityCommand,
    msg_to_grid,
    msg_to_sensed,
)
from common.obstacles import SensedObstacles
from common.robot import CONTROL_PERIOD_S, Pose, RobotLimits
from services.local_planner.behaviours.cooperation import PeerPlans
from services.local_planner.config import DWAConfig, PlannerConfig, as_planner_config
from services.local_planner.goals import WAITING_FOR_A_GOAL, Goal, GoalHandling, Phase
from services.local_planner.navigator import NavCommand, Navigator
from services.local_planner.plan_requests import (
    FIRST_PLAN_FAILED,
    NO_PATH_REASON,
    PERMANENT_ATTEMPTS,
    PERMANENT_PLAN_ERRORS,
    REPLAN_FAILED,
    PlanReply,
    PlanRequests,
    parse_request_id,
)
from services.local_planner.reporting import TickOutputs, TickReporting

Variant = Literal["traditional", "improved"]
FINAL_STATES = frozenset({"reached", "stuck", "canceled"})
"""Statuses that end a goal."""

SENSED_TICKS_KEPT = 64
"""Sensor readings kept for odometry not yet arrived (older ones are dropped)."""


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
    planner_config: PlannerConfig | None = None
    """The local planner's configuration (None: the preset of ``variant``)."""
    fleet: tuple[str, ...] = ()
    """The fleet's robot names, highest priority first (a fleet scenario's file order);
    the announcements of these (but ``robot``) are predicted (``navigator.cooperation``)."""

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
        fleet: tuple[str, ...] = (),
    ) -> LocalPlannerSettings:
        """The settings ``navigate(scenario, variant, seed)`` uses; with ``standing_goal``
        False, without the scenario's goal (goals come from :meth:`LocalPlannerCore.on_goal`).
        ``fleet``: the robot names of the fleet ``scenario`` was taken from (``for_robot``)."""
        from services.local_planner.config.files import scenario_planner_config
        from sim.scenario import Scenario

        assert isinstance(scenario, Scenario)
        planner_config = None
        if scenario.planner:  # validated when the scenario was loaded
            planner_config = scenario_planner_config(scenario.planner, variant)
        return cls(
            goal=tuple(scenario.goal_spec().cell) if standing_goal else None,  # type: ignore[arg-type]
            limits=scenario.robot,
            variant=variant,
            algorithm=algorithm,
            seed=scenario.seed if seed is None else seed,
            control_period_s=scenario.control_period_s,
            robot=robot,
            detection_radius_m=scenario.detection_radius_m,
            planner_config=planner_config,
            fleet=fleet or (tuple(s.name for s in scenario.fleet()) if scenario.is_fleet else ()),
        )

    def dwa_config(self) -> DWAConfig | PlannerConfig:
        if self.planner_config is not None:
            return self.planner_config
        return DWAConfig.improved() if self.variant == "improved" else DWAConfig.traditional()


class OdometryDecision(NamedTuple):
    """What one odometry message leads to."""

    command: VelocityCommand | None
    """The tick's command (None: this odometry is not answered)."""
    plan_request: PlanRequest | None
    """Ask the global planner this first, then pass the answer to ``on_plan``."""


class LocalPlannerCore(GoalHandling, PlanRequests, TickReporting):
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
        self._replan_around_resting = True
        """Whether a replan blocks the cells under obstacles at rest (off for the next one
        after such a replan found no path: they may move on)."""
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
        self._planner_config = as_planner_config(self._config)
        self.peers = PeerPlans(
            self._planner_config.navigator.cooperation, settings.robot,
            settings.fleet, settings.limits.decel_mps2, settings.control_period_s,
        )  # fmt: skip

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

    def on_peer_plan(self, robot: str, msg: LocalPlan) -> None:
        """Another robot of the fleet announced its local trajectory."""
        self.peers.on_plan(robot, msg)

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
        self._replan_around_resting = True
        self._last_tick = None
        self._final = None
        self._permanent_failures = 0
        if not keep_sensed:
            self._sensed.clear()
        self.peers.forget()
        self._clear_tick()

    # --- goals -------------------------------------------------------------------------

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

    @property
    def announced_reach_m(self) -> float:
        """How far an announced route reaches from its first pose (the fleet is alike)."""
        return self.settings.limits.max_speed_mps * self._planner_config.window.prediction_window_s

    @property
    def peer_reach_m(self) -> float:
        """How near a peer's announced route must come to be predicted: what two robots
        close in one prediction window, plus this robot's radius and 1 m."""
        return 2.0 * self.announced_reach_m + self.settings.limits.radius_m + 1.0

    def on_odometry(self, msg: Odometry) -> OdometryDecision:
        """Handle the odometry of tick ``msg.tick``; see the module docstring."""
        self._clear_tick()
        if not self.accepts_odometry(msg):
            self.odometry_rejected += 1
            return OdometryDecision(None, None)
        self.latest_odometry = msg
        if msg.tick == 0 and self._tick_zero_is_a_new_world():
            self.reset(keep_sensed=True)  # the goal again, in the new world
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
        peers = None
        if self.peers.enabled:
            now_s = msg.stamp.sec + msg.stamp.nsec * 1e-9
            near = (msg.x, msg.y, self.peer_reach_m)
            peers = self.peers.predict(now_s, msg.tick, sensed.moving, near)
        began = self._clock()
        nav = self.navigator.step(pose, time_s, sensed, peers)
        self._compute_ms = 1000.0 * (self._clock() - began)
        self._nav = nav
        self._command = self._velocity(msg, nav.v_mps, nav.w_rps)
        if nav.status in ("reached", "stuck"):
            return OdometryDecision(self._command, None)
        if nav.replan_reason is not None:
            self._replan_wanted = True
        request = None
        if self._replan_wanted:
            start = self.navigator.replan_start(pose)
            request = self._request(
                "replan",
                start,
                self.settings.seed + self.navigator.replans,
                self.navigator.replan_blocked_cells(start, self._replan_around_resting),
            )
        return OdometryDecision(self._command, request)

    def _tick_zero_is_a_new_world(self) -> bool:
        """A tick 0 after later ticks (or after the mission ended) starts a new world; one
        while planning or right after answering tick 0 is the same world's tick 0 again (a
        paused simulator repeats it; the simulator's probe precedes its first tick)."""
        if self.phase == "done":
            return True
        return self.phase == "running" and self._last_tick is not None and self._last_tick > 0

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
                goal_xy_m=goal.exact_xy_on(self.grid), goal_tolerance_m=goal.tolerance_m,
                goal_theta_rad=goal.theta_rad,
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


__all__ = [
    "FINAL_STATES",
    "FIRST_PLAN_FAILED",
    "NO_PATH_REASON",
    "PERMANENT_ATTEMPTS",
    "PERMANENT_PLAN_ERRORS",
    "REPLAN_FAILED",
    "Goal",
    "LocalPlannerCore",
    "LocalPlannerSettings",
    "OdometryDecision",
    "PlanReply",
    "TickOutputs",
    "parse_request_id",
]
