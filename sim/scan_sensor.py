"""A simulated 2-D laser scanner, and sensing through it (a scenario's ``[sensor] kind = "scan"``).

The ideal sensor (:meth:`sim.world.World.sense`) reports exactly the appeared cells and
the moving obstacles (with their true velocities) within the detection radius.  A real
robot has a laser scan instead, so this sensor:

1. casts ``beams`` rays evenly around the robot, from its centre, out to the detection
   radius, against the true world (the static map, the cells that have appeared, every
   moving obstacle's disc or square and a fleet's other robots), in steps of a quarter
   cell (at most 5 cm); a range gets Gaussian noise of ``noise_m`` (seeded: the same
   seed, the same scans);
2. hands the scan to the :class:`~common.perception.scan_tracker.ScanTracker`, which
   knows only the static map the robot was given: what it reports (new blocked cells,
   tracked moving obstacles with estimated velocities) is the reading.

So the planners see what a ROS robot's scan gives them (:mod:`services.ros2_bridge.base`
runs the same tracker), in every experiment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.grid import OccupancyGrid
from common.obstacles import SensedObstacles
from common.perception.scan_tracker import Scan, ScanTracker
from sim.collision import ObstacleFootprint
from sim.world import World

MAX_STEP_M = 0.05


@dataclass(frozen=True)
class ScanSettings:
    """The scanner: beams around the robot, range noise (m, standard deviation)."""

    beams: int = 360
    noise_m: float = 0.01
    range_min_m: float = 0.05


def cast_ranges(
    grid: OccupancyGrid,
    footprints: list[ObstacleFootprint],
    pose: tuple[float, float, float],
    range_m: float,
    beams: int,
) -> np.ndarray:
    """The noiseless range of each beam (inf: nothing within ``range_m``); beam i points at
    heading + (−π + i·2π/beams)."""
    x, y, theta = pose
    step_m = min(MAX_STEP_M, grid.cell_size_m / 4.0)
    steps = np.arange(1, math.ceil(range_m / step_m) + 1) * step_m
    angles = theta - math.pi + (2.0 * math.pi / beams) * np.arange(beams)
    xs = x + np.cos(angles)[:, None] * steps[None, :]
    ys = y + np.sin(angles)[:, None] * steps[None, :]
    cols = np.floor((xs - grid.origin_xy_m[0]) / grid.cell_size_m).astype(np.int64)
    rows = grid.rows - 1 - np.floor((ys - grid.origin_xy_m[1]) / grid.cell_size_m).astype(np.int64)
    inside = (rows >= 0) & (rows < grid.rows) & (cols >= 0) & (cols < grid.cols)
    hit = ~inside  # the map's edge stops a beam like a wall
    hit[inside] = grid.blocked[rows[inside], cols[inside]]
    for footprint in footprints:
        dx, dy = xs - footprint.x_m, ys - footprint.y_m
        if footprint.shape == "disc":
            hit |= dx * dx + dy * dy <= footprint.size_m * footprint.size_m
        else:
            hit |= (np.abs(dx) <= footprint.size_m) & (np.abs(dy) <= footprint.size_m)
    first = hit.argmax(axis=1)
    return np.where(hit.any(axis=1), steps[first], np.inf)


class ScanSensor:
    """Sensing through a simulated scan and the tracker (see the module docstring)."""

    def __init__(self, known: OccupancyGrid, settings: ScanSettings, seed: int) -> None:
        self.settings = settings
        self.tracker = ScanTracker(known)
        self._rng = np.random.default_rng(seed)

    def sense(self, world: World) -> SensedObstacles:
        pose = world.pose
        settings, range_m = self.settings, world.detection_radius_m
        footprints = world.obstacle_footprints_at(world.time_s, (pose.x, pose.y, range_m))
        ranges = cast_ranges(
            world.grid, footprints, (pose.x, pose.y, pose.theta), range_m, settings.beams
        )
        if settings.noise_m > 0.0:
            ranges = ranges + self._rng.normal(0.0, settings.noise_m, ranges.shape)
        scan = Scan(-math.pi, 2.0 * math.pi / settings.beams, settings.range_min_m, range_m, ranges)
        sensed = self.tracker.update(scan, (pose.x, pose.y, pose.theta), world.time_s)
        return SensedObstacles(
            time_s=world.time_s, cells=sensed.cells, moving=sensed.moving, cleared=sensed.cleared
        )


__all__ = ["ScanSensor", "ScanSettings", "cast_ranges"]
