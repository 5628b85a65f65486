"""Addition: the moving-way term, how far each trajectory ends off a moving obstacle's way."""

from __future__ import annotations

import numpy as np

from services.local_planner.config import MovingWayConfig
from services.local_planner.critics.base import ScoringCritic, TrajectoryBatch


def moving_way_critic(
    end_x_m: np.ndarray,
    end_y_m: np.ndarray,
    moving: np.ndarray,
    window_s: float,
    horizon_s: float,
    cap_m: float,
) -> np.ndarray:
    """Distance from each trajectory end to the way a moving obstacle will sweep.

    The way of each packed obstacle (x, y, vx, vy, shape, size) is the segment
    of its line of motion ahead of it that it covers within
    ``window_s + horizon_s``.  The score is the distance to that segment less
    the obstacle's size (squares by their circumscribed disc), capped at
    ``cap_m``: higher is better (off the obstacle's way).  Beyond the paper
    (see :class:`services.local_planner.config.MovingWayConfig`).

    Decision: only the way *ahead*.  Counting the way behind too (an obstacle
    on a back-and-forth route comes back) kept the traditional DWA waiting at
    the edge of the square's lane on the 20×20 map until it gave up in 5 of 30
    phases, since the lane is never clear both ways; crossing behind an
    obstacle is left to the passive-safety test, which sees a reversal the
    period it happens.
    """
    gap_m = np.full(end_x_m.shape[0], cap_m)
    for x, y, vx, vy, shape, size, *_ in np.asarray(moving).reshape(len(moving), -1):
        radius = size if shape == 0.0 else size * np.sqrt(2.0)
        reach_s = window_s + horizon_s
        ax, ay = x, y
        dx, dy = vx * reach_s, vy * reach_s
        length_sq = dx * dx + dy * dy
        if length_sq <= 0.0:
            continue  # a standing obstacle has no way; the clearance term sees it
        t = np.clip(((end_x_m - ax) * dx + (end_y_m - ay) * dy) / length_sq, 0.0, 1.0)
        gap = np.hypot(end_x_m - (ax + t * dx), end_y_m - (ay + t * dy)) - radius
        np.minimum(gap_m, gap, out=gap_m)
    return gap_m


def moving_ways(moving: np.ndarray) -> np.ndarray:
    """The packed rows whose way the term measures: those that hold from now (a route's
    later legs are not a way from now)."""
    return np.asarray(moving[moving[:, 7] == 0.0])


class MovingWayCritic(ScoringCritic):
    """The moving-way term (weight c6); silent (None) when no moving obstacle matters."""

    name = "moving_way"

    def __init__(self, config: MovingWayConfig, prediction_window_s: float) -> None:
        super().__init__()
        self.weight = config.weight
        self.cap_m = config.cap_m
        self.horizon_s = config.horizon_s
        self.window_s = prediction_window_s

    def score(self, batch: TrajectoryBatch) -> np.ndarray | None:
        moving = moving_ways(self.context().moving)
        if moving.shape[0] == 0:
            return None
        return moving_way_critic(
            batch.end_x_m, batch.end_y_m, moving, self.window_s, self.horizon_s, self.cap_m
        )
