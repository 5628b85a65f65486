"""The plain numpy way to turn an announced trajectory into moving rows (issue 11): the
reference :mod:`.peer_rows`'s kernel is tested against, value for value.

Rows are packed as :data:`~services.local_planner.kernels.MOVING_COLUMNS` says; an
announcement is its robot's route, leg by leg from now, then on at the last leg's
velocity, and that route braked now (``brake_legs`` legs, then standing).
"""

from __future__ import annotations

import math

import numpy as np

from services.local_planner.kernels import MOVING_COLUMNS, MOVING_SHAPE_DISC


def leg_rows(times_s: np.ndarray, xy: np.ndarray, size_m: float, hold_last: bool) -> np.ndarray:
    """Rows for the polyline ``xy`` (n, 2) passed at ``times_s``: leg i holds from
    ``times_s[i]`` to ``times_s[i + 1]``; after the last point it goes on at the last leg's
    velocity (``hold_last`` False) or stands there (True)."""
    t0, t1 = times_s[:-1], times_s[1:]
    legs = t1 > t0
    t0, t1 = t0[legs], t1[legs]
    start, end = xy[:-1][legs], xy[1:][legs]
    v = (end - start) / (t1 - t0)[:, None]
    rows = np.empty((len(t0) + 1, MOVING_COLUMNS))
    rows[:-1, 0:2] = start - v * t0[:, None]
    rows[:-1, 2:4] = v
    rows[:-1, 6] = t1
    rows[:-1, 7] = np.maximum(t0, 0.0)
    last_t = max(float(times_s[-1]), 0.0)
    last_v = np.zeros(2) if hold_last or not len(t0) else v[-1]
    rows[-1, 0:2] = xy[-1] - last_v * last_t
    rows[-1, 2:4] = last_v
    rows[-1, 6] = math.inf
    rows[-1, 7] = last_t
    rows[:, 4] = MOVING_SHAPE_DISC
    rows[:, 5] = size_m
    return rows


def along(xy: np.ndarray, distances_m: np.ndarray) -> np.ndarray:
    """The points at ``distances_m`` along the polyline ``xy`` (clamped to its ends)."""
    seg = np.hypot(np.diff(xy[:, 0]), np.diff(xy[:, 1]))
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] <= 0.0:
        return np.repeat(xy[:1], len(distances_m), axis=0)
    d = np.clip(distances_m, 0.0, cum[-1])
    return np.column_stack([np.interp(d, cum, xy[:, 0]), np.interp(d, cum, xy[:, 1])])


def announced_rows_reference(
    poses: np.ndarray,
    stamp_s: float,
    step_s: float,
    now_s: float,
    size_m: float,
    decel_mps2: float,
    brake_legs: int,
) -> np.ndarray:
    """The rows predicting the robot that announced ``poses`` (n, 3), ``step_s`` apart
    from ``stamp_s``, from ``now_s``: its route, and its route braked now."""
    times = stamp_s + step_s * np.arange(len(poses)) - now_s
    xy = poses[:, :2]
    ahead = times > 0.0
    if not ahead.any():  # the whole announcement is past: where it ended, at rest
        return leg_rows(np.zeros(1), xy[-1:], size_m, True)
    first = int(np.argmax(ahead))
    start = xy[0]  # stamped after now (a clock slightly ahead): it stands there until then
    if first > 0:  # where it is now, between two announced poses
        t0, t1 = times[first - 1], times[first]
        start = xy[first - 1] + (-t0 / (t1 - t0)) * (xy[first] - xy[first - 1])
    route_xy = np.vstack([start, xy[first:]])
    route_t = np.concatenate([[0.0], times[first:]])
    rows = leg_rows(route_t, route_xy, size_m, False)
    speed = float(np.hypot(*(route_xy[1] - route_xy[0])) / route_t[1])  # route_t[1] > 0
    if speed > 1e-6 and decel_mps2 > 0.0:
        stop_s = speed / decel_mps2
        brake_t = np.linspace(0.0, stop_s, brake_legs + 1)
        brake_d = speed * brake_t - 0.5 * decel_mps2 * brake_t**2
        rows = np.vstack([rows, leg_rows(brake_t, along(route_xy, brake_d), size_m, True)])
    return rows


__all__ = ["along", "announced_rows_reference", "leg_rows"]
