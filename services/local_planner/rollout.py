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
  (:func:`~services.local_planner.kernels.static_clearance_m` on a field from
  :mod:`services.local_planner.distance_field`), and
* the distance to each moving obstacle predicted at its observed constant
  velocity to t_k: a disc, max(|p − c| − r, 0); an axis-aligned square,
  point-to-box distance (0 inside); with a growth horizon H > 0 the obstacle
  is also grown by its speed × min(t_k, H) (it may turn or reverse: see
  ``collision.prediction_growth_horizon_s`` of
  :class:`services.local_planner.config.PlannerConfig`).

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

from common.obstacles import MovingObstacleEstimate
from services.local_planner.distance_field import ClearanceField
from services.local_planner.kernels import (
    MOVING_COLUMNS,
    MOVING_SHAPE_DISC,
    MOVING_SHAPE_SQUARE,
    STRAIGHT_YAW_RATE_RPS,
    contact_time_kernel,
    moving_clearance_m,
    ramp_step,
    rollout_kernel,
    static_clearance_m,
)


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
    """Moving obstacles as a C-contiguous (n, 8) float array (see :data:`MOVING_COLUMNS`)."""
    packed = np.empty((len(moving), MOVING_COLUMNS), dtype=np.float64)
    for i, obstacle in enumerate(moving):
        shape = MOVING_SHAPE_DISC if obstacle.shape == "disc" else MOVING_SHAPE_SQUARE
        packed[i] = (
            obstacle.x, obstacle.y, obstacle.vx, obstacle.vy, shape, obstacle.size_m, math.inf,
            0.0,
        )  # fmt: skip
    return packed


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
    results = rollout_kernel(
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
    static_clear_steps: int = 0,
) -> np.ndarray:
    """First contact time of each sample's *braking plan*, inf when it never touches.

    The plan holds (v[i], w[i]) for ``hold_steps`` rollout steps, then brakes
    both speeds to zero at their decelerations and stands still, up to
    ``total_steps`` steps; every pose is checked against the known map and
    the moving obstacles (constant velocity, grown as in :func:`rollout`).
    This is the passive-safety test of the DWA (see
    :mod:`services.local_planner.braking_plans`): a command
    is safe only if, should the robot brake right after it, nothing known
    runs into it while it stops and stands.

    With ``start_vw`` the plan starts at that velocity and *ramps* toward
    (v[i], w[i]) while it holds (``accel_mps2`` up, the decelerations down,
    ``yaw_decel_rps2`` both ways): an escape that first has to speed up, which
    no sample of the dynamic window can express.

    ``static_clear_steps`` is the caller's word that the first that many held poses
    are clear of the known map: :func:`rollout` of the same samples, field and
    collision distance found no contact up to that step (its poses are these to the
    bit).  Their static queries are skipped; the moving obstacles are still asked.
    Ignored while ramping.
    """
    ramp = start_vw is not None
    start_v, start_w = start_vw if start_vw is not None else (0.0, 0.0)
    return contact_time_kernel(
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
        ramp, float(start_v), float(start_w), float(accel_mps2), int(static_clear_steps),
    )  # fmt: skip


__all__ = [
    "MOVING_COLUMNS",
    "MOVING_SHAPE_DISC",
    "MOVING_SHAPE_SQUARE",
    "STRAIGHT_YAW_RATE_RPS",
    "Rollout",
    "RolloutFn",
    "arc_poses",
    "contact_times_s",
    "field_clearance_m",
    "moving_clearance_m",
    "pack_moving",
    "pose_clearance_m",
    "ramp_step",
    "rollout",
    "static_clearance_m",
]


def __getattr__(name: str) -> object:
    """The plain-Python references, still importable from here (see :mod:`.rollout_reference`)."""
    if name in ("rollout_reference", "contact_times_reference"):
        from services.local_planner import rollout_reference

        return getattr(rollout_reference, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
