"""The numba kernels of the local planner's hot path: clearance queries, rollout, braking plans.

Every jitted function that another inlines lives in this one file: numba's
on-disk cache (``cache=True``) only notices edits to the file of the cached
function, so a kernel and the helpers it inlines must change together.  The
Python API around them (argument packing, result types) is
:mod:`services.local_planner.rollout`; the plain-Python twins that tests
compare them with are :mod:`services.local_planner.rollout_reference`.  The kernels
called from Python release the GIL (``nogil``, as do those of the fused scoring, the
distance field and the peer rows): while one robot of a process hosting several steps,
the Zenoh callbacks queuing the others' messages run beside it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

STRAIGHT_YAW_RATE_RPS = 1e-9
"""Below this |w| a rollout step is a straight line."""

MOVING_SHAPE_DISC = 0.0
MOVING_SHAPE_SQUARE = 1.0
MOVING_COLUMNS = 8
"""Packed moving obstacles: one row per obstacle (or piece of a predicted route), columns
x, y, vx, vy, shape code, size, and the times (s from now) from and up to which the
prediction holds (columns 7 and 6): 0 and inf for a sensed obstacle; finite for a
hypothesis such as "it turns back now" (see ``DWAPlanner``) or for one leg of another
robot's announced trajectory (its x, y are where that leg's line is at time 0)."""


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
    for i in range(moving.shape[0]):
        if t_s > moving[i, 6] or t_s < moving[i, 7]:
            continue  # outside the times its prediction holds
        best = row_clearance_m(x_m, y_m, t_s, moving, i, best, growth_horizon_s)
    return best


@njit(cache=True, inline="always")
def row_clearance_m(
    x_m: float,
    y_m: float,
    t_s: float,
    moving: np.ndarray,
    i: int,
    best: float,
    growth_horizon_s: float,
) -> float:
    """min(best, distance from (x, y) to row ``i`` at time t): one obstacle of
    :func:`moving_clearance_m`, whatever the times its prediction holds."""
    dx = x_m - (moving[i, 0] + moving[i, 2] * t_s)
    dy = y_m - (moving[i, 1] + moving[i, 3] * t_s)
    size = moving[i, 5]
    grow = 0.0
    grow_s = t_s if t_s < growth_horizon_s else growth_horizon_s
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


@njit(cache=True, nogil=True)
def rows_by_step(moving: np.ndarray, step_s: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """For each step k ≤ ``n_steps``, the rows whose prediction holds at ``k * step_s``:
    ``index[start[k]:start[k + 1]]`` (CSR).  A rollout asks every pose of every sample
    against the rows of its time only: an announced route is many legs of which one
    holds at a time, so most rows are skipped once per call, not once per pose."""
    n = moving.shape[0]
    start = np.zeros(n_steps + 2, dtype=np.int64)
    index = np.empty((n_steps + 1) * n, dtype=np.int64)
    used = 0
    for k in range(n_steps + 1):
        t_s = k * step_s
        for i in range(n):
            if not (t_s > moving[i, 6] or t_s < moving[i, 7]):
                index[used] = i
                used += 1
        start[k + 1] = used
    index = index[:used]
    return start, index


@njit(cache=True, inline="always")
def step_clearance_m(
    x_m: float,
    y_m: float,
    k: int,
    step_s: float,
    moving: np.ndarray,
    start: np.ndarray,
    index: np.ndarray,
    below_m: float,
    growth_horizon_s: float,
) -> float:
    """:func:`moving_clearance_m` at step ``k`` (time ``k * step_s``) over the rows that
    hold then (:func:`rows_by_step`): the same value, fewer rows looked at."""
    best = below_m
    t_s = k * step_s
    for j in range(start[k], start[k + 1]):
        best = row_clearance_m(x_m, y_m, t_s, moving, index[j], best, growth_horizon_s)
    return best


@njit(cache=True, inline="always")
def held_arc_step(
    v_mps: float, w_rps: float, theta0_rad: float, step_s: float
) -> tuple[float, float, float, float, float]:
    """One step of a held (v, w) as the rollout moves it: (chord, ux, uy, cos, sin of the
    turn); pose k+1 = pose k + chord·(ux, uy), then (ux, uy) turns.  Both kernels use it,
    so a held sample's poses in the contact kernel are the rollout's to the bit."""
    turn = w_rps * step_s
    chord = v_mps * step_s
    if abs(w_rps) >= STRAIGHT_YAW_RATE_RPS:
        chord *= math.sin(0.5 * turn) / (0.5 * turn)
    return (chord, math.cos(theta0_rad + 0.5 * turn), math.sin(theta0_rad + 0.5 * turn),
            math.cos(turn), math.sin(turn))  # fmt: skip


@njit(cache=True, nogil=True)
def rollout_kernel(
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
    start, index = rows_by_step(moving, step_s, n_steps)
    for i in range(n):
        v = v_mps[i]
        turn = w_rps[i] * step_s
        chord, ux, uy, rot_c, rot_s = held_arc_step(v, w_rps[i], theta0_rad, step_s)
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
            lowest = step_clearance_m(
                x, y, k, step_s, moving, start, index, lowest, growth_horizon_s
            )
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


@njit(cache=True, inline="always")
def ramp_step(value: float, target: float, up_step: float, down_step: float) -> float:
    """``value`` one step toward ``target`` (``up_step`` away from zero, else ``down_step``)."""
    step = up_step if abs(target) > abs(value) else down_step
    if abs(target - value) <= step:
        return target
    return value + math.copysign(step, target - value)


@njit(cache=True, nogil=True)
def contact_time_kernel(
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
    static_clear_steps: int,
) -> np.ndarray:
    n = v_mps.shape[0]
    contact = np.full(n, math.inf)
    start, index = rows_by_step(moving, step_s, total_steps)
    # Only "within the collision distance or not" matters here: rows farther than a hair
    # beyond it are discarded on squared distances (the same decisions, fewer roots).
    contact_below_m = collision_distance_m + 1e-9
    for i in range(n):
        static = math.inf
        v = start_v_mps if ramp else v_mps[i]
        w = start_w_rps if ramp else w_rps[i]
        x = x0_m
        y = y0_m
        theta = theta0_rad
        # A held sample moves by the rollout kernel's own recurrence, so its poses are the
        # rollout's to the bit and a caller may vouch for their static clearance.
        held_turn = w * step_s
        held_chord, ux, uy, rot_c, rot_s = held_arc_step(v, w, theta0_rad, step_s)
        for k in range(1, total_steps + 1):
            if not ramp and k <= hold_steps:
                x += held_chord * ux
                y += held_chord * uy
                ux, uy = ux * rot_c - uy * rot_s, ux * rot_s + uy * rot_c
                theta = theta0_rad + k * held_turn
                check_static = k > static_clear_steps and (held_chord != 0.0 or k == 1)
            else:
                if k > hold_steps:  # braking: both speeds toward zero at their decelerations
                    v = v - decel_mps2 * step_s if v > decel_mps2 * step_s else 0.0
                    if abs(w) > yaw_decel_rps2 * step_s:
                        w = w - math.copysign(yaw_decel_rps2 * step_s, w)
                    else:
                        w = 0.0
                else:  # ramping toward the held command at the acceleration limits
                    v = ramp_step(v, v_mps[i], accel_mps2 * step_s, decel_mps2 * step_s)
                    w = ramp_step(w, w_rps[i], yaw_decel_rps2 * step_s, yaw_decel_rps2 * step_s)
                check_static = not (v == 0.0 and w == 0.0) or k == 1
                if check_static:
                    turn = w * step_s
                    chord = v * step_s
                    if abs(w) >= STRAIGHT_YAW_RATE_RPS:
                        chord *= math.sin(0.5 * turn) / (0.5 * turn)
                    x += chord * math.cos(theta + 0.5 * turn)
                    y += chord * math.sin(theta + 0.5 * turn)
                    theta += turn
            if check_static:
                static = static_clearance_m(
                    x, y, origin_x_m, origin_y_m, cell_size_m, rows, cols, horizon_m,
                    cell_blocked, cell_floor_m, candidate_start, candidate_x_m, candidate_y_m,
                    contact_below_m,
                )  # fmt: skip
            # not checked (standing still, or vouched for): the static clearance stays what it was
            below = static if static < contact_below_m else contact_below_m
            clearance = step_clearance_m(
                x, y, k, step_s, moving, start, index, below, growth_horizon_s
            )
            if clearance <= collision_distance_m:
                contact[i] = k * step_s
                break
    return contact
