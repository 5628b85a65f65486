"""The local planner's decision loop around the DWA: which path to follow, when to replan.

:class:`Navigator` is the pure core of the local planner process and of
``antnav navigate``: each control period it takes the robot's pose and the
sensor reading and returns a velocity command, a status, and whether a new
global plan is needed.  No I/O.

What the two variants follow (open point, METHOD.md section 4):
* improved DWA (section 4.2): the pruned global path (section 4.2.1); the
  heading and δ_t target is the current sub-goal of the pruned path; δ_g uses
  the unpruned global path's next node; the initial heading is Eq 4.4.
* traditional DWA (section 4.1): the unpruned global cell path, node by node,
  with the scenario's fixed initial heading.

When to ask for a new global plan (Nav2's progress checker, adapted):
* the remaining global path crosses a newly sensed blocked cell;
* less than ``PROGRESS_DISTANCE_M`` of progress in ``PROGRESS_WINDOW_S``;
* nothing admissible for ``BLOCKED_PATIENCE_S`` (the robot is braking).

Recovery (Nav2's recovery behaviours, adapted): a robot that made no progress
is usually wedged against an obstacle corner, pointing where every forward arc
grazes it, and a new plan from the same pose is the same plan.  So after a
no-progress replan the robot first turns in place to face away from the
nearest obstacle (the clearance field's gradient) and drives 0.5 m that way,
then follows the new plan.
Still no progress ``MAX_STALLS`` times at the same place: the navigator gives
up as stuck and says where.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Literal

import msgspec
import numpy as np

from common.geometry import segment_is_clear
from common.grid import Cell, OccupancyGrid
from common.obstacles import SensedObstacles
from common.paths import prune_path
from common.robot import Pose, RobotLimits
from services.local_planner.config import DWAConfig
from services.local_planner.distance_field import ClearanceField
from services.local_planner.dwa import DWAPlanner, DWAResult, SubgoalTracker, initial_heading
from services.local_planner.rollout import field_clearance_m

GOAL_TOLERANCE_M = 0.3
"""The goal counts as reached within 0.3 m of its cell centre (under a third of
a 1 m cell: the robot is unmistakably in the goal cell)."""

PROGRESS_DISTANCE_M = 0.5
PROGRESS_WINDOW_S = 10.0
"""Nav2's SimpleProgressChecker defaults: 0.5 m in 10 s, else replan."""

BLOCKED_PATIENCE_S = 2.0
"""Braking with nothing admissible for 2 s (20 periods) triggers a replan."""

MAX_REPLANS = 20
"""Past this many replans the navigator gives up as stuck."""

MAX_STALLS = 4
"""No progress this many times within ``PROGRESS_DISTANCE_M`` of the first
stall: stuck (each stall already cost a replan and a recovery turn)."""

RECOVERY_ALIGNED_RAD = math.radians(10.0)
"""The recovery turn ends within 10° of the escape heading."""

ASSUMED_OBSTACLE_SPEED_MPS = 0.5
"""The fastest a moving obstacle is assumed to close in (the paper's is 0.4 m/s)."""


def sensing_speed_limit_mps(
    detection_radius_m: float, limits: RobotLimits, margin_m: float,
    obstacle_speed_mps: float = ASSUMED_OBSTACLE_SPEED_MPS,
) -> float:  # fmt: skip
    """The fastest speed from which the robot stops within what its sensor sees.

    Braking from v takes v/a and v²/(2a) metres while an obstacle first seen
    at the edge of the detection disc closes in at ``obstacle_speed_mps``:
    v²/(2a) + v_o·v/a + margin ≤ R, solved for v (capped at the robot's
    maximum).  Decision (beyond the paper): at the paper's 1.5 m/s and
    0.5 m/s² the stop takes 2.25 m of the 2.5 m detection radius, so an
    obstacle that appears ahead and turns toward the robot cannot be avoided.
    """
    a = limits.decel_mps2
    reach_m = max(detection_radius_m - margin_m - limits.radius_m, 0.0)
    # v² + 2·v_o·v − 2·a·reach = 0
    v = -obstacle_speed_mps + math.sqrt(obstacle_speed_mps**2 + 2.0 * a * reach_m)
    return min(limits.max_speed_mps, max(v, 0.0))


def passage_margin_m(cell_size_m: float, radius_m: float, margin_m: float) -> float:
    """The safety margin a one-cell passage leaves room for: at most half its slack.

    A pose collides within radius + margin of an obstacle (``SAFETY_MARGIN_M``), and
    the centre line of a one-cell passage is cell/2 from both walls, so with small
    cells or a large footprint the margin alone closes every such passage (0.5 m
    cells, a 0.15 m robot: 0.25 m = 0.25 m).  Decision: the margin shrinks to half
    the slack, (cell/2 − radius)/2, never below 1 cm, and the speed follows it
    (:func:`margin_speed_limit_mps`).  For the paper's 1 m cells and point robot
    the margin stays 0.1 m.
    """
    slack_m = 0.5 * cell_size_m - radius_m
    return min(margin_m, max(0.5 * slack_m, 0.01))


def margin_speed_limit_mps(
    margin_m: float, step_s: float, obstacle_speed_mps: float = ASSUMED_OBSTACLE_SPEED_MPS
) -> float:
    """The speed at which poses checked every ``step_s`` still cover the swept path.

    Between two checked poses the robot and an obstacle close in by at most
    (v + v_o)·Δt, so a point between them is within (v + v_o)·Δt/2 of a checked
    pose: the margin covers it for v ≤ 2·margin/Δt − v_o (see ``SAFETY_MARGIN_M``).
    """
    return max(2.0 * margin_m / step_s - obstacle_speed_mps, 0.1)


RECOVERY_DISTANCE_M = 0.5
RECOVERY_SPEED_MPS = 0.3
"""After the turn the robot backs off 0.5 m straight along the escape heading
at up to 0.3 m/s (while the segment ahead keeps its clearance), so the DWA
starts again from a pose whose forward arcs are not all grazing the corner."""

TRADITIONAL_LOOKAHEAD_M = 2.0
"""The traditional DWA aims 2 m along the unpruned path (see NearestNodeTracker)."""

ROTATE_IN_PLACE_RAD = math.radians(60.0)
"""Both variants: when the target is more than 60° off the robot's heading the
DWA samples only the slowest speed of its window, so the robot brakes while
turning toward the target and then turns in place (v = 0, w ≠ 0 is a unicycle
motion).  At speed its turning radius v/w_max (4.3 m at 1.5 m/s) is larger
than the cells it must turn in, so turning at speed toward a target far off
its heading ends against an obstacle or in circles; below 60° it turns on the
move as the DWA decides."""

DELTA_T_TO_GOAL = False
"""Open point: the target t of δ_t (Eq 4.5).  We read it as the paper's t
elsewhere (Eq 3.6: the target grid, i.e. the goal): δ_t rewards trajectories
that end nearer the goal, while the heading term aims at the current sub-goal
and δ_g keeps the robot on the path.  Measuring δ_t to the sub-goal instead
(the other reading) makes it prefer short, slow trajectories that stop at
each sub-goal: 0.6 m/s average on the 20×20 map."""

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


class NearestNodeTracker(SubgoalTracker):
    """Tracking of a dense cell path: the target is the first node ``lookahead_m`` past
    the nearest node ahead.

    For the traditional DWA on the unpruned cell path (nodes one cell apart):
    at speed its turning radius v/w_max (4.3 m at 1.5 m/s, 0.35 rad/s) is far
    larger than the node spacing, so aiming at the very next node makes it
    miss nodes and circle back to them.  Aiming a little ahead along the path
    (a "carrot", as every path-following DWA does) keeps it on the path; the
    pruning, Eq 4.4 and the δ terms stay the improved variant's own.
    """

    SEARCH_NODES = 8

    def __init__(self, nodes_xy_m: np.ndarray, acceptance_radius_m: float, lookahead_m: float):
        super().__init__(nodes_xy_m, acceptance_radius_m)
        self.lookahead_m = lookahead_m
        self._nearest = 0

    @property
    def nearest_index(self) -> int:
        """The path node the robot is nearest to (never moves backwards)."""
        return self._nearest

    def update(self, x_m: float, y_m: float) -> int:
        """Advance the nearest node (never backwards, at most SEARCH_NODES at a time),
        then put the target ``lookahead_m`` along the path from it."""
        window = self._nodes[self._nearest : self._nearest + self.SEARCH_NODES]
        self._nearest += int(np.argmin(np.hypot(window[:, 0] - x_m, window[:, 1] - y_m)))
        if self.lookahead_m <= 0.0:
            self._index = max(self._index, self._nearest)
            return super().update(x_m, y_m)
        target = self._nearest
        last = self._nodes.shape[0] - 1
        while target < last and math.dist(self._nodes[target], self._nodes[self._nearest]) < (
            self.lookahead_m
        ):
            target += 1
        self._index = target
        return self._index


def segment_has_room(
    field: ClearanceField, x0: float, y0: float, x1: float, y1: float, margin_m: float
) -> bool:
    """Whether every point of the segment, sampled every 0.05 m, has more than ``margin_m``."""
    steps = max(1, math.ceil(math.hypot(x1 - x0, y1 - y0) / 0.05))
    for k in range(steps + 1):
        f = k / steps
        if field_clearance_m(field, x0 + f * (x1 - x0), y0 + f * (y1 - y0)) <= margin_m:
            return False
    return True


@dataclass
class _Progress:
    anchor_xy: tuple[float, float]
    anchor_time_s: float


@dataclass
class Navigator:
    """Follows a global plan with a DWA; see the module docstring for the policy."""

    static_grid: OccupancyGrid
    goal: Cell
    limits: RobotLimits
    config: DWAConfig
    detection_radius_m: float | None = None
    """The sensor's range; when given, speed is capped by :func:`sensing_speed_limit_mps`."""
    planner: DWAPlanner = field(init=False)
    known_grid: OccupancyGrid = field(init=False)
    sensed_cells: set[Cell] = field(default_factory=set)
    global_path: list[Cell] = field(default_factory=list)
    followed_nodes: list[Cell] = field(default_factory=list)
    replans: int = 0
    _tracker: SubgoalTracker | None = None
    _path_tracker: SubgoalTracker | None = None
    _global_xy: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    _progress: _Progress | None = None
    _blocked_since_s: float | None = None
    _awaiting_plan: bool = False
    _recovery_heading_rad: float | None = None
    _speed_cap_mps: float | None = None
    """The sensing and narrow-passage speed limits, whichever is lower (None: none)."""
    _recovery_from_xy: tuple[float, float] | None = None
    _stall_xy: tuple[float, float] | None = None
    _stalls: int = 0

    def __post_init__(self) -> None:
        margin_m = passage_margin_m(
            self.static_grid.cell_size_m, self.limits.radius_m, self.config.safety_margin_m
        )
        caps = []
        if margin_m < self.config.safety_margin_m:
            self.config = msgspec.structs.replace(self.config, safety_margin_m=margin_m)
            caps.append(margin_speed_limit_mps(margin_m, self.config.rollout_step_s))
        if self.detection_radius_m is not None:
            caps.append(sensing_speed_limit_mps(self.detection_radius_m, self.limits, margin_m))
        self._speed_cap_mps = min(caps) if caps else None
        self.planner = DWAPlanner(self.config, self.limits)
        self.known_grid = self.static_grid

    @property
    def improved(self) -> bool:
        return self.config.variant == "improved"

    def goal_xy(self) -> tuple[float, float]:
        return self.static_grid.cell_center_xy(self.goal)

    def set_global_path(self, path: list[Cell], time_s: float, pose: Pose | None = None) -> None:
        """Adopt a new global cell path (start..goal) from the global planner."""
        self.global_path = list(path)
        nodes = prune_path(self.known_grid.blocked, path) if self.improved else list(path)
        if self.improved and self.limits.radius_m > 0.0:
            nodes = self._fit_footprint(nodes, list(path))
        self.followed_nodes = nodes
        nodes_xy = np.array([self.static_grid.cell_center_xy(c) for c in nodes], dtype=float)
        self._global_xy = np.array([self.static_grid.cell_center_xy(c) for c in path], dtype=float)
        acceptance_m = 0.5 * self.static_grid.cell_size_m
        self._tracker = (
            SubgoalTracker(nodes_xy, acceptance_m)
            if self.improved
            else NearestNodeTracker(nodes_xy, acceptance_m, TRADITIONAL_LOOKAHEAD_M)
        )
        self._path_tracker = NearestNodeTracker(self._global_xy, acceptance_m, 0.0)
        self._awaiting_plan = False
        self._blocked_since_s = None
        if pose is not None:
            self._progress = _Progress((pose.x, pose.y), time_s)

    def _fit_footprint(self, nodes: list[Cell], path: list[Cell]) -> list[Cell]:
        """Pruned nodes whose segments the robot's footprint fits along.

        Redundant-node deletion (section 4.2.1) tests segments for a point: an
        any-angle segment may graze a blocked corner, which a robot of radius r
        cannot follow.  Decision: a segment that passes closer than r to a blocked
        cell is replaced by the global path between its ends, pruned greedily with
        the same test (a node kept only where the straight line on would graze).
        """
        field = self.planner.clearance_field(self.known_grid)
        r = self.limits.radius_m

        def fits(a: Cell, b: Cell) -> bool:
            (xa, ya), (xb, yb) = (
                self.static_grid.cell_center_xy(a),
                self.static_grid.cell_center_xy(b),
            )
            return segment_has_room(field, xa, ya, xb, yb, r)

        def nearest(cell: Cell) -> int:
            return min(range(len(path)), key=lambda i: math.dist(path[i], cell))

        fitted = [nodes[0]]
        for a, b in itertools.pairwise(nodes):
            if fits(a, b):
                fitted.append(b)
                continue
            # this segment grazes an obstacle: follow the global path from a to b instead,
            # keeping its nodes only where the straight line on would graze
            i, end = nearest(a), nearest(b)
            if fitted[-1] != path[i]:
                fitted.append(path[i])
            while i < end:
                j = i + 1
                while j < end and fits(path[i], path[j + 1]):
                    j += 1
                fitted.append(path[j])
                i = j
            if fitted[-1] != b:
                fitted.append(b)
        return fitted

    def initial_heading_rad(self, start_xy: tuple[float, float]) -> float:
        """Eq 4.4: the heading toward the first sub-goal of the pruned path."""
        if len(self.followed_nodes) < 2:
            return 0.0
        return initial_heading(start_xy, self.static_grid.cell_center_xy(self.followed_nodes[1]))

    def observe(self, sensed: SensedObstacles) -> bool:
        """Merge a sensor reading; True when new cells block the remaining global path."""
        new_cells = [tuple(c) for c in sensed.cells if tuple(c) not in self.sensed_cells]
        if not new_cells:
            return False
        self.sensed_cells.update(new_cells)  # type: ignore[arg-type]
        self.known_grid = self.static_grid.with_blocked(sorted(self.sensed_cells))
        return self._remaining_path_blocked()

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

    def step(self, pose: Pose, time_s: float, sensed: SensedObstacles) -> NavCommand:
        """Decide this period's command."""
        goal_x, goal_y = self.goal_xy()
        if math.hypot(pose.x - goal_x, pose.y - goal_y) <= GOAL_TOLERANCE_M:
            return NavCommand(0.0, 0.0, "reached")
        path_blocked = self.observe(sensed)
        if self._tracker is None or self._awaiting_plan:
            return self._brake(pose, "replanning", None)
        if path_blocked:
            return self._request_replan(pose, "path blocked by a newly sensed cell")
        if self._no_progress(pose, time_s):
            return self._stalled(pose)
        if self._recovery_heading_rad is not None:
            if sensed.moving:  # a moving obstacle near: the DWA's passive safety decides
                self._end_recovery()
            else:
                turn = self._recovery_turn(pose)
                if turn is not None:
                    return turn
        self._tracker.update(pose.x, pose.y)
        assert self._path_tracker is not None
        self._path_tracker.update(pose.x, pose.y)
        target_xy = self._visible_target(pose)
        bearing = math.atan2(target_xy[1] - pose.y, target_xy[0] - pose.x)
        error = abs((bearing - pose.theta + math.pi) % (2.0 * math.pi) - math.pi)
        result = self.planner.compute_velocity_command(
            pose,
            self.known_grid,
            sensed.moving,
            target_xy,
            self._path_tracker.nodes_ahead(),
            max_speed_mps=0.0 if error > ROTATE_IN_PLACE_RAD else self._speed_cap_mps,
            goal_xy=self.goal_xy() if DELTA_T_TO_GOAL else None,
        )
        if not result.admissible:
            if self._blocked_since_s is None:
                self._blocked_since_s = time_s
            if time_s - self._blocked_since_s >= BLOCKED_PATIENCE_S:
                return self._request_replan(pose, "no admissible trajectory")
            return NavCommand(result.v_mps, result.w_rps, "braking", dwa=result)
        self._blocked_since_s = None
        return NavCommand(result.v_mps, result.w_rps, "following", dwa=result)

    def _visible_target(self, pose: Pose) -> tuple[float, float]:
        """The tracker's target, or for the traditional DWA's look-ahead the farthest
        node up to it that the robot sees with room (a pure-pursuit carrot must not
        cut a corner: aiming through an obstacle corner wedges the robot into it)."""
        assert self._tracker is not None
        if not isinstance(self._tracker, NearestNodeTracker) or self._tracker.lookahead_m <= 0:
            return self._tracker.current_xy_m
        field = self.planner.clearance_field(self.known_grid)
        margin_m = self.limits.radius_m + self.config.safety_margin_m
        first = self._tracker.nearest_index
        last = self._tracker.index
        for index in range(last, first, -1):
            x, y = self._tracker._nodes[index]
            if segment_has_room(field, pose.x, pose.y, float(x), float(y), margin_m):
                return (float(x), float(y))
        x, y = self._tracker._nodes[min(first + 1, len(self._tracker._nodes) - 1)]
        return (float(x), float(y))

    def _no_progress(self, pose: Pose, time_s: float) -> bool:
        if self._progress is None:
            self._progress = _Progress((pose.x, pose.y), time_s)
            return False
        moved = math.dist((pose.x, pose.y), self._progress.anchor_xy)
        if moved >= PROGRESS_DISTANCE_M:
            self._progress = _Progress((pose.x, pose.y), time_s)
            return False
        return time_s - self._progress.anchor_time_s >= PROGRESS_WINDOW_S

    def _stalled(self, pose: Pose) -> NavCommand:
        """No progress: replan and turn away from the obstacle, or give up as stuck."""
        xy = (pose.x, pose.y)
        if self._stall_xy is None or math.dist(xy, self._stall_xy) >= PROGRESS_DISTANCE_M:
            self._stall_xy, self._stalls = xy, 0
        self._stalls += 1
        if self._stalls >= MAX_STALLS:
            return NavCommand(
                0.0, 0.0, "stuck",
                replan_reason=(
                    f"no progress at ({pose.x:.2f}, {pose.y:.2f}) m after {self._stalls - 1} "
                    "replans and recovery turns"
                ),
            )  # fmt: skip
        self._end_recovery()
        self._recovery_heading_rad = self.escape_heading_rad(pose.x, pose.y)
        return self._request_replan(pose, "no progress")

    def escape_heading_rad(self, x_m: float, y_m: float) -> float | None:
        """The direction in which clearance grows fastest (away from the nearest
        obstacle), from central differences of the clearance field; None where
        the field is flat (nothing within its horizon)."""
        field = self.planner.clearance_field(self.known_grid)
        h = 0.05
        dx = field_clearance_m(field, x_m + h, y_m) - field_clearance_m(field, x_m - h, y_m)
        dy = field_clearance_m(field, x_m, y_m + h) - field_clearance_m(field, x_m, y_m - h)
        if math.hypot(dx, dy) < 1e-9:
            return None
        return math.atan2(dy, dx)

    def _recovery_turn(self, pose: Pose) -> NavCommand | None:
        """Turn in place toward the escape heading, then back off along it; None when done."""
        heading = self._recovery_heading_rad
        assert heading is not None
        limits, dt = self.limits, self.config.control_period_s
        error = (heading - pose.theta + math.pi) % (2.0 * math.pi) - math.pi
        step_w = limits.yaw_accel_rps2 * dt
        # the fastest turn that can still stop at the heading: |w| ≤ √(2·ẇ_b·|error|)
        w_goal = math.copysign(
            min(limits.max_yaw_rate_rps, math.sqrt(2.0 * limits.yaw_accel_rps2 * abs(error))),
            error,
        )
        w = min(max(w_goal, pose.w - step_w), pose.w + step_w)
        if self._recovery_from_xy is None:
            if abs(error) > RECOVERY_ALIGNED_RAD or abs(pose.w) > step_w:
                return NavCommand(max(0.0, pose.v - limits.decel_mps2 * dt), w, "recovering")
            self._recovery_from_xy = (pose.x, pose.y)
        left_m = RECOVERY_DISTANCE_M - math.dist((pose.x, pose.y), self._recovery_from_xy)
        field = self.planner.clearance_field(self.known_grid)
        here_m = field_clearance_m(field, pose.x, pose.y)
        margin_m = min(self.limits.radius_m + self.config.safety_margin_m, here_m - 1e-3)
        end_x = pose.x + max(left_m, 0.0) * math.cos(heading)
        end_y = pose.y + max(left_m, 0.0) * math.sin(heading)
        if left_m <= 0.0 or not segment_has_room(field, pose.x, pose.y, end_x, end_y, margin_m):
            self._end_recovery()
            return None
        # as fast as still stops within what is left of the back-off
        v_stop = math.sqrt(2.0 * limits.decel_mps2 * left_m)
        v = min(RECOVERY_SPEED_MPS, v_stop, pose.v + limits.accel_mps2 * dt)
        return NavCommand(max(0.0, v), w, "recovering")

    def _end_recovery(self) -> None:
        """Both phases over (or cut short): the next recovery starts with its turn."""
        self._recovery_heading_rad = self._recovery_from_xy = None

    def _request_replan(self, pose: Pose, reason: str) -> NavCommand:
        if self.replans >= MAX_REPLANS:
            return NavCommand(0.0, 0.0, "stuck", replan_reason=f"{reason}; replan limit reached")
        self.replans += 1
        self._awaiting_plan = True
        return self._brake(pose, "replanning", reason)

    def _brake(self, pose: Pose, status: NavStatus, reason: str | None) -> NavCommand:
        dt = self.config.rollout_step_s
        v = max(0.0, pose.v - self.limits.decel_mps2 * dt)
        step_w = self.limits.yaw_accel_rps2 * dt
        w = math.copysign(max(0.0, abs(pose.w) - step_w), pose.w)
        return NavCommand(v, w, status, replan_reason=reason)

    def replan_start(self, pose: Pose) -> Cell:
        """The cell to plan from: the robot's cell, or the nearest free known cell."""
        cell = self.known_grid.xy_to_cell(pose.x, pose.y)
        if self.known_grid.is_free(cell):
            return cell
        free = np.argwhere(~self.known_grid.blocked)
        centres = np.array([self.known_grid.cell_center_xy((r, c)) for r, c in free])
        nearest = int(np.argmin(np.hypot(centres[:, 0] - pose.x, centres[:, 1] - pose.y)))
        return (int(free[nearest][0]), int(free[nearest][1]))
