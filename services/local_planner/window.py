"""The dynamic window V = V_r ∩ V_a ∩ V_b (Eq 4.2) and its velocity samples.

V_r ∩ V_a is a rectangle in (v, w) known before any rollout
(:func:`dynamic_window`); V_b needs the free arc length of each sampled
trajectory, so it is a per-sample mask applied after the rollout
(:func:`braking_admissible`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.robot import RobotLimits

_SAME_VALUE_TOL = 1e-12


@dataclass(frozen=True)
class DynamicWindow:
    """The rectangle V_r ∩ V_a of reachable, allowed velocities for one control period."""

    v_min_mps: float
    v_max_mps: float
    w_min_rps: float
    w_max_rps: float


def _intersect(
    lo_reach: float, hi_reach: float, lo_limit: float, hi_limit: float
) -> tuple[float, float]:
    """[lo_reach, hi_reach] ∩ [lo_limit, hi_limit]; if empty, the reachable value nearest V_r.

    The intersection is empty only when the current velocity is already outside
    V_r by more than one period's acceleration (e.g. a base that overshot); the
    robot then does the best it can: change by the full acceleration toward V_r.
    """
    lo, hi = max(lo_reach, lo_limit), min(hi_reach, hi_limit)
    if lo <= hi:
        return lo, hi
    nearest = hi_reach if hi_reach < lo_limit else lo_reach
    return nearest, nearest


def dynamic_window(
    v_mps: float, w_rps: float, limits: RobotLimits, control_period_s: float
) -> DynamicWindow:
    """V_r ∩ V_a (Eq 4.2) around the current velocity (v_c, w_c).

    V_r = [v_min, v_max] × [−w_max, w_max];
    V_a = [v_c − v̇_d Δt, v_c + v̇_a Δt] × [w_c − ẇ Δt, w_c + ẇ Δt], with the
    braking deceleration v̇_d of ``limits.decel_mps2`` (the paper's printed 0 is
    replaced, see :data:`common.robot.BRAKING_DECEL_MPS2`).
    """
    dt = control_period_s
    v_lo, v_hi = _intersect(
        v_mps - limits.decel_mps2 * dt,
        v_mps + limits.accel_mps2 * dt,
        limits.min_speed_mps,
        limits.max_speed_mps,
    )
    w_lo, w_hi = _intersect(
        w_rps - limits.yaw_accel_rps2 * dt,
        w_rps + limits.yaw_accel_rps2 * dt,
        -limits.max_yaw_rate_rps,
        limits.max_yaw_rate_rps,
    )
    return DynamicWindow(v_lo, v_hi, w_lo, w_hi)


def braking_command(
    v_mps: float, w_rps: float, limits: RobotLimits, control_period_s: float
) -> tuple[float, float]:
    """Maximum braking for one period: v toward 0 by v̇_d·Δt, w toward 0 by ẇ·Δt.

    This is the command when nothing is admissible (an emergency stop), so it
    may go below ``limits.min_speed_mps``; neither value crosses zero.
    """
    return (
        _toward_zero(v_mps, limits.decel_mps2 * control_period_s),
        _toward_zero(w_rps, limits.yaw_accel_rps2 * control_period_s),
    )


def _toward_zero(value: float, step: float) -> float:
    return 0.0 if abs(value) <= step else value - math.copysign(step, value)


def _axis_samples(lo: float, hi: float, count: int, extras: tuple[float, ...]) -> list[float]:
    """``count`` evenly spaced values from lo to hi (both ends included) plus ``extras`` inside,
    ascending.  Plain floats: a few dozen values, cheaper than numpy's calls on them."""
    if hi > lo:
        spacing = (hi - lo) / (count - 1) if count > 1 else 0.0  # one value: hi
        values = [lo + spacing * i for i in range(count - 1)]
        values.append(hi)
    else:
        values = [lo]
    added = [
        min(max(extra, lo), hi)
        for extra in extras
        if lo - _SAME_VALUE_TOL <= extra <= hi + _SAME_VALUE_TOL
        and min(abs(value - extra) for value in values) > _SAME_VALUE_TOL
    ]
    if not added:
        return values
    return sorted(set(values).union(added))


def sample_velocities(
    window: DynamicWindow,
    v_samples: int,
    w_samples: int,
    v_mps: float,
    w_rps: float,
    limits: RobotLimits,
    control_period_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The (v, w) sample grid over the window, flattened v-major: two arrays of equal length.

    Each axis has ``v_samples`` / ``w_samples`` evenly spaced values including
    both window ends.  Added when inside the window and not already present:
    on v the braking value v_c − v̇_d·Δt and the current v_c, on w the current
    w_c and 0 (driving straight).  So the grid holds about v_samples × w_samples
    pairs, a few more when those values fall between grid lines.
    """
    v_brake, _ = braking_command(v_mps, w_rps, limits, control_period_s)
    v_axis = _axis_samples(window.v_min_mps, window.v_max_mps, v_samples, (v_brake, v_mps))
    w_axis = _axis_samples(window.w_min_rps, window.w_max_rps, w_samples, (w_rps, 0.0))
    v_values = np.array(v_axis, dtype=np.float64)
    w_values = np.array(w_axis, dtype=np.float64)
    return np.repeat(v_values, w_values.size), np.tile(w_values, v_values.size)


def braking_admissible(
    v_mps: np.ndarray, w_rps: np.ndarray, free_arc_m: np.ndarray, limits: RobotLimits
) -> np.ndarray:
    """V_b (Eq 4.2): v ≤ √(2·dist·v̇_b) and |w| ≤ √(2·dist·ẇ_b) per sample.

    ``free_arc_m`` is the arc length the trajectory travels before its first
    colliding pose (inf when it stays free over the window).  The w condition
    is the paper's (after Fox et al. 1997), with dist in metres as printed.

    The planner also rejects every trajectory that collides anywhere inside the
    prediction window (as PythonRobotics does), which is stricter: a surviving
    trajectory has dist = inf and passes V_b.  The mask is still applied so the
    admissible set is literally Eq 4.2; it is the binding rule whenever a caller
    keeps trajectories that collide late in the window (Fox's original reading).
    """
    with np.errstate(invalid="ignore"):
        v_ok = np.abs(v_mps) <= np.sqrt(2.0 * free_arc_m * limits.decel_mps2)
        w_ok = np.abs(w_rps) <= np.sqrt(2.0 * free_arc_m * limits.yaw_accel_rps2)
    return np.asarray(v_ok & w_ok)
