"""When to ask for a new global plan and when to give up (Nav2's progress checker, adapted)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from common.robot import Pose
from services.local_planner.config import ProgressConfig


@dataclass
class ProgressMonitor:
    """Progress, stalls and braking time of one mission.

    * no progress: less than ``distance_m`` from the anchor in ``window_s``;
    * a stall is a no-progress event; ``max_stalls`` within ``distance_m`` of
      the first: stuck.  A stall while other robots moved near (:meth:`traffic`, a
      fleet's congestion: it passes) does not count; ``max_replans`` still bounds them;
    * blocked: nothing admissible for ``blocked_patience_s``.
    """

    config: ProgressConfig
    anchor_xy: tuple[float, float] | None = None
    anchor_time_s: float = 0.0
    stall_xy: tuple[float, float] | None = None
    stalls: int = 0
    blocked_since_s: float | None = None
    traffic_s: float = -math.inf
    """When a robot last moved near this one (:meth:`traffic`)."""

    def restart(self, pose: Pose, time_s: float) -> None:
        """Measure progress from here (a new plan was adopted)."""
        self.anchor_xy, self.anchor_time_s = (pose.x, pose.y), time_s

    def no_progress(self, pose: Pose, time_s: float) -> bool:
        if self.anchor_xy is None:
            self.restart(pose, time_s)
            return False
        if math.dist((pose.x, pose.y), self.anchor_xy) >= self.config.distance_m:
            self.restart(pose, time_s)
            return False
        return time_s - self.anchor_time_s >= self.config.window_s

    def traffic(self, time_s: float) -> None:
        """Another robot moves near the robot now."""
        self.traffic_s = time_s

    def stalled_out(self, pose: Pose) -> bool:
        """Count a stall here (not one in traffic); True when there were ``max_stalls``
        at this place."""
        xy = (pose.x, pose.y)
        if self.stall_xy is None or math.dist(xy, self.stall_xy) >= self.config.distance_m:
            self.stall_xy, self.stalls = xy, 0
        if self.traffic_s >= self.anchor_time_s:
            return False
        self.stalls += 1
        return self.stalls >= self.config.max_stalls

    def blocked_too_long(self, time_s: float) -> bool:
        """Nothing admissible now; True once that has lasted ``blocked_patience_s``."""
        if self.blocked_since_s is None:
            self.blocked_since_s = time_s
        return time_s - self.blocked_since_s >= self.config.blocked_patience_s

    def unblocked(self) -> None:
        self.blocked_since_s = None
