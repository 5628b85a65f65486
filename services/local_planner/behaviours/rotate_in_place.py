"""Rotate in place: far off the target, brake while turning toward it, then turn on the spot."""

from __future__ import annotations

import math

from common.robot import Pose
from services.local_planner.config import RotateInPlaceConfig


class RotateInPlace:
    """The speed cap for the DWA this step: 0 when the target is beyond the threshold angle.

    With a cap of 0 the DWA samples only the slowest speed of its window, so
    the robot brakes while turning toward the target and then turns in place
    (see :class:`services.local_planner.config.RotateInPlaceConfig`).
    """

    def __init__(self, config: RotateInPlaceConfig) -> None:
        self.enabled = config.enabled
        self.threshold_rad = math.radians(config.threshold_deg)

    def max_speed_mps(
        self, pose: Pose, target_xy: tuple[float, float], cap_mps: float | None
    ) -> float | None:
        """0 when the target is more than the threshold off the heading, else ``cap_mps``."""
        if not self.enabled:
            return cap_mps
        bearing = math.atan2(target_xy[1] - pose.y, target_xy[0] - pose.x)
        error = abs((bearing - pose.theta + math.pi) % (2.0 * math.pi) - math.pi)
        return 0.0 if error > self.threshold_rad else cap_mps
