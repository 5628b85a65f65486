"""Plain-Python twins of the rollout kernels (Eq 4.1 and the braking-plan test): the test oracles.

Independent of the numba kernels' shortcuts (sin/cos at every step, no
rotation recurrence, no early stop of distance queries other than the
documented one), so tests compare :func:`services.local_planner.rollout.rollout`
with :func:`rollout_reference` and
:func:`services.local_planner.rollout.contact_times_s` with
:func:`contact_times_reference`; ``benchmarks.dwa_step`` times both.
"""

from __future__ import annotations

import math

import numpy as np

from services.local_planner.distance_field import ClearanceField
from services.local_planner.rollout import (
    MOVING_COLUMNS,
    MOVING_SHAPE_DISC,
    STRAIGHT_YAW_RATE_RPS,
    Rollout,
)


def _static_clearance_reference(field: ClearanceField, x_m: float, y_m: float) -> float:
    col = math.floor((x_m - field.origin_xy_m[0]) / field.cell_size_m)
    row = field.rows - 1 - math.floor((y_m - field.origin_xy_m[1]) / field.cell_size_m)
    if not (0 <= row < field.rows and 0 <= col < field.cols):
        return 0.0
    cell = row * field.cols + col
    if field.cell_blocked[cell]:
        return 0.0
    half = 0.5 * field.cell_size_m
    best = field.horizon_m
    for j in range(field.candidate_start[cell], field.candidate_start[cell + 1]):
        dx = max(abs(x_m - field.candidate_x_m[j]) - half, 0.0)
        dy = max(abs(y_m - field.candidate_y_m[j]) - half, 0.0)
        best = min(best, math.hypot(dx, dy))
    return best


def _moving_clearance_reference(
    x_m: float, y_m: float, t_s: float, moving: np.ndarray, growth_horizon_s: float = 0.0
) -> float:
    best = math.inf
    for x, y, vx, vy, shape, size, until_s, from_s in moving.tolist():
        if not from_s <= t_s <= until_s:
            continue
        dx = x_m - (x + vx * t_s)
        dy = y_m - (y + vy * t_s)
        grow = math.hypot(vx, vy) * min(t_s, growth_horizon_s) if growth_horizon_s > 0 else 0.0
        if shape == MOVING_SHAPE_DISC:
            d = math.hypot(dx, dy) - size - grow
        else:
            d = math.hypot(max(abs(dx) - size, 0.0), max(abs(dy) - size, 0.0)) - grow
        best = min(best, max(d, 0.0))
    return best


def rollout_reference(
    x0_m: float,
    y0_m: float,
    theta0_rad: float,
    v_mps: np.ndarray,
    w_rps: np.ndarray,
    step_s: float,
    n_steps: int,
    field: ClearanceField,
    moving: np.ndarray,
    collision_distance_m: float,
    growth_horizon_s: float = 0.0,
) -> Rollout:
    """Plain-Python loops computing what :func:`rollout` computes (the test oracle).

    Independent of the kernel's shortcuts: sin/cos at every step, no rotation
    recurrence, no early stop of distance queries other than the documented one.
    """
    n = len(v_mps)
    out = {name: np.empty(n) for name in ("x", "y", "theta", "clear", "arc")}
    collided = np.zeros(n, dtype=np.bool_)
    moving = np.asarray(moving, dtype=np.float64).reshape(-1, MOVING_COLUMNS)
    for i in range(n):
        v, w = float(v_mps[i]), float(w_rps[i])
        turn = w * step_s
        sinc = 1.0 if abs(w) < STRAIGHT_YAW_RATE_RPS else math.sin(turn / 2) / (turn / 2)
        x, y, lowest, arc = x0_m, y0_m, math.inf, math.inf
        for k in range(1, n_steps + 1):
            heading_mid = theta0_rad + (k - 1) * turn + turn / 2
            x += v * step_s * sinc * math.cos(heading_mid)
            y += v * step_s * sinc * math.sin(heading_mid)
            if collided[i]:
                continue
            clearance = min(
                _static_clearance_reference(field, x, y),
                _moving_clearance_reference(x, y, k * step_s, moving, growth_horizon_s),
            )
            lowest = min(lowest, clearance)
            if clearance <= collision_distance_m:
                collided[i] = True
                arc = abs(v) * (k - 1) * step_s
        out["x"][i], out["y"][i] = x, y
        out["theta"][i] = theta0_rad + n_steps * turn
        out["clear"][i], out["arc"][i] = lowest, arc
    return Rollout(out["x"], out["y"], out["theta"], out["clear"], out["arc"], collided)


def contact_times_reference(
    x0_m: float,
    y0_m: float,
    theta0_rad: float,
    v_mps: np.ndarray,
    w_rps: np.ndarray,
    step_s: float,
    hold_steps: int,
    total_steps: int,
    decel_mps2: float,
    yaw_decel_rps2: float,
    field: ClearanceField,
    moving: np.ndarray,
    collision_distance_m: float,
    growth_horizon_s: float = 0.0,
    start_vw: tuple[float, float] | None = None,
    accel_mps2: float = 0.0,
) -> np.ndarray:
    """Plain-Python twin of :func:`contact_times_s` (the test oracle)."""
    moving = np.asarray(moving, dtype=np.float64).reshape(-1, MOVING_COLUMNS)
    out = np.full(len(v_mps), math.inf)

    def toward(value: float, target: float, up: float, down: float) -> float:
        step = up if abs(target) > abs(value) else down
        if abs(target - value) <= step:
            return target
        return value + math.copysign(step, target - value)

    for i in range(len(v_mps)):
        v, w = (float(v_mps[i]), float(w_rps[i])) if start_vw is None else start_vw
        x, y, theta = x0_m, y0_m, theta0_rad
        for k in range(1, total_steps + 1):
            if k > hold_steps:
                v = max(v - decel_mps2 * step_s, 0.0) if v > decel_mps2 * step_s else 0.0
                w = (
                    w - math.copysign(yaw_decel_rps2 * step_s, w)
                    if abs(w) > (yaw_decel_rps2 * step_s)
                    else 0.0
                )
            elif start_vw is not None:
                v = toward(v, float(v_mps[i]), accel_mps2 * step_s, decel_mps2 * step_s)
                dw = yaw_decel_rps2 * step_s
                w = toward(w, float(w_rps[i]), dw, dw)
            turn = w * step_s
            sinc = 1.0 if abs(w) < STRAIGHT_YAW_RATE_RPS else math.sin(turn / 2) / (turn / 2)
            x += v * step_s * sinc * math.cos(theta + turn / 2)
            y += v * step_s * sinc * math.sin(theta + turn / 2)
            theta += turn
            clearance = min(
                _static_clearance_reference(field, x, y),
                _moving_clearance_reference(x, y, k * step_s, moving, growth_horizon_s),
            )
            if clearance <= collision_distance_m:
                out[i] = k * step_s
                break
    return out
