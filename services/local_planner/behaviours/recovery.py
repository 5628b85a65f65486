"""Recovery after no progress: turn in place away from the nearest obstacle, then back off."""

from __future__ import annotations

import math
from collections.abc import Sequence

from common.obstacles import MovingObstacleEstimate
from common.robot import Pose, RobotLimits
from services.local_planner.config import RecoveryConfig
from services.local_planner.distance_field import ClearanceField
from services.local_planner.free_space import resting_clearance_m, segment_has_room
from services.local_planner.rollout import field_clearance_m


class Recovery:
    """Two phases toward ``heading_rad``: the turn, then the back-off from ``from_xy``.

    The turn is the fastest that can still stop at the heading (|w| ≤
    √(2·ẇ_b·|error|)) while braking v; it ends within ``aligned_deg``.  The
    back-off drives straight along the heading for ``distance_m`` at up to
    ``speed_mps`` while the segment ahead keeps its clearance, so the DWA
    starts again from a pose whose forward arcs are not all grazing the corner.
    See :class:`services.local_planner.config.RecoveryConfig`.
    """

    def __init__(
        self, config: RecoveryConfig, limits: RobotLimits, control_period_s: float
    ) -> None:
        self.enabled = config.enabled
        self.aligned_rad = math.radians(config.aligned_deg)
        self.distance_m = config.distance_m
        self.speed_mps = config.speed_mps
        self.limits = limits
        self.control_period_s = control_period_s
        self.heading_rad: float | None = None
        self.from_xy: tuple[float, float] | None = None

    @property
    def active(self) -> bool:
        return self.heading_rad is not None

    @property
    def backing_off(self) -> bool:
        """In the back-off (the turn in place is over)."""
        return self.from_xy is not None

    def start(self, heading_rad: float | None) -> None:
        """Begin with the turn toward ``heading_rad`` (None, or disabled: no recovery)."""
        self.end()
        if self.enabled:
            self.heading_rad = heading_rad

    def end(self) -> None:
        """Both phases over (or cut short): the next recovery starts with its turn."""
        self.heading_rad = self.from_xy = None

    def command(
        self,
        pose: Pose,
        field: ClearanceField,
        margin_m: float,
        resting: Sequence[MovingObstacleEstimate] = (),
    ) -> tuple[float, float] | None:
        """This period's (v, w), or None when the recovery is over (it then ends);
        ``resting``: moving obstacles at rest, kept clear like the map."""
        heading = self.heading_rad
        assert heading is not None
        limits, dt = self.limits, self.control_period_s
        error = (heading - pose.theta + math.pi) % (2.0 * math.pi) - math.pi
        step_w = limits.yaw_accel_rps2 * dt
        w_goal = math.copysign(
            min(limits.max_yaw_rate_rps, math.sqrt(2.0 * limits.yaw_accel_rps2 * abs(error))),
            error,
        )
        w = min(max(w_goal, pose.w - step_w), pose.w + step_w)
        if self.from_xy is None:
            if abs(error) > self.aligned_rad or abs(pose.w) > step_w:
                return (max(0.0, pose.v - limits.decel_mps2 * dt), w)
            self.from_xy = (pose.x, pose.y)
        left_m = self.distance_m - math.dist((pose.x, pose.y), self.from_xy)
        here_m = min(
            field_clearance_m(field, pose.x, pose.y),
            resting_clearance_m(resting, pose.x, pose.y),
        )
        margin_m = min(margin_m, here_m - 1e-3)
        end_x = pose.x + max(left_m, 0.0) * math.cos(heading)
        end_y = pose.y + max(left_m, 0.0) * math.sin(heading)
        if left_m <= 0.0 or not segment_has_room(
            field, pose.x, pose.y, end_x, end_y, margin_m, resting=resting
        ):
            self.end()
            return None
        # as fast as still stops within what is left of the back-off
        v_stop = math.sqrt(2.0 * limits.decel_mps2 * left_m)
        v = min(self.speed_mps, v_stop, pose.v + limits.accel_mps2 * dt)
        return (max(0.0, v), w)
