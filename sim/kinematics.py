"""The simulated robot's motion: the unicycle model (paper Eq 4.1) and its limits (Eq 4.2).

The paper writes the unicycle model as one Euler step,
``x += v Δt cos θ, y += v Δt sin θ, θ += w Δt`` (Eq 4.1).  The simulator is the
ground truth, so it integrates the same model EXACTLY for a velocity held
constant over the period: the robot runs along a circular arc of radius
``v / w`` (a straight line when ``w = 0``).  With ``φ = w Δt``::

    x(Δt) = x + v Δt · cos(θ + φ/2) · sinc(φ/2)
    y(Δt) = y + v Δt · sin(θ + φ/2) · sinc(φ/2)
    θ(Δt) = θ + φ

where ``sinc(a) = sin(a) / a`` and ``sinc(0) = 1``.  This chord form equals the
textbook ``x + v/w (sin(θ + φ) − sin θ)`` but never divides by ``w``, so it is
exact and numerically safe for every ``w`` including 0.

:func:`apply_limits` is the part of the dynamic window that a real base enforces
whatever the planner asks (V_r and V_a of Eq 4.2): speed limits, then what the
accelerations allow in one period.
"""

from __future__ import annotations

import math

import numpy as np

from common.robot import Pose, RobotLimits


def wrap_angle_rad(theta_rad: float) -> float:
    """``theta_rad`` wrapped into ``[-π, π)`` (unchanged, bit for bit, if already inside)."""
    if -math.pi <= theta_rad < math.pi:
        return theta_rad
    return (theta_rad + math.pi) % (2.0 * math.pi) - math.pi


def _sinc(a: np.ndarray | float) -> np.ndarray | float:
    """Unnormalised sinc, ``sin(a) / a`` with ``sinc(0) = 1`` (numpy's sinc is ``sin(πx)/(πx)``)."""
    value: np.ndarray = np.sinc(np.asarray(a) / math.pi)
    return value


def arc_poses(
    x_m: float, y_m: float, theta_rad: float, v_mps: float, w_rps: float, times_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact unicycle poses (Eq 4.1 integrated) after each elapsed time in ``times_s``.

    Returns ``(x_m, y_m, theta_rad)`` arrays shaped like ``times_s``; ``theta`` is
    not wrapped (it is continuous along the arc).
    """
    t = np.asarray(times_s, dtype=np.float64)
    half_turn = 0.5 * w_rps * t
    chord = v_mps * t * _sinc(half_turn)
    mid_heading = theta_rad + half_turn
    return (
        x_m + chord * np.cos(mid_heading),
        y_m + chord * np.sin(mid_heading),
        theta_rad + 2.0 * half_turn,
    )


def arc_end(
    x_m: float, y_m: float, theta_rad: float, v_mps: float, w_rps: float, dt_s: float
) -> tuple[float, float, float]:
    """The exact end of the arc driven at constant ``(v, w)`` for ``dt_s`` (Eq 4.1); θ wrapped."""
    half_turn = 0.5 * w_rps * dt_s
    chord = v_mps * dt_s * float(_sinc(half_turn))
    mid_heading = theta_rad + half_turn
    return (
        x_m + chord * math.cos(mid_heading),
        y_m + chord * math.sin(mid_heading),
        wrap_angle_rad(theta_rad + 2.0 * half_turn),
    )


def step_pose(pose: Pose, v_mps: float, w_rps: float, dt_s: float) -> Pose:
    """``pose`` advanced along the exact arc; the result carries ``(v, w)`` as its velocity."""
    x_m, y_m, theta_rad = arc_end(pose.x, pose.y, pose.theta, v_mps, w_rps, dt_s)
    return Pose(x_m, y_m, theta_rad, v_mps, w_rps)


def _approach(
    current: float, target: float, speed_up: float, slow_down: float, dt_s: float
) -> float:
    """Move ``current`` toward ``target`` within ``dt_s``.

    The magnitude grows at most at ``speed_up`` and shrinks at most at ``slow_down``.

    A change of sign first slows to zero at ``slow_down`` and spends what is left
    of the period speeding up the other way at ``speed_up``.
    """
    if target == current:
        return current
    sign = 1.0 if target > current else -1.0
    # Map to the case "increasing": the value moves in direction `sign`.
    c = sign * current
    t = sign * target
    if c >= 0.0:  # moving away from zero the whole time
        return sign * min(t, c + speed_up * dt_s)
    # c < 0: first slow toward zero
    to_zero_s = -c / slow_down if slow_down > 0.0 else math.inf
    if to_zero_s >= dt_s or t <= 0.0:
        return sign * min(t, c + slow_down * dt_s)
    return sign * min(t, speed_up * (dt_s - to_zero_s))


def apply_limits(
    limits: RobotLimits,
    current_v_mps: float,
    current_w_rps: float,
    cmd_v_mps: float,
    cmd_w_rps: float,
    dt_s: float,
) -> tuple[float, float]:
    """The velocity the base actually runs for one period given a command (Eq 4.2: V_r ∩ V_a).

    1. A command that is not finite (NaN or ±inf in either component) is a
       stop request: the target becomes ``(0, 0)``.
    2. The target is clamped to the speed limits
       ``[min_speed_mps, max_speed_mps]`` and ``[-max_yaw_rate_rps, max_yaw_rate_rps]``.
    3. The speed moves toward the target by at most ``accel_mps2 · dt`` when its
       magnitude grows and ``decel_mps2 · dt`` when it shrinks (braking); the
       yaw rate by at most ``yaw_accel_rps2 · dt`` either way (ẇ = ±0.9 rad/s²).

    ``current`` velocities are assumed to be within the limits (the simulator
    only ever produces such velocities).
    """
    if not (math.isfinite(cmd_v_mps) and math.isfinite(cmd_w_rps)):
        cmd_v_mps, cmd_w_rps = 0.0, 0.0
    target_v = min(max(cmd_v_mps, limits.min_speed_mps), limits.max_speed_mps)
    target_w = min(max(cmd_w_rps, -limits.max_yaw_rate_rps), limits.max_yaw_rate_rps)
    v_mps = _approach(current_v_mps, target_v, limits.accel_mps2, limits.decel_mps2, dt_s)
    w_rps = _approach(current_w_rps, target_w, limits.yaw_accel_rps2, limits.yaw_accel_rps2, dt_s)
    return (v_mps, w_rps)
