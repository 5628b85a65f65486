"""The kinematic world: static map, grey cells that appear, moving obstacles, one robot, a clock.

This is the ground truth of the paper's dynamic experiments (section 5.2): black
cells are the static map the planners know; grey cells are added after the
global plan (here: each becomes blocked at its ``time_s``); purple obstacles
move along fixed routes (:mod:`sim.routes`).  The robot is a unicycle
(Eq 4.1, integrated exactly by :mod:`sim.kinematics`) whose base enforces the
speed and acceleration limits (Eq 4.2) and a command timeout.

Time advances in fixed control periods.  Each :meth:`World.step`:

1. picks the command: the one given, or a stop if the last command is older
   than the timeout (the base brakes at ``decel_mps2``);
2. limits it (:func:`sim.kinematics.apply_limits`);
3. sweeps the exact arc against the current grid and the obstacles' positions
   at each sample time (:func:`sim.collision.sweep_times_s`); the first contact
   ends the run (``collided`` is set, the robot stays at the contact pose and
   later steps change nothing);
4. advances the clock and lets due grey cells appear.

Deterministic: nothing here is random.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from common.grid import Cell, OccupancyGrid
from common.obstacles import MovingObstacleEstimate, SensedObstacles
from common.robot import COMMAND_TIMEOUT_S, CONTROL_PERIOD_S, Pose, RobotLimits
from sim.collision import (
    Contact,
    ObstacleFootprint,
    blocked_cell_boxes_m,
    cell_box_m,
    clearance_m,
    distance_to_box_m,
    distance_to_obstacle_m,
    footprint_contact,
    static_distance_m,
    sweep_times_s,
)
from sim.kinematics import apply_limits, arc_poses, wrap_angle_rad
from sim.routes import MovingObstacle

DEFAULT_DETECTION_RADIUS_M = 2.5
"""Open point (METHOD.md): the paper draws the detection range as a circle about
2–3 cells across its radius (Figures 10–11) but gives no number.  2.5 m (2.5 cells
of 1 m) sits in that range and exceeds the braking distance from top speed,
v_max² / (2 v̇_b) = 1.5² / (2 · 0.5) = 2.25 m, so a robot at full speed can still
stop for a static obstacle the moment it sees it."""

_TIME_EPS_S = 1e-9
"""Tolerance on clock comparisons (the clock is ``k · dt``, which is not exact in binary)."""


@dataclass(frozen=True)
class TimedCells:
    """Cells that become blocked at ``time_s`` (the paper's grey cells)."""

    time_s: float
    cells: tuple[Cell, ...]


@dataclass(frozen=True)
class CollisionEvent:
    """Where and when the run ended by contact, and with what."""

    time_s: float
    x_m: float
    y_m: float
    contact: Contact


class OtherRobots(Protocol):
    """The other robots of a fleet as one robot's world sees them (:mod:`sim.fleet`)."""

    @property
    def max_speed_mps(self) -> float:
        """The fastest of them this period (for the swept check's sampling)."""
        ...

    def footprints_at(
        self, time_s: float, near: tuple[float, float, float] | None = None
    ) -> list[ObstacleFootprint]:
        """Their discs at ``time_s`` within the current period, in fleet order; with
        ``near`` (x, y, reach) only those that may come within ``reach`` of (x, y) (a
        superset of those within it: the others are surely farther)."""
        ...

    def estimates(self) -> list[MovingObstacleEstimate]:
        """Their centres, velocities and discs now, as a perfect sensor sees them."""
        ...


@dataclass(frozen=True)
class Command:
    """A velocity command and the simulated time it was issued."""

    v_mps: float
    w_rps: float
    stamp_s: float


class World:
    """Static grid + timed cells + moving obstacles + one unicycle robot + the clock.

    ``grid`` is the static map the planners know; :attr:`grid` later also
    holds the grey cells that have appeared.  ``start`` is the robot's initial
    pose (its ``v``/``w`` are the initial velocity, normally 0).

    Grey cells appear at the first period boundary at or after their
    ``time_s`` (the clock's resolution is the control period).  A grey cell
    that would appear under the robot's footprint waits until the footprint has
    left it: an obstacle is not dropped onto the robot, and a collision is
    always the robot's doing.  A moving obstacle, on the other hand, follows
    its route regardless of the robot and can run into it.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        start: Pose,
        limits: RobotLimits | None = None,
        *,
        added_cells: Iterable[TimedCells] = (),
        moving_obstacles: Sequence[MovingObstacle] = (),
        detection_radius_m: float = DEFAULT_DETECTION_RADIUS_M,
        control_period_s: float = CONTROL_PERIOD_S,
        command_timeout_s: float = COMMAND_TIMEOUT_S,
        start_time_s: float = 0.0,
    ) -> None:
        if not (math.isfinite(control_period_s) and control_period_s > 0.0):
            raise ValueError(f"control period must be a positive number, got {control_period_s!r}")
        self.static_grid = grid
        self.limits = limits if limits is not None else RobotLimits()
        self.moving_obstacles: tuple[MovingObstacle, ...] = tuple(moving_obstacles)
        self.detection_radius_m = detection_radius_m
        self.control_period_s = control_period_s
        self.command_timeout_s = command_timeout_s
        self.start_time_s = start_time_s
        self.pose = start
        self.path_length_m = 0.0
        self.collision: CollisionEvent | None = None
        self.last_command: Command | None = None
        self.others: OtherRobots | None = None
        """A fleet's other robots (None: this robot is alone); set by :class:`sim.fleet.Fleet`."""
        self._steps = 0
        self._time_s = start_time_s
        self._appeared: list[Cell] = []
        self._appeared_set: set[Cell] = set()
        self._pending: list[tuple[float, Cell]] = sorted(
            (timed.time_s, (int(r), int(c))) for timed in added_cells for r, c in timed.cells
        )
        self._max_obstacle_speed_mps = max(
            (abs(o.speed_mps) for o in self.moving_obstacles), default=0.0
        )
        self.grid = grid
        self._cell_boxes_m = blocked_cell_boxes_m(grid)
        self._release_due_cells()
        self.min_clearance_m = self.clearance_now_m()
        contact = footprint_contact(
            self.grid, self.obstacle_footprints_at(self._time_s), start.x, start.y, self.radius_m
        )
        if contact is not None:
            self.collision = CollisionEvent(self._time_s, start.x, start.y, contact)

    # --- state ---------------------------------------------------------------

    @property
    def time_s(self) -> float:
        """Simulated time in seconds."""
        return self._time_s

    @property
    def radius_m(self) -> float:
        return self.limits.radius_m

    @property
    def collided(self) -> bool:
        """True once the robot has touched an obstacle; the run is over."""
        return self.collision is not None

    @property
    def appeared_cells(self) -> list[Cell]:
        """Grey cells that are blocked by now, in order of appearance."""
        return list(self._appeared)

    def obstacle_footprints_at(
        self, time_s: float, near: tuple[float, float, float] | None = None
    ) -> list[ObstacleFootprint]:
        """Every moving obstacle's shape at ``time_s`` (and the fleet's other robots': with
        ``near``, see :meth:`OtherRobots.footprints_at`, only those that may be near)."""
        footprints = [o.footprint_at(time_s) for o in self.moving_obstacles]
        if self.others is not None:
            footprints += self.others.footprints_at(time_s, near)
        return footprints

    def obstacle_states(self) -> list[MovingObstacleEstimate]:
        """Ground truth: every moving obstacle now, wherever it is."""
        return [o.estimate_at(self._time_s) for o in self.moving_obstacles]

    def clearance_now_m(self) -> float:
        """Distance from the footprint edge to the nearest obstacle now (<= 0 in contact)."""
        return clearance_m(
            self.grid,
            self.obstacle_footprints_at(self._time_s),
            self.pose.x,
            self.pose.y,
            self.radius_m,
            cell_boxes_m=self._cell_boxes_m,
        )

    # --- stepping --------------------------------------------------------------

    def step(self, cmd_v_mps: float, cmd_w_rps: float, cmd_time_s: float | None = None) -> Pose:
        """Receive a command and advance one control period; returns the new pose.

        ``cmd_time_s`` is the simulated time the command was issued (``None``:
        now).  A command older than the timeout at the start of the period is
        ignored and the robot brakes; a NaN/inf command is a stop request.
        After a collision nothing changes.
        """
        self.receive(cmd_v_mps, cmd_w_rps, cmd_time_s)
        return self._advance()

    def receive(self, cmd_v_mps: float, cmd_w_rps: float, cmd_time_s: float | None = None) -> None:
        """Take a command without advancing (a fleet takes every robot's, then steps all)."""
        stamp_s = self._time_s if cmd_time_s is None else cmd_time_s
        self.last_command = Command(cmd_v_mps, cmd_w_rps, stamp_s)

    def advance(self) -> Pose:
        """Advance one period with the command in force (:meth:`receive`)."""
        return self._advance()

    def step_without_command(self) -> Pose:
        """Advance one period with no new command: the last one holds until it times out."""
        return self._advance()

    def command_is_stale(self) -> bool:
        """Whether the base ignores the last command now (none yet, or older than the timeout)."""
        if self.last_command is None:
            return True
        age_s = self._time_s - self.last_command.stamp_s
        return age_s > self.command_timeout_s + _TIME_EPS_S

    def motion(self) -> tuple[float, float]:
        """The ``(v, w)`` the base drives this period: the command in force (a stop once it
        is stale), limited (Eq 4.2); ``(0, 0)`` after a collision."""
        if self.collided:
            return 0.0, 0.0
        if self.command_is_stale():
            target_v, target_w = 0.0, 0.0
        else:
            assert self.last_command is not None
            target_v, target_w = self.last_command.v_mps, self.last_command.w_rps
        pose = self.pose
        return apply_limits(self.limits, pose.v, pose.w, target_v, target_w, self.control_period_s)

    def sweep_elapsed_s(self, v_mps: float) -> np.ndarray:
        """The elapsed times of this period at which driving ``v_mps`` is checked for
        contact (:func:`~sim.collision.sweep_times_s`; the sample time is ``time_s`` +
        each)."""
        others_speed_mps = self.others.max_speed_mps if self.others is not None else 0.0
        return sweep_times_s(
            v_mps, self.control_period_s, self.radius_m,
            self._max_obstacle_speed_mps + others_speed_mps,
        )  # fmt: skip

    def _advance(self) -> Pose:
        if self.collided:
            return self.pose
        dt_s = self.control_period_s
        pose = self.pose
        v_mps, w_rps = self.motion()
        t0_s = self._time_s
        times_s = self.sweep_elapsed_s(v_mps)
        xs, ys, thetas = arc_poses(pose.x, pose.y, pose.theta, v_mps, w_rps, times_s)
        for elapsed_s, x, y, theta in zip(times_s, xs, ys, thetas, strict=True):
            x_m, y_m, t_s = float(x), float(y), t0_s + float(elapsed_s)
            # Robots farther than the nearest static obstacle change neither the clearance
            # nor the contact (a grid contact is found first): their discs are not asked.
            static_m = static_distance_m(self.grid, x_m, y_m, cell_boxes_m=self._cell_boxes_m)
            footprints = self.obstacle_footprints_at(t_s, (x_m, y_m, static_m))
            clearance = clearance_m(self.grid, footprints, x_m, y_m, self.radius_m,
                                    static_m=static_m)  # fmt: skip
            self.min_clearance_m = min(self.min_clearance_m, clearance)
            contact = footprint_contact(
                self.grid, footprints, x_m, y_m, self.radius_m, static_m=static_m
            )
            if contact is not None:
                self.pose = Pose(x_m, y_m, wrap_angle_rad(float(theta)), v_mps, w_rps)
                self.path_length_m += abs(v_mps) * float(elapsed_s)
                self._time_s = t_s
                self.collision = CollisionEvent(t_s, x_m, y_m, contact)
                return self.pose
        self.pose = Pose(
            float(xs[-1]), float(ys[-1]), wrap_angle_rad(float(thetas[-1])), v_mps, w_rps
        )
        self.path_length_m += abs(v_mps) * dt_s
        self._steps += 1
        self._time_s = self.start_time_s + self._steps * dt_s
        self._release_due_cells()
        return self.pose

    def _release_due_cells(self) -> None:
        """Block every grey cell whose time has come, unless the footprint is on it."""
        still_pending: list[tuple[float, Cell]] = []
        released: list[Cell] = []
        for due_s, cell in self._pending:
            if due_s > self._time_s + _TIME_EPS_S or self._footprint_on_cell(cell):
                still_pending.append((due_s, cell))
            elif (
                self.static_grid.is_free(cell)  # off-map or static cells are no news
                and cell not in self._appeared_set
            ):
                released.append(cell)
                self._appeared_set.add(cell)
        self._pending = still_pending
        if released:
            self._appeared.extend(released)
            self.grid = self.static_grid.with_blocked(self._appeared)
            self._cell_boxes_m = blocked_cell_boxes_m(self.grid)

    def _footprint_on_cell(self, cell: Cell) -> bool:
        box_m = cell_box_m(self.grid, cell)
        return distance_to_box_m(self.pose.x, self.pose.y, *box_m) <= self.radius_m

    # --- sensing ---------------------------------------------------------------

    def sense(self) -> SensedObstacles:
        """What the robot's sensor reports now (paper Figures 10–11: a circle around the robot).

        Only things that meet the closed detection disc around the robot centre:
        grey cells that have appeared (cells of the known static map are not
        reported) whose closed square meets it, sorted; and moving obstacles
        whose shape meets it, with their true velocity.
        """
        x_m, y_m, radius_m = self.pose.x, self.pose.y, self.detection_radius_m
        # The appeared cells that meet the disc: what cells_meeting_disc would keep of
        # them (they are all on the map), without looking at every cell of a wide disc.
        cells = sorted(
            cell
            for cell in self._appeared_set
            if distance_to_box_m(x_m, y_m, *cell_box_m(self.grid, cell)) <= radius_m
        )
        moving = [
            o.estimate_at(self._time_s)
            for o in self.moving_obstacles
            if distance_to_obstacle_m(o.footprint_at(self._time_s), x_m, y_m) <= radius_m
        ]
        if self.others is not None:  # other robots: moving discs with their velocity
            moving += [
                other
                for other in self.others.estimates()
                if math.hypot(other.x - x_m, other.y - y_m) - other.size_m <= radius_m
            ]
        return SensedObstacles(time_s=self._time_s, cells=cells, moving=moving)
