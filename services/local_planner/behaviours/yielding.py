"""Addition (fleets, issue 11): the deadlock rule - the robot of lower priority gives way.

Two robots nose to nose in a door or a corridor, each waiting for the other, stay
there: their DWAs are mirror images.  Priority breaks the symmetry (the fleet's file
order, see :mod:`.cooperation`).  When a robot has made no progress
(:class:`~.progress.ProgressMonitor`) while an announced robot of higher priority is
within ``cooperation.near_m``, it *yields*: for ``cooperation.yield_s`` its DWA aims
not at its path but at a point of its own track ``yield_distance_m`` back - a place it
has just driven through, so free - that is farther from the higher robot than it is
now; the DWA keeps every obstacle and robot clear on the way.  Then it follows its
path again.  The robot of higher priority never yields to a lower one; it replans and
waits, as without a fleet.  With no such point (the robot has not moved yet) it does
not yield.

Beside a robot at rest (parked at its goal in a passage, maybe in this robot's own
cell: no cell path leads round it) a robot without progress makes a *detour* instead
(:mod:`.detour`).

:func:`all_at_rest` tells when a recovery (turn and back off, which sees the map and
resting obstacles only) may go on beside other robots, and whether a stall happened in
traffic (:meth:`.progress.ProgressMonitor.traffic`).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np

from common.obstacles import MovingObstacleEstimate
from common.robot import Pose
from services.local_planner.behaviours.cooperation import PeerPrediction
from services.local_planner.config.navigator_sections import CooperationConfig


class Yielding:
    """The robot's recent track and, while it gives way, where it drives to."""

    def __init__(self, config: CooperationConfig) -> None:
        self.config = config
        self.crumb_m = config.yield_distance_m / 4.0
        self._track: deque[tuple[float, float]] = deque(maxlen=16)
        self.target_xy: tuple[float, float] | None = None
        self.until_s = -math.inf
        self.yields = 0
        """How often this robot gave way."""

    def remember(self, pose: Pose) -> None:
        """Keep the pose as a crumb of the track when it is ``crumb_m`` from the last one."""
        if not self._track or math.dist(self._track[-1], (pose.x, pose.y)) >= self.crumb_m:
            self._track.append((pose.x, pose.y))

    def start(self, pose: Pose, time_s: float, peers: PeerPrediction | None) -> bool:
        """On no progress: give way (True) if a robot of higher priority is near."""
        config = self.config
        if peers is None or not config.enabled or config.yield_s <= 0.0:
            return False
        here = (pose.x, pose.y)
        near = [xy for xy in peers.higher_xy if math.dist(xy, here) <= config.near_m]
        if not near:
            return False
        other = min(near, key=lambda xy: math.dist(xy, here))
        for crumb in reversed(self._track):
            far_enough = math.dist(crumb, here) >= config.yield_distance_m
            if far_enough and math.dist(crumb, other) > math.dist(here, other):
                self.target_xy, self.until_s = crumb, time_s + config.yield_s
                self.yields += 1
                return True
        return False

    def target(self, pose: Pose, time_s: float, reached_m: float) -> tuple[float, float] | None:
        """Where to aim now while giving way (None: not yielding, or over)."""
        if self.target_xy is None:
            return None
        if time_s >= self.until_s or math.dist(self.target_xy, (pose.x, pose.y)) <= reached_m:
            self.target_xy = None
            return None
        return self.target_xy


def all_at_rest(
    pose: Pose,
    moving: Sequence[MovingObstacleEstimate],
    predicted: np.ndarray | None,
    slow_mps: float,
    near_m: float,
) -> bool:
    """Whether every moving obstacle near (sensed, or a peer announcing a route from
    within ``near_m``) is at most ``slow_mps`` fast: then a recovery may go on beside them
    (a robot parked at its goal)."""
    if any(math.hypot(o.vx, o.vy) > slow_mps for o in moving):
        return False
    if predicted is None:
        return True
    now = predicted[predicted[:, 7] == 0.0]
    near = np.hypot(now[:, 0] - pose.x, now[:, 1] - pose.y) <= near_m
    return bool(np.all(np.hypot(now[near, 2], now[near, 3]) <= slow_mps))


def traffic_near(
    pose: Pose,
    moving: Sequence[MovingObstacleEstimate],
    peers: PeerPrediction | None,
    slow_mps: float,
    near_m: float,
) -> bool:
    """Whether, in a fleet, something near moves faster than ``slow_mps`` (a sensed
    obstacle, or a peer by its announced route): congestion that passes."""
    return peers is not None and not all_at_rest(pose, moving, peers.rows, slow_mps, near_m)


__all__ = ["Yielding", "all_at_rest", "traffic_near"]
