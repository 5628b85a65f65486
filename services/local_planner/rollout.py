"""Trajectory rollout for all sampled velocities at once (Eq 4.1), with clearance and collision.

Motion (Eq 4.1, integrated exactly): over one rollout step Δt at constant
(v, w) the unicycle moves along an arc,

    x += v/w · (sin(θ + wΔt) − sin θ),  y −= v/w · (cos(θ + wΔt) − cos θ),  θ += wΔt,

and along a straight line when |w| < 1e-9.  Both kernels use the identical
form x += v·Δt·sinc(wΔt/2)·cos(θ + wΔt/2) (same for y with sin), which has no
0/0 as w → 0; the numba kernel advances the direction by a fixed rotation per
step instead of calling sin/cos at every pose.

Clearance of a pose at time t_k = k·Δt (k = 1..K; the current pose, shared by
all samples, is not part of any trajectory) is the smaller of

* the exact, horizon-capped distance to the known blocked squares
  (:func:`static_clearance_m` on a field from
  :mod:`services.local_planner.distance_field`), and
* the distance to each moving obstacle predicted at its observed constant
  velocity to t_k: a disc, max(|p − c| − r, 0); an axis-aligned square,
  point-to-box distance (0 inside); with a growth horizon H > 0 the obstacle
  is also grown by its speed × min(t_k, H) (it may turn or reverse: see
  :data:`services.local_planner.config.PREDICTION_GROWTH_HORIZON_S`).

A pose collides when its clearance ≤ ``collision_distance_m`` (robot radius +
safety margin; touching counts, as in the world).  Per trajectory the rollout
returns the end pose, the minimum clearance (over the poses up to and including
the first colliding one: once a trajectory collides its distance queries stop),
the free arc length (|v|·t of the last pose before the first colliding pose; a
conservative "distance to the obstacle" for V_b) or inf, and the collided flag.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from common.obstacles import MovingObstacleEstimate
from services.local_planner.distance_field import ClearanceField

STRAIGHT_YAW_RATE_RPS = 1e-9
"""Below this |w| a rollout step is a straight line."""

MOVING_SHAPE_DISC = 0.0
MOVING_SHAPE_SQUARE = 1.0
MOVING_COLUMNS = 7
"""Packed moving obstacles: one row per obstacle, columns x, y, vx, vy, shape code, size,
and the time (s from now) up to which the prediction holds: inf for a sensed obstacle,
finite for a hypothesis such as "it turns back now" (see ``DWAPlanner``)."""


@dataclass(frozen=True, eq=False)
class Rollout:
    """Per-trajectory results of a rollout, one entry per (v, w) sample."""

    end_x_m: np.ndarray
    end_y_m: np.ndarray
    end_theta_rad: np.ndarray
    min_clearance_m: np.ndarray
    free_arc_m: np.ndarray
    collided: np.ndarray


RolloutFn = Callable[
    [
        float,
        float,
        float,
        np.ndarray,
        np.ndarray,
        float,
        int,
        ClearanceField,
        np.ndarray,
        float,
        float,
    ],
    Rollout,
]
"""Signature shared by :func:`rollout` and :func:`rollout_reference`."""


def pack_moving(moving: Sequence[MovingObstacleEstimate]) -> np.ndarray:
    """Moving obstacles as a C-contiguous (n, 7) float array (see :data:`MOVING_COLUMNS`)."""
    packed = np.empty((len(moving), MOVING_COLUMNS), dtype=np.float64)
    for i, obstacle in enumerate(moving):
        shape = MOVING_SHAPE_DISC if obstacle.shape == "disc" else MOVING_SHAPE_SQUARE
        packed[i] = (
            obstacle.x, obstacle.y, obstacle.vx, obstacle.vy, shape, obstacle.size_m, math.inf,
        )  # fmt: skip
    return packed


@njit(cache=True, inline="always")
def static_clearance_m(
    x_m: float,
    y_m: float,
    origin_x_m: float,
    origin_y_m: float,
    cell_size_m: float,
    rows: int,
    cols: int,
    horizon_m: float,
    cell_blocked: np.ndarray,
    cell_floor_m: np.ndarray,
    candidate_start: np.ndarray,
    candidate_x_m: np.ndarray,
    candidate_y_m: np.ndarray,
    below_m: float,
) -> float:
    """min(distance from (x, y) to the nearest blocked closed square, horizon, below_m).

    0 off the field.  ``below_m`` (inf for a plain query) lets a caller that
    keeps a running minimum skip the cell when its floor cannot beat it.
    """
    col = math.floor((x_m - origin_x_m) / cell_size_m)
    row = rows - 1 - math.floor((y_m - origin_y_m) / cell_size_m)
    if row < 0 or row >= rows or col < 0 or col >= cols:
        return 0.0
    cell = row * cols + col
    if cell_blocked[cell]:
        return 0.0
    best = min(horizon_m, below_m)
    if cell_floor_m[cell] >= best:
        return best
    half = 0.5 * cell_size_m
    best_sq = best * best
    for j in range(candidate_start[cell], candidate_start[cell + 1]):
        dx = abs(x_m - candidate_x_m[j]) - half
        dy = abs(y_m - candidate_y_m[j]) - half
        dx = dx if dx > 0.0 else 0.0
        dy = dy if dy > 0.0 else 0.0
        d_sq = dx * dx + dy * dy
        if d_sq < best_sq:
            best_sq = d_sq
    return math.sqrt(best_sq)


def field_clearance_m(field: ClearanceField, x_m: float, y_m: float) -> float:
    """:func:`static_clearance_m` of one point of ``field``, for callers and tests."""
    return static_clearance_m(
        x_m,
        y_m,
        field.origin_xy_m[0],
        field.origin_xy_m[1],
        field.cell_size_m,
        field.rows,
        field.cols,
        field.horizon_m,
        field.cell_blocked,
        field.cell_floor_m,
        field.candidate_start,
        field.candidate_x_m,
        field.candidate_y_m,
        math.inf,
    )


@njit(cache=True, inline="always")
def moving_clearance_m(
    x_m: float,
    y_m: float,
    t_s: float,
    moving: np.ndarray,
    below_m: float = math.inf,
    growth_horizon_s: float = 0.0,
) -> float:
    """min(below_m, distance from (x, y) to the nearest moving obstacle predicted to time t).

    The obstacle is at its constant-velocity position, grown by its speed ×
    min(t, ``growth_horizon_s``) (a disc's radius; a square's distance, as a
    rounded square).  Obstacles that cannot come closer than ``below_m`` are
    discarded on squared distances, without a square root.
    """
    best = below_m
    grow_s = t_s if t_s < growth_horizon_s else growth_horizon_s
    for i in range(moving.shape[0]):
        if t_s > moving[i, 6]:
            continue  # past the time its prediction holds
        dx = x_m - (moving[i, 0] + moving[i, 2] * t_s)
        dy = y_m - (moving[i, 1] + moving[i, 3] * t_s)
        size = moving[i, 5]
        grow = 0.0
        if grow_s > 0.0:
            grow = math.sqrt(moving[i, 2] * moving[i, 2] + moving[i, 3] * moving[i, 3]) * grow_s
        if moving[i, 4] == MOVING_SHAPE_DISC:
            reach = best + size + grow
            d_sq = dx * dx + dy * dy
            if d_sq < reach * reach:
                d = math.sqrt(d_sq) - size - grow
                best = d if d > 0.0 else 0.0
        else:
            ex = abs(dx) - size
            ey = abs(dy) - size
            ex = ex if ex > 0.0 else 0.0
            ey = ey if ey > 0.0 else 0.0
            d_sq = ex * ex + ey * ey
            reach = best + grow
            if d_sq < reach * reach:
                d = math.sqrt(d_sq) - grow
                best = d if d > 0.0 else 0.0
    return best


@njit(cache=True)
def _rollout_kernel(
    x0_m: float,
    y0_m: float,
    theta0_rad: float,
    v_mps: np.ndarray,
    w_rps: np.ndarray,
    step_s: float,
    n_steps: int,
    origin_x_m: float,
    origin_y_m: float,
    cell_size_m: float,
    rows: int,
    cols: int,
    horizon_m: float,
    cell_blocked: np.ndarray,
    cell_floor_m: np.ndarray,
    candidate_start: np.ndarray,
    candidate_x_m: np.ndarray,
    candidate_y_m: np.ndarray,
    moving: np.ndarray,
    collision_distance_m: float,
    growth_horizon_s: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    n = v_mps.shape[0]
    end_x = np.empty(n)
    end_y = np.empty(n)
    end_theta = np.empty(n)
    min_clearance = np.empty(n)
    free_arc = np.empty(n)
    collided = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        v = v_mps[i]
        w = w_rps[i]
        turn = w * step_s
        chord = v * step_s
        if abs(w) >= STRAIGHT_YAW_RATE_RPS:
            chord *= math.sin(0.5 * turn) / (0.5 * turn)
        ux = math.cos(theta0_rad + 0.5 * turn)
        uy = math.sin(theta0_rad + 0.5 * turn)
        rot_c = math.cos(turn)
        rot_s = math.sin(turn)
        x = x0_m
        y = y0_m
        lowest = horizon_m
        arc = math.inf
        hit = False
        for k in range(1, n_steps + 1):
            x += chord * ux
            y += chord * uy
            ux, uy = ux * rot_c - uy * rot_s, ux * rot_s + uy * rot_c
            if hit:
                continue
            # min(this pose's clearance, lowest so far): both queries only look
            # for something closer than ``lowest``, which is all that matters
            # for the running minimum and (lowest > collision distance) for a hit.
            lowest = static_clearance_m(
                x,
                y,
                origin_x_m,
                origin_y_m,
                cell_size_m,
                rows,
                cols,
                horizon_m,
                cell_blocked,
                cell_floor_m,
                candidate_start,
                candidate_x_m,
                candidate_y_m,
                lowest,
            )
            lowest = moving_clearance_m(x, y, k * step_s, moving, lowest, growth_horizon_s)
            if lowest <= collision_distance_m:
                hit = True
                arc = abs(v) * (k - 1) * step_s
        end_x[i] = x
        end_y[i] = y
        end_theta[i] = theta0_rad + n_steps * turn
        min_clearance[i] = lowest
        free_arc[i] = arc
        collided[i] = hit
    return end_x, end_y, end_theta, min_clearance, free_arc, collided


def rollout(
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
    """Roll out every (v[i], w[i]) for ``n_steps`` steps of ``step_s`` (numba kernel).

    ``growth_horizon_s`` grows each moving obstacle by its speed × min(t, H)."""
    results = _rollout_kernel(
        float(x0_m),
        float(y0_m),
        float(theta0_rad),
        np.ascontiguousarray(v_mps, dtype=np.float64),
        np.ascontiguousarray(w_rps, dtype=np.float64),
        float(step_s),
        int(n_steps),
        field.origin_xy_m[0],
        field.origin_xy_m[1],
        field.cell_size_m,
        field.rows,
        field.cols,
        field.horizon_m,
        field.cell_blocked,
        field.cell_floor_m,
        field.candidate_start,
        field.candidate_x_m,
        field.candidate_y_m,
        np.ascontiguousarray(moving, dtype=np.float64).reshape(-1, MOVING_COLUMNS),
        float(collision_distance_m),
        float(growth_horizon_s),
    )
    return Rollout(*results)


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
    for x, y, vx, vy, shape, size, until_s in moving.tolist():
        if t_s > until_s:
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


def arc_poses(
    x0_m: float,
    y0_m: float,
    theta0_rad: float,
    v_mps: float,
    w_rps: float,
    step_s: float,
    n_steps: int,
) -> np.ndarray:
    """The (n_steps + 1, 3) poses (x, y, θ) of one constant-(v, w) trajectory, for display."""
    turn = w_rps * step_s
    sinc = 1.0 if abs(w_rps) < STRAIGHT_YAW_RATE_RPS else math.sin(turn / 2) / (turn / 2)
    k = np.arange(n_steps + 1, dtype=np.float64)
    heading_mid = theta0_rad + (k[1:] - 0.5) * turn
    poses = np.empty((n_steps + 1, 3))
    poses[:, 0] = x0_m + np.concatenate(([0.0], np.cumsum(np.cos(heading_mid)))) * (
        v_mps * step_s * sinc
    )
    poses[:, 1] = y0_m + np.concatenate(([0.0], np.cumsum(np.sin(heading_mid)))) * (
        v_mps * step_s * sinc
    )
    poses[:, 2] = theta0_rad + k * turn
    return poses


def pose_clearance_m(
    field: ClearanceField, moving: np.ndarray, x_m: float, y_m: float, t_s: float = 0.0
) -> float:
    """Clearance of one point at time t: known blocked squares and predicted moving obstacles."""
    packed = np.ascontiguousarray(moving, dtype=np.float64).reshape(-1, MOVING_COLUMNS)
    static = field_clearance_m(field, float(x_m), float(y_m))
    return moving_clearance_m(float(x_m), float(y_m), float(t_s), packed, static)


@njit(cache=True, inline="always")
def ramp_step(value: float, target: float, up_step: float, down_step: float) -> float:
    """``value`` one step toward ``target`` (``up_step`` away from zero, else ``down_step``)."""
    step = up_step if abs(target) > abs(value) else down_step
    if abs(target - value) <= step:
        return target
    return value + math.copysign(step, target - value)


@njit(cache=True)
def _contact_time_kernel(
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
    origin_x_m: float,
    origin_y_m: float,
    cell_size_m: float,
    rows: int,
    cols: int,
    horizon_m: float,
    cell_blocked: np.ndarray,
    cell_floor_m: np.ndarray,
    candidate_start: np.ndarray,
    candidate_x_m: np.ndarray,
    candidate_y_m: np.ndarray,
    moving: np.ndarray,
    collision_distance_m: float,
    growth_horizon_s: float,
    ramp: bool,
    start_v_mps: float,
    start_w_rps: float,
    accel_mps2: float,
) -> np.ndarray:
    n = v_mps.shape[0]
    contact = np.full(n, math.inf)
    for i in range(n):
        static = math.inf
        v = start_v_mps if ramp else v_mps[i]
        w = start_w_rps if ramp else w_rps[i]
        x = x0_m
        y = y0_m
        theta = theta0_rad
        for k in range(1, total_steps + 1):
            if k > hold_steps:  # braking: both speeds toward zero at their decelerations
                v = v - decel_mps2 * step_s if v > decel_mps2 * step_s else 0.0
                if abs(w) > yaw_decel_rps2 * step_s:
                    w = w - math.copysign(yaw_decel_rps2 * step_s, w)
                else:
                    w = 0.0
            elif ramp:  # toward the held command at the acceleration limits
                v = ramp_step(v, v_mps[i], accel_mps2 * step_s, decel_mps2 * step_s)
                w = ramp_step(w, w_rps[i], yaw_decel_rps2 * step_s, yaw_decel_rps2 * step_s)
            standing = v == 0.0 and w == 0.0
            if not standing or k == 1:
                turn = w * step_s
                chord = v * step_s
                if abs(w) >= STRAIGHT_YAW_RATE_RPS:
                    chord *= math.sin(0.5 * turn) / (0.5 * turn)
                x += chord * math.cos(theta + 0.5 * turn)
                y += chord * math.sin(theta + 0.5 * turn)
                theta += turn
                static = static_clearance_m(
                    x, y, origin_x_m, origin_y_m, cell_size_m, rows, cols, horizon_m,
                    cell_blocked, cell_floor_m, candidate_start, candidate_x_m, candidate_y_m,
                    horizon_m,
                )  # fmt: skip
            # standing still: the pose, so the static clearance, stays what it was
            clearance = moving_clearance_m(x, y, k * step_s, moving, static, growth_horizon_s)
            if clearance <= collision_distance_m:
                contact[i] = k * step_s
                break
    return contact


def contact_times_s(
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
    """First contact time of each sample's *braking plan*, inf when it never touches.

    The plan holds (v[i], w[i]) for ``hold_steps`` rollout steps, then brakes
    both speeds to zero at their decelerations and stands still, up to
    ``total_steps`` steps; every pose is checked against the known map and
    the moving obstacles (constant velocity, grown as in :func:`rollout`).
    This is the passive-safety test of the DWA (see
    :data:`services.local_planner.config.REST_THREAT_HORIZON_S`): a command
    is safe only if, should the robot brake right after it, nothing known
    runs into it while it stops and stands.

    With ``start_vw`` the plan starts at that velocity and *ramps* toward
    (v[i], w[i]) while it holds (``accel_mps2`` up, the decelerations down,
    ``yaw_decel_rps2`` both ways): an escape that first has to speed up, which
    no sample of the dynamic window can express.
    """
    ramp = start_vw is not None
    start_v, start_w = start_vw if start_vw is not None else (0.0, 0.0)
    return _contact_time_kernel(
        float(x0_m), float(y0_m), float(theta0_rad),
        np.ascontiguousarray(v_mps, dtype=np.float64),
        np.ascontiguousarray(w_rps, dtype=np.float64),
        float(step_s), int(hold_steps), int(total_steps),
        float(decel_mps2), float(yaw_decel_rps2),
        field.origin_xy_m[0], field.origin_xy_m[1], field.cell_size_m,
        field.rows, field.cols, field.horizon_m,
        field.cell_blocked, field.cell_floor_m, field.candidate_start,
        field.candidate_x_m, field.candidate_y_m,
        np.ascontiguousarray(moving, dtype=np.float64).reshape(-1, MOVING_COLUMNS),
        float(collision_distance_m), float(growth_horizon_s),
        ramp, float(start_v), float(start_w), float(accel_mps2),
    )  # fmt: skip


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
