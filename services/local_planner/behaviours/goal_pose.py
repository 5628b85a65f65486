"""The goal pose: the approach to a goal heading, and the turn in place at the goal."""

from __future__ import annotations

import math

from common.robot import Pose, RobotLimits


def approach_speed_mps(distance_m: float, limits: RobotLimits) -> float:
    """The fastest speed from which the robot still stops at the goal point: √(2·v̇_b·d)."""
    return math.sqrt(2.0 * limits.decel_mps2 * max(distance_m, 0.0))


class GoalTurn:
    """At the goal, brake while turning in place to ``heading_rad`` (a goal heading).

    The turn is the fastest that can still stop at the heading (|w| ≤
    √(2·ẇ_b·|error|)), reached within one period's yaw acceleration; it is
    over when the error is within ``tolerance_deg`` and the robot can stop
    turning in one period.
    """

    def __init__(
        self, heading_rad: float, tolerance_deg: float, limits: RobotLimits, period_s: float
    ) -> None:
        self.heading_rad = heading_rad
        self.tolerance_rad = math.radians(tolerance_deg)
        self.limits = limits
        self.period_s = period_s

    def command(self, pose: Pose) -> tuple[float, float] | None:
        """This period's (v, w), or None when the robot faces the goal heading."""
        limits, dt = self.limits, self.period_s
        error = (self.heading_rad - pose.theta + math.pi) % (2.0 * math.pi) - math.pi
        step_w = limits.yaw_accel_rps2 * dt
        v = math.copysign(max(0.0, abs(pose.v) - limits.decel_mps2 * dt), pose.v)
        if abs(error) <= self.tolerance_rad and abs(pose.w) <= step_w and v == 0.0:
            return None
        w_goal = math.copysign(
            min(limits.max_yaw_rate_rps, math.sqrt(2.0 * limits.yaw_accel_rps2 * abs(error))),
            error,
        )
        if abs(error) <= self.tolerance_rad:
            w_goal = 0.0
        return (v, min(max(w_goal, pose.w - step_w), pose.w + step_w))
