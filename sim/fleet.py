"""Several robots in one world (issue 11): one :class:`~sim.world.World` per robot, one clock.

Each robot keeps its own :class:`World` (the same static map, grey cells and moving
obstacles, its own pose, limits, command and collision), and sees the others through
:class:`~sim.world.OtherRobots`: in its sensor as moving discs with their true
velocity (ids ``ROBOT_ID_BASE + index``), in its swept collision check as discs on
the arcs they drive this period.  :meth:`Fleet.step` advances every robot by one
period in lockstep: first every command is taken, then every robot's motion for the
period is fixed (``World.motion``), then each world is swept against the others'
arcs.  A contact between two robots is a collision for both, at the same instant,
reported with the other's name (:meth:`Fleet.collided_with`).  A robot whose
command stops coming brakes to rest (its base's timeout) and stays where it is,
an obstacle to the others.

Deterministic: robots are stepped in the order given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from common.obstacles import MovingObstacleEstimate
from common.robot import Pose
from sim.collision import Contact, ObstacleFootprint
from sim.kinematics import arc_poses, wrap_angle_rad
from sim.world import CollisionEvent, World

ROBOT_ID_BASE = 1_000_000
"""A robot's id in the others' sensor readings is this plus its index in the fleet
(moving obstacles are numbered from 0, so the two never meet)."""


@dataclass(frozen=True)
class _Motion:
    """A robot's motion over the current period: start pose and the ``(v, w)`` it drives."""

    pose: Pose
    v_mps: float
    w_rps: float

    def pose_after(self, elapsed_s: float) -> tuple[float, float, float]:
        if elapsed_s <= 0.0 or (self.v_mps == 0.0 and self.w_rps == 0.0):
            return self.pose.x, self.pose.y, self.pose.theta
        xs, ys, thetas = arc_poses(
            self.pose.x,
            self.pose.y,
            self.pose.theta,
            self.v_mps,
            self.w_rps,
            np.array([elapsed_s]),
        )
        return float(xs[0]), float(ys[0]), float(thetas[0])


class _OthersOf:
    """What robot ``name`` sees of the rest of the fleet (:class:`~sim.world.OtherRobots`)."""

    def __init__(self, fleet: Fleet, name: str) -> None:
        self._fleet = fleet
        self._name = name

    @property
    def max_speed_mps(self) -> float:
        return self._fleet.max_speed_except(self._name)

    def footprints_at(
        self, time_s: float, near: tuple[float, float, float] | None = None
    ) -> list[ObstacleFootprint]:
        fleet = self._fleet
        names = fleet.near_robots(time_s, near) if near is not None else fleet.worlds
        footprints = []
        for name in names:
            if name == self._name:
                continue
            x_m, y_m = fleet.position_at(name, time_s)
            radius_m = fleet.worlds[name].radius_m
            footprints.append(ObstacleFootprint("disc", x_m, y_m, radius_m, fleet.ids[name]))
        return footprints

    def estimates(self) -> list[MovingObstacleEstimate]:
        fleet = self._fleet
        return [
            MovingObstacleEstimate(
                fleet.ids[name],
                world.pose.x,
                world.pose.y,
                world.pose.v * math.cos(world.pose.theta),
                world.pose.v * math.sin(world.pose.theta),
                "disc",
                world.radius_m,
            )
            for name, world in fleet.worlds.items()
            if name != self._name
        ]


class Fleet:
    """Robots by name, each in its own :class:`World` of the same scenario, one clock."""

    def __init__(self, worlds: Mapping[str, World]) -> None:
        if not worlds:
            raise ValueError("a fleet needs at least one robot")
        clocks = {(world.time_s, world.control_period_s) for world in worlds.values()}
        if len(clocks) != 1:
            raise ValueError(f"the robots' worlds keep different clocks: {sorted(clocks)}")
        self.worlds: dict[str, World] = dict(worlds)
        ((self._start_s, self.control_period_s),) = clocks
        self.steps = 0
        self.ids = {name: ROBOT_ID_BASE + i for i, name in enumerate(self.worlds)}
        self._radii_m = np.array([world.radius_m for world in self.worlds.values()])
        self._names_by_id = {robot_id: name for name, robot_id in self.ids.items()}
        self.motions: dict[str, _Motion] = {}
        self._period_start_s = self.time_s
        self._collided_with: dict[str, str] = {}
        for name, world in self.worlds.items():
            world.others = _OthersOf(self, name)
        self._fix_motions()

    @property
    def time_s(self) -> float:
        """The fleet's clock (a collided robot's own world stops at its contact)."""
        return self._start_s + self.steps * self.control_period_s

    def position_at(self, name: str, time_s: float) -> tuple[float, float]:
        """Robot ``name``'s centre at ``time_s`` of the current period: on its arc, or
        where it stopped if it collided before then."""
        world = self.worlds[name]
        event = world.collision
        if event is not None and event.time_s <= time_s + 1e-12:
            return world.pose.x, world.pose.y
        motion = self.motions.get(name)
        if motion is None:
            return world.pose.x, world.pose.y
        known = self._arc_positions.get((name, time_s))
        if known is None:  # every robot's sweep asks for the others' at its sample times
            x_m, y_m, _ = motion.pose_after(time_s - self._period_start_s)
            known = self._arc_positions[(name, time_s)] = (x_m, y_m)
        return known

    def collided_with(self, name: str) -> str | None:
        """The robot ``name`` ran into (or that ran into it), None if none did."""
        return self._collided_with.get(name)

    def step(self, commands: Mapping[str, tuple[float, float, float] | None]) -> None:
        """One period for every robot: ``commands[name]`` is ``(v, w, stamp_s)`` or None
        (no new command: the last one holds until it times out)."""
        for name, command in commands.items():
            if command is not None:
                self.worlds[name].receive(*command)
        self._fix_motions()
        for world in self.worlds.values():
            world.advance()
        self.steps += 1
        self._pair_robot_contacts()

    def _fix_motions(self) -> None:
        self._period_start_s = self.time_s
        self._arc_positions: dict[tuple[str, float], tuple[float, float]] = {}
        """Robot's centre on its arc at a time of this period (the same for every asker)."""
        self.motions = {
            name: _Motion(world.pose, *world.motion()) for name, world in self.worlds.items()
        }
        speeds = sorted(((abs(m.v_mps), name) for name, m in self.motions.items()), reverse=True)
        self._fastest = speeds[:2]
        self._fill_arc_positions()

    def max_speed_except(self, name: str) -> float:
        """The fastest robot's speed this period, robot ``name`` left out (0 alone)."""
        for speed_mps, other in self._fastest:
            if other != name:
                return speed_mps
        return 0.0

    def _fill_arc_positions(self) -> None:
        """Every moving robot's centre at every time a sweep of this period checks: one
        ``arc_poses`` call per robot (the same values as one call per time, which was most
        of a fleet simulator's tick)."""
        asked: set[float] = set()
        for name, world in self.worlds.items():
            if not world.collided:
                elapsed = world.sweep_elapsed_s(self.motions[name].v_mps)
                asked.update(world.time_s + float(e) for e in elapsed)
        times = sorted(asked)
        elapsed_s = np.array([t - self._period_start_s for t in times])
        self._time_column = {t: i for i, t in enumerate(times)}
        self._columns_xy = np.empty((len(self.worlds), len(times), 2))
        """Each robot's centre (row: fleet order) at each asked time, before collisions."""
        for row, (name, motion) in enumerate(self.motions.items()):
            pose = motion.pose
            if self.worlds[name].collided or (motion.v_mps == 0.0 and motion.w_rps == 0.0):
                self._columns_xy[row] = (self.worlds[name].pose.x, self.worlds[name].pose.y)
                continue  # position_at answers these without an arc
            xs, ys, _ = arc_poses(pose.x, pose.y, pose.theta, motion.v_mps, motion.w_rps,
                                  elapsed_s)  # fmt: skip
            self._columns_xy[row, :, 0], self._columns_xy[row, :, 1] = xs, ys
            for t, x_m, y_m, e in zip(times, xs, ys, elapsed_s, strict=True):
                if e > 0.0:
                    self._arc_positions[(name, t)] = (float(x_m), float(y_m))

    def near_robots(self, time_s: float, near: tuple[float, float, float]) -> list[str]:
        """The robots (fleet order) whose disc at ``time_s`` may come within ``reach`` of
        (x, y), ``near`` = (x, y, reach): every one that does, and a few that do not (a
        margin over the exact test, which the caller makes).  A robot that collided
        this period is asked wherever it is."""
        column = self._time_column.get(time_s)
        if column is None:
            return list(self.worlds)
        x_m, y_m, reach_m = near
        centres = self._columns_xy[:, column]
        gap = np.hypot(centres[:, 0] - x_m, centres[:, 1] - y_m) - self._radii_m
        kept = gap <= reach_m + 1e-6
        return [
            name for i, (name, world) in enumerate(self.worlds.items())
            if kept[i] or world.collision is not None
        ]  # fmt: skip

    def _pair_robot_contacts(self) -> None:
        """A robot that touched another makes it collide too, at the same instant."""
        for name, world in self.worlds.items():
            event = world.collision
            hit_id = event.contact.obstacle_id if event is not None else None
            if event is None or hit_id is None or hit_id not in self._names_by_id:
                continue
            other_name = self._names_by_id[hit_id]
            self._collided_with.setdefault(name, other_name)
            other = self.worlds[other_name]
            self._collided_with.setdefault(other_name, name)
            if other.collision is None or other.collision.time_s > event.time_s:
                self._stop_at(other_name, event.time_s, self.ids[name])

    def _stop_at(self, name: str, time_s: float, hit_id: int) -> None:
        """Put robot ``name`` at its arc pose of ``time_s`` (this period), collided."""
        world = self.worlds[name]
        motion = self.motions[name]
        elapsed_s = time_s - self._period_start_s
        x_m, y_m, theta = motion.pose_after(elapsed_s)
        world.path_length_m -= abs(motion.v_mps) * (self.control_period_s - elapsed_s)
        world.pose = Pose(x_m, y_m, wrap_angle_rad(theta), motion.v_mps, motion.w_rps)
        world.collision = CollisionEvent(time_s, x_m, y_m, Contact("moving", obstacle_id=hit_id))
