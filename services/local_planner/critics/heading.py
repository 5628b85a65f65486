"""φ, the heading term of Eq 4.3: how squarely a trajectory ends facing its target."""

from __future__ import annotations

import numpy as np

from services.local_planner.config import HeadingConfig
from services.local_planner.critics.base import ScoringCritic, TrajectoryBatch


def heading_critic(
    end_x_m: np.ndarray,
    end_y_m: np.ndarray,
    end_theta_rad: np.ndarray,
    target_xy_m: tuple[float, float],
) -> np.ndarray:
    """φ(v, w) = 180° − θ (Eq 4.3), in radians: π − |angle from end heading to the target|.

    θ is the angle between the heading at the trajectory's end and the direction
    from the end point to the target, wrapped to [0, π]; π means pointing at it.
    """
    bearing = np.arctan2(target_xy_m[1] - end_y_m, target_xy_m[0] - end_x_m)
    deviation = np.abs((bearing - end_theta_rad + np.pi) % (2.0 * np.pi) - np.pi)
    return np.asarray(np.pi - deviation)


class HeadingCritic(ScoringCritic):
    """Eq 4.3's φ toward the step's ``target_xy`` (weight c1)."""

    name = "heading"

    def __init__(self, config: HeadingConfig) -> None:
        super().__init__()
        self.weight = config.weight

    def score(self, batch: TrajectoryBatch) -> np.ndarray:
        target = self.context().target_xy
        return heading_critic(batch.end_x_m, batch.end_y_m, batch.end_theta_rad, target)
