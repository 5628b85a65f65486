"""An announced trajectory as moving rows for the DWA, compiled (issue 11).

A fleet robot predicts each peer near it from the peer's latest announcement, every tick:
its route leg by leg from now (then on at the last leg's velocity) and that route braked
now at the fleet's deceleration (``brake_legs`` legs, then standing); see
:mod:`.behaviours.cooperation`.  :func:`announced_rows_kernel` computes what
:func:`~.peer_rows_reference.announced_rows_reference` does with numpy, the same
operations in the same order, so the rows are equal to the bit (a test); in one process
hosting a 32-robot fleet the numpy way took about a tenth of the planners' time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from services.local_planner.kernels import MOVING_COLUMNS, MOVING_SHAPE_DISC


@njit(cache=True, nogil=True)
def _put_legs(
    rows: np.ndarray,
    at: int,
    times_s: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    hold_last: bool,
) -> int:
    """The rows of the polyline (``xs``, ``ys``) passed at ``times_s`` from row ``at``
    (leg i holds from ``times_s[i]`` to ``times_s[i + 1]``; a leg of no duration has no
    row), then the one after its last point; the next free row."""
    n = times_s.size
    last_vx = last_vy = 0.0
    legs = 0
    for i in range(n - 1):
        t0, t1 = times_s[i], times_s[i + 1]
        if t1 > t0:
            vx = (xs[i + 1] - xs[i]) / (t1 - t0)
            vy = (ys[i + 1] - ys[i]) / (t1 - t0)
            rows[at, 0] = xs[i] - vx * t0
            rows[at, 1] = ys[i] - vy * t0
            rows[at, 2] = vx
            rows[at, 3] = vy
            rows[at, 6] = t1
            rows[at, 7] = max(t0, 0.0)
            last_vx, last_vy = vx, vy
            legs += 1
            at += 1
    if hold_last or legs == 0:
        last_vx = last_vy = 0.0
    last_t = max(times_s[n - 1], 0.0)
    rows[at, 0] = xs[n - 1] - last_vx * last_t
    rows[at, 1] = ys[n - 1] - last_vy * last_t
    rows[at, 2] = last_vx
    rows[at, 3] = last_vy
    rows[at, 6] = math.inf
    rows[at, 7] = last_t
    return at + 1


@njit(cache=True, nogil=True)
def _interp(d: float, cum: np.ndarray, values: np.ndarray) -> float:
    """``np.interp(d, cum, values)`` for ``d`` within [cum[0], cum[-1]], its arithmetic."""
    n = cum.size
    j = 0
    while j + 1 < n and d >= cum[j + 1]:
        j += 1  # the last knot at or before d
    if j == n - 1 or cum[j] == d:
        return float(values[j])
    slope = (values[j + 1] - values[j]) / (cum[j + 1] - cum[j])
    value = slope * (d - cum[j]) + values[j]
    if math.isnan(value):
        value = slope * (d - cum[j + 1]) + values[j + 1]
        if math.isnan(value) and values[j] == values[j + 1]:
            value = values[j]
    return float(value)


@njit(cache=True, nogil=True)
def announced_rows_kernel(
    poses: np.ndarray,
    stamp_s: float,
    step_s: float,
    now_s: float,
    size_m: float,
    decel_mps2: float,
    brake_legs: int,
) -> np.ndarray:
    """The rows (k, MOVING_COLUMNS) predicting the robot that announced ``poses`` (n, 3),
    ``step_s`` apart from ``stamp_s``, from ``now_s``."""
    n = poses.shape[0]
    rows = np.empty((n + brake_legs + 3, MOVING_COLUMNS))
    times = np.empty(n)
    for i in range(n):
        times[i] = stamp_s + step_s * float(i) - now_s
    first = -1
    for i in range(n):
        if times[i] > 0.0:
            first = i
            break
    if first < 0:  # the whole announcement is past: where it ended, at rest
        end = _put_legs(rows, 0, np.zeros(1), poses[n - 1 :, 0].copy(),
                        poses[n - 1 :, 1].copy(), True)  # fmt: skip
    else:
        m = n - first + 1
        route_t, route_x, route_y = np.empty(m), np.empty(m), np.empty(m)
        route_t[0], route_x[0], route_y[0] = 0.0, poses[0, 0], poses[0, 1]
        if first > 0:  # where it is now, between two announced poses
            t0, t1 = times[first - 1], times[first]
            fraction = -t0 / (t1 - t0)
            route_x[0] = poses[first - 1, 0] + fraction * (poses[first, 0] - poses[first - 1, 0])
            route_y[0] = poses[first - 1, 1] + fraction * (poses[first, 1] - poses[first - 1, 1])
        for k in range(1, m):
            route_t[k] = times[first + k - 1]
            route_x[k] = poses[first + k - 1, 0]
            route_y[k] = poses[first + k - 1, 1]
        end = _put_legs(rows, 0, route_t, route_x, route_y, False)
        speed = math.hypot(route_x[1] - route_x[0], route_y[1] - route_y[0]) / route_t[1]
        if speed > 1e-6 and decel_mps2 > 0.0:
            end = _put_braked(rows, end, route_x, route_y, speed, decel_mps2, brake_legs)
    rows = rows[:end]
    rows[:, 4] = MOVING_SHAPE_DISC
    rows[:, 5] = size_m
    return rows


@njit(cache=True, nogil=True)
def _put_braked(
    rows: np.ndarray,
    at: int,
    route_x: np.ndarray,
    route_y: np.ndarray,
    speed: float,
    decel_mps2: float,
    brake_legs: int,
) -> int:
    """The rows of the route braked now: ``brake_legs`` legs along it, then standing."""
    m = route_x.size
    cum = np.empty(m)
    cum[0] = 0.0
    for k in range(1, m):
        cum[k] = cum[k - 1] + math.hypot(route_x[k] - route_x[k - 1], route_y[k] - route_y[k - 1])
    stop_s = speed / decel_mps2
    legs = brake_legs + 1
    brake_t, brake_x, brake_y = np.empty(legs), np.empty(legs), np.empty(legs)
    step = stop_s / brake_legs  # np.linspace(0, stop_s, legs): i * step, the last stop_s
    half_decel = 0.5 * decel_mps2
    for i in range(legs):
        t = float(i) * step if i < brake_legs else stop_s
        brake_t[i] = t
        d = speed * t - half_decel * (t * t)
        if cum[m - 1] <= 0.0:
            brake_x[i], brake_y[i] = route_x[0], route_y[0]
        else:
            d = min(max(d, 0.0), cum[m - 1])
            brake_x[i] = _interp(d, cum, route_x)
            brake_y[i] = _interp(d, cum, route_y)
    return _put_legs(rows, at, brake_t, brake_x, brake_y, True)


def announced_rows(
    poses: Sequence[tuple[float, float, float]] | np.ndarray,
    stamp_s: float,
    step_s: float,
    now_s: float,
    size_m: float,
    decel_mps2: float,
    brake_legs: int = 4,
) -> np.ndarray:
    """:func:`announced_rows_kernel` of an announcement's poses (the message's tuples)."""
    array = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    return announced_rows_kernel(array, stamp_s, step_s, now_s, size_m, decel_mps2, brake_legs)


def warm_up() -> None:
    """Compile (or load) the kernel before a planner says it is ready."""
    poses = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0]])
    announced_rows_kernel(poses, 0.0, 0.1, 0.05, 0.2, 0.5, 4)


__all__ = ["announced_rows", "announced_rows_kernel", "warm_up"]
