"""The local planner's decision loop around the DWA: which path to follow, when to replan.

:class:`Navigator` is the pure core of the local planner process and of
``antnav navigate``: each control period it takes the robot's pose and the
sensor reading and returns a velocity command, a status, and whether a new
global plan is needed.  No I/O.  Its values and switches are the
``navigator`` section of :class:`~services.local_planner.config.PlannerConfig`.

What the two variants follow (open point, METHOD.md section 4):
* improved DWA (section 4.2): the pruned global path (section 4.2.1); the
  heading and δ_t target is the current sub-goal of the pruned path; δ_g uses
  the unpruned global path's next node; the initial heading is Eq 4.4.
* traditional DWA (section 4.1): the unpruned global cell path, node by node
  (or with the look-ahead behaviour), with the scenario's fixed initial heading.

When to ask for a new global plan (:mod:`.behaviours.progress`):
* the remaining global path crosses a newly sensed blocked cell;
* no progress (``progress.distance_m`` in ``progress.window_s``); with the
  recovery behaviour the robot then first turns away from the nearest obstacle
  and backs off (:mod:`.behaviours.recovery`), or beside a robot at rest drives
  round it first (:mod:`.behaviours.detour`); ``max_stalls`` times at one place: stuck;
* nothing admissible for ``progress.blocked_patience_s`` (the robot is braking).

Each period the behaviours shape what the DWA is asked: the speed caps
(:mod:`.behaviours.speed_caps`, fixed per robot and map), rotate in place
(:mod:`.behaviours.rotate_in_place`), the look-ahead target
(:mod:`.behaviours.lookahead`); footprint fitting (:mod:`.behaviours.footprint`)
shapes the pruned path once per plan, and the sub-goal room check
(:mod:`.behaviours.subgoal_room`) decides when a sub-goal is left.

The goal (:mod:`.behaviours.goal_pose`): by default the centre of the goal cell,
reached within ``navigator.goal_tolerance_m`` at any heading; ``goal_xy_m``,
``goal_tolerance_m`` and ``goal_theta_rad`` give a goal pose instead (the path's
last node becomes the goal point; with a heading, the robot slows to stop at
the point, then turns in place to within ``navigator.goal_heading_tolerance_deg``
of the heading before it reports ``reached``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from common.geometry import segment_is_clear
from common.grid import Cell, OccupancyGrid
from common.obstacles import MovingObstacleEstimate, SensedObstacles
from common.paths import prune_path
from common.robot import Pose, RobotLimits
from services.local_planner.behaviours import resting_obstacles
from services.local_planner.behaviours.cooperation import PeerPrediction
from services.local_planner.behaviours.detour import Detour, stuck_reason
from services.local_planner.behaviours.footprint import (
    fit_footprint,
    fit_room_path,
    needs_room_path,
)
from services.local_planner.behaviours.goal_pose import GoalTurn, approach_speed_mps
from services.local_planner.behaviours.lookahead import visible_target
from services.local_planner.behaviours.progress import ProgressMonitor
from services.local_planner.behaviours.recovery import Recovery
from services.local_planner.behaviours.rotate_in_place import RotateInPlace
from services.local_planner.behaviours.speed_caps import (
    SpeedCaps,
    margin_speed_limit_mps,
    passage_margin_m,
    sensing_speed_limit_mps,
)
from services.local_planner.behaviours.subgoal_room import SubgoalRoom
from services.local_planner.behaviours.yielding import Yielding, all_at_rest, traffic_near
from services.local_planner.config import DWAConfig, PlannerConfig, as_planner_config
from services.local_planner.dwa import DWAPlanner, DWAResult
from services.local_planner.free_space import escape_heading_rad, segment_has_room
from services.local_planner.tracking import NearestNodeTracker, SubgoalTracker, initial_heading

NavStatus = Literal["following", "braking", "replanning", "recovering", "reached", "stuck"]


@dataclass(frozen=True)
class NavCommand:
    """One control period's decision."""

    v_mps: float
    w_rps: float
    status: NavStatus
    replan_reason: str | None = None
    dwa: DWAResult | None = None
    compute_s: float = 0.0


@dataclass
class Navigator:
    """Follows a global plan with a DWA; see the module docstring for the policy.

    ``given_config`` is a :class:`PlannerConfig` (a :class:`DWAConfig` is turned into
    one, every addition on; None is :meth:`PlannerConfig.improved`).  ``config`` is the
    configuration in force: the passage-margin behaviour may have narrowed
    ``collision.safety_margin_m`` for this map (and with ``passage_margin.from_route``
    a plan may restore it, see :meth:`set_global_path`).
    """

    static_grid: OccupancyGrid
    goal: Cell
    limits: RobotLimits
    given_config: PlannerConfig | DWAConfig | None = None
    """What the caller gave (``config`` is the configuration in force)."""
    detection_radius_m: float | None = None
    """The sensor's range; when given, speed is capped by :func:`sensing_speed_limit_mps`."""
    goal_xy_m: tuple[float, float] | None = field(default=None, kw_only=True)
    """The goal point in the map frame (None: the centre of the ``goal`` cell)."""
    goal_tolerance_m: float | None = field(default=None, kw_only=True)
    """Reached within this of the goal point (None: ``navigator.goal_tolerance_m``)."""
    goal_theta_rad: float | None = field(default=None, kw_only=True)
    """The heading to turn to at the goal point before ``reached`` (None: any heading)."""
    config: PlannerConfig = field(init=False)
    planner: DWAPlanner = field(init=False)
    known_grid: OccupancyGrid = field(init=False)
    sensed_cells: set[Cell] = field(default_factory=set)
    _resting: list[MovingObstacleEstimate] = field(default_factory=list, init=False)
    """Moving obstacles at rest in the latest reading (behaviour ``resting_obstacles``)."""
    global_path: list[Cell] = field(default_factory=list)
    followed_nodes: list[Cell] = field(default_factory=list)
    replans: int = 0
    _tracker: SubgoalTracker | None = None
    _path_tracker: SubgoalTracker | None = None
    _awaiting_plan: bool = False
    _goal_turn: GoalTurn | None = field(default=None, init=False)
    _turning_at_goal: bool = field(default=False, init=False)

    def __post_init__(self) -> None:
        config = as_planner_config(self.given_config)
        self._given_config = config
        self.speed_caps = self._speed_caps(passages=True)
        self.config = self.speed_caps.applied_to(config)
        nav = self.config.navigator
        self.planner = DWAPlanner(self.config, self.limits)
        self.known_grid = self.static_grid
        self.progress = ProgressMonitor(nav.progress)
        self.recovery = Recovery(nav.recovery, self.limits, self.config.window.control_period_s)
        self.yielding = Yielding(nav.cooperation)
        self.detour = Detour(nav.cooperation, nav.progress.window_s)
        self._peers: PeerPrediction | None = None
        self.rotate_in_place = RotateInPlace(nav.rotate_in_place)
        if self.goal_theta_rad is not None:
            self._goal_turn = GoalTurn(
                self.goal_theta_rad, nav.goal_heading_tolerance_deg, self.limits,
                self.config.window.control_period_s,
            )  # fmt: skip

    def _speed_caps(self, passages: bool) -> SpeedCaps:
        return SpeedCaps.resolve(
            self._given_config, self.static_grid.cell_size_m, self.limits,
            self.detection_radius_m, passages,
        )  # fmt: skip

    @property
    def improved(self) -> bool:
        return self.config.variant == "improved"

    @property
    def margin_m(self) -> float:
        """Robot radius + the safety margin in force: the room a segment must leave."""
        return self.limits.radius_m + self.config.collision.safety_margin_m

    def goal_xy(self) -> tuple[float, float]:
        """The goal point: ``goal_xy_m``, or the centre of the goal cell."""
        if self.goal_xy_m is not None:
            return (float(self.goal_xy_m[0]), float(self.goal_xy_m[1]))
        return self.static_grid.cell_center_xy(self.goal)

    @property
    def tolerance_m(self) -> float:
        """The goal tolerance in force."""
        if self.goal_tolerance_m is not None:
            return self.goal_tolerance_m
        return self.config.navigator.goal_tolerance_m

    def _nodes_xy(self, cells: list[Cell]) -> np.ndarray:
        """Cell centres, (n, 2); the last one is the goal point (when it is the goal cell)."""
        nodes_xy = np.array([self.static_grid.cell_center_xy(c) for c in cells], dtype=float)
        if self.goal_xy_m is not None and cells and tuple(cells[-1]) == tuple(self.goal):
            nodes_xy[-1] = self.goal_xy()
        return nodes_xy

    def set_global_path(self, path: list[Cell], time_s: float, pose: Pose | None = None) -> None:
        """Adopt a new global cell path (start..goal) from the global planner."""
        nav = self.config.navigator
        self.global_path = list(path)
        # the sub-goals keep to the detour a replan made around obstacles at rest
        resting = self.resting_cells() - {tuple(path[0]), tuple(self.goal)} if path else set()
        prune_grid = self.known_grid.with_blocked(sorted(resting)) if resting else self.known_grid
        nodes = prune_path(prune_grid.blocked, path) if self.improved else list(path)
        grid = self.static_grid
        acceptance_m = nav.tracking.acceptance_radius_cells * grid.cell_size_m
        if self.improved and self.limits.radius_m > 0.0 and nav.footprint_fitting.enabled:
            nodes = self._fit_footprint(nodes, list(path), acceptance_m)
        self.followed_nodes = nodes
        nodes_xy = self._nodes_xy(nodes)
        global_xy = self._nodes_xy(list(path))
        search = nav.tracking.nearest_search_nodes
        lookahead_m = nav.lookahead.distance_m if nav.lookahead.enabled else 0.0
        may_leave = (
            SubgoalRoom(nodes_xy, lambda: self.planner.clearance_field(self.known_grid),
                        self.limits.radius_m)
            if self.improved and self.limits.radius_m > 0.0 and nav.subgoal_room.enabled
            else None
        )  # fmt: skip
        self._tracker = (
            SubgoalTracker(nodes_xy, acceptance_m, may_leave)
            if self.improved
            else NearestNodeTracker(nodes_xy, acceptance_m, lookahead_m, search)
        )
        self._path_tracker = NearestNodeTracker(global_xy, acceptance_m, 0.0, search)
        self._awaiting_plan = False
        self.progress.unblocked()
        if pose is not None:
            self.progress.restart(pose, time_s)

    def _fit_footprint(self, nodes: list[Cell], path: list[Cell], tracking_m: float) -> list[Cell]:
        """Footprint fitting (:mod:`.behaviours.footprint`), with the room path where the
        global path runs through cells out of the footprint's reach, and the margin of
        the plan (``passage_margin.from_route``: the full one if its room path holds it)."""
        nav, grid, radius_m = self.config.navigator, self.static_grid, self.limits.radius_m
        field = self.planner.clearance_field(self.known_grid)
        if not nav.footprint_fitting.room_path:
            return fit_footprint(nodes, path, grid, field, radius_m)
        full = self._given_config.collision.safety_margin_m
        narrowed = self._speed_caps(passages=True)
        if nav.passage_margin.from_route and narrowed.safety_margin_m < full:
            full_room_m = radius_m + full
            if needs_room_path(path, grid, field, full_room_m):
                fitted, roomless = fit_room_path(path, grid, field, full_room_m, tracking_m)
                if roomless == 0:
                    self._use_caps(self._speed_caps(passages=False))
                    return fitted
        self._use_caps(narrowed)
        room_m = self.margin_m
        if needs_room_path(path, grid, field, room_m):
            return fit_room_path(path, grid, field, room_m, tracking_m)[0]
        return fit_footprint(nodes, path, grid, field, radius_m)

    def _use_caps(self, caps: SpeedCaps) -> None:
        """Put ``caps`` (their margin and speed cap) in force."""
        self.speed_caps = caps
        self.config = caps.applied_to(self._given_config)
        self.planner.set_safety_margin(self.config.collision.safety_margin_m)

    def initial_heading_rad(self, start_xy: tuple[float, float]) -> float:
        """Eq 4.4: the heading toward the first sub-goal of the pruned path."""
        if len(self.followed_nodes) < 2:
            return 0.0
        first = self._nodes_xy(self.followed_nodes)[1]
        return initial_heading(start_xy, (float(first[0]), float(first[1])))

    def observe(self, sensed: SensedObstacles) -> bool:
        """Merge a sensor reading (its new cells blocked, its cleared ones freed); True when
        new cells block the remaining global path."""
        new_cells = [tuple(c) for c in sensed.cells if tuple(c) not in self.sensed_cells]
        freed = [tuple(c) for c in sensed.cleared if tuple(c) in self.sensed_cells]
        if not new_cells and not freed:
            return False
        self.sensed_cells.difference_update(freed)
        self.sensed_cells.update(new_cells)  # type: ignore[arg-type]
        self.known_grid = self.static_grid.with_blocked(sorted(self.sensed_cells))
        return bool(new_cells) and self._remaining_path_blocked()

    def _remaining_path_blocked(self) -> bool:
        if self._tracker is None:
            return False
        blocked = self.known_grid.blocked
        # from the node the robot is at (traditional), or the node before the
        # current sub-goal (improved: the segment the robot is driving along)
        if isinstance(self._tracker, NearestNodeTracker):
            index = self._tracker.nearest_index
        else:
            index = max(0, self._tracker.index - 1)
        remaining = self.followed_nodes[index:]
        if any(blocked[r, c] for r, c in remaining):
            return True
        if self.improved:
            return any(
                not segment_is_clear(blocked, a[0], a[1], b[0], b[1])
                for a, b in itertools.pairwise(remaining)
            )
        return False

    def step(
        self,
        pose: Pose,
        time_s: float,
        sensed: SensedObstacles,
        peers: PeerPrediction | None = None,
    ) -> NavCommand:
        """Decide this period's command; ``peers``: the fleet's announced trajectories
        (behaviour ``cooperation``), whose robots it takes out of ``sensed.moving``."""
        goal_x, goal_y = self.goal_xy()
        to_goal_m = math.hypot(pose.x - goal_x, pose.y - goal_y)
        if to_goal_m <= self.tolerance_m or self._turning_at_goal:
            if self._goal_turn is None:
                return NavCommand(0.0, 0.0, "reached")
            at_goal = self._at_goal(pose, to_goal_m)
            if at_goal is not None:
                return at_goal
        path_blocked = self.observe(sensed)
        resting = self.config.navigator.resting_obstacles
        if resting.enabled:  # their cells only when a replan asks (resting_cells)
            self._resting = [
                o for o in sensed.moving if math.hypot(o.vx, o.vy) <= resting.max_speed_mps
            ]
        if self._tracker is None or self._awaiting_plan:
            return self._brake(pose, "replanning", None)
        if path_blocked:
            return self._request_replan(pose, "path blocked by a newly sensed cell")
        self._peers = peers
        self.yielding.remember(pose)
        near_m, slow_mps = self.config.navigator.cooperation.near_m, resting.max_speed_mps
        if traffic_near(pose, sensed.moving, peers, slow_mps, near_m):
            self.progress.traffic(time_s)  # a stall now passes (behaviours.progress)
        if self.progress.no_progress(pose, time_s):
            return self._stalled(pose, time_s)
        moving = sensed.moving if peers is None else peers.moving
        predicted = None if peers is None or not peers.rows.shape[0] else peers.rows
        if self.recovery.active:
            # Anything moving that is not an announced robot: the DWA decides.  Announced
            # robots (they predict this one) let the turn in place go on, not the back-off.
            if not all_at_rest(pose, moving, None, slow_mps, near_m) or (
                self.recovery.backing_off
                and not all_at_rest(pose, moving, predicted, slow_mps, near_m)
            ):
                self.recovery.end()
            else:
                field = self.planner.clearance_field(self.known_grid)
                turn = self.recovery.command(pose, field, self.margin_m, sensed.moving)
                if turn is not None:
                    return NavCommand(*turn, "recovering")
        self._tracker.update(pose.x, pose.y)
        assert self._path_tracker is not None
        self._path_tracker.update(pose.x, pose.y)
        field = self.planner.clearance_field(self.known_grid)
        target_xy = visible_target(self._tracker, field, pose, self.margin_m)
        nodes_ahead: np.ndarray | None = self._path_tracker.nodes_ahead()
        yield_xy = self.yielding.target(pose, time_s, self.tolerance_m)
        yield_xy = yield_xy or self.detour.target(pose, time_s, self.tolerance_m)
        if self.detour.over():  # its plan was made before it: one from here, past the obstacle
            return self._request_replan(pose, "round a robot at rest: a plan from beyond it")
        if yield_xy is not None:  # giving way or round a robot at rest: not along the path
            target_xy, nodes_ahead = yield_xy, None
        cap_mps = self.speed_caps.cap_mps
        if self._goal_turn is not None:  # a goal heading: slow down to stop at the goal point
            approach_mps = approach_speed_mps(to_goal_m, self.limits)
            cap_mps = approach_mps if cap_mps is None else min(cap_mps, approach_mps)
        result = self.planner.compute_velocity_command(
            pose,
            self.known_grid,
            moving,
            target_xy,
            nodes_ahead,
            max_speed_mps=self.rotate_in_place.max_speed_mps(pose, target_xy, cap_mps),
            predicted=predicted,
        )
        if not result.admissible:
            if self.progress.blocked_too_long(time_s):
                return self._request_replan(pose, "no admissible trajectory")
            return NavCommand(result.v_mps, result.w_rps, "braking", dwa=result)
        self.progress.unblocked()
        return NavCommand(result.v_mps, result.w_rps, "following", dwa=result)

    def _at_goal(self, pose: Pose, to_goal_m: float) -> NavCommand | None:
        """Within the tolerance with a goal heading: turn in place to it, then ``reached``.

        The turn goes on while the robot brakes, even if that carries it out of
        the tolerance; at rest out of it, None: the DWA drives back first.
        """
        assert self._goal_turn is not None
        if to_goal_m > self.tolerance_m and abs(pose.v) <= 1e-9:
            self._turning_at_goal = False
            return None
        self._turning_at_goal = True
        turn = self._goal_turn.command(pose)
        if turn is None:
            return NavCommand(0.0, 0.0, "reached")
        return NavCommand(*turn, "following")

    def _stalled(self, pose: Pose, time_s: float) -> NavCommand:
        """No progress: give way to a robot of higher priority (yielding), or drive round one
        at rest, or replan and (recovery) turn away from the obstacle, or give up as stuck."""
        self.detour.end()
        if self.progress.stalled_out(pose):
            why = stuck_reason(pose, self.progress.stalls - 1, self._resting)
            return NavCommand(0.0, 0.0, "stuck", replan_reason=why)
        if self.yielding.start(pose, time_s, self._peers):
            return self._request_replan(pose, "no progress: giving way")
        field = self.planner.clearance_field(self.known_grid)
        toward = self._tracker.current_xy_m if self._tracker is not None else self.goal_xy()
        if self.detour.start(pose, time_s, toward, self._resting, field, self.margin_m):
            self.progress.restart(pose, time_s)  # the plan is asked for at its end
            return self._brake(pose, "recovering", None)
        self.recovery.start(self.escape_heading_rad(pose.x, pose.y))
        return self._request_replan(pose, "no progress")

    def escape_heading_rad(self, x_m: float, y_m: float) -> float | None:
        """Away from the nearest known obstacle or obstacle at rest (see
        :func:`.free_space.escape_heading_rad`)."""
        return escape_heading_rad(
            self.planner.clearance_field(self.known_grid), x_m, y_m, resting=self._resting
        )

    def _request_replan(self, pose: Pose, reason: str) -> NavCommand:
        if self.replans >= self.config.navigator.progress.max_replans:
            return NavCommand(0.0, 0.0, "stuck", replan_reason=f"{reason}; replan limit reached")
        self.replans += 1
        self._awaiting_plan = True
        return self._brake(pose, "replanning", reason)

    def _brake(self, pose: Pose, status: NavStatus, reason: str | None) -> NavCommand:
        dt = self.config.window.rollout_step_s
        v = max(0.0, pose.v - self.limits.decel_mps2 * dt)
        step_w = self.limits.yaw_accel_rps2 * dt
        w = math.copysign(max(0.0, abs(pose.w) - step_w), pose.w)
        return NavCommand(v, w, status, replan_reason=reason)

    def replan_blocked_cells(self, start: Cell, resting: bool = True) -> list[Cell]:
        """What a replan from ``start`` blocks beyond the map: the sensed cells and (with
        ``resting``) the cells under obstacles at rest, never ``start`` or the goal's cell."""
        under = self.resting_cells() if resting else set()
        return resting_obstacles.replan_blocked(self.sensed_cells, under, (start, self.goal))

    def resting_cells(self) -> set[Cell]:
        """Cells under moving obstacles at rest in the latest reading (behaviour
        ``resting_obstacles``): blocked in a replan only."""
        return resting_obstacles.cells_under(self.static_grid, self._resting)

    def replan_start(self, pose: Pose) -> Cell:
        """The cell to plan from: the robot's cell, or the nearest free known cell."""
        return resting_obstacles.start_cell(self.known_grid, pose.x, pose.y)


__all__ = [
    "NavCommand",
    "NavStatus",
    "Navigator",
    "NearestNodeTracker",
    "margin_speed_limit_mps",
    "passage_margin_m",
    "segment_has_room",
    "sensing_speed_limit_mps",
]
