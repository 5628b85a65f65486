"""δ_t, the target-distance term of Eq 4.5 (improved DWA)."""

from __future__ import annotations

import numpy as np

from services.local_planner.config import TargetDistanceConfig
from services.local_planner.critics.base import ScoringCritic, TrajectoryBatch


def target_distance_critic(
    end_x_m: np.ndarray, end_y_m: np.ndarray, target_xy_m: tuple[float, float]
) -> np.ndarray:
    """δ_t(v, w) of Eq 4.5, as −distance from the trajectory's end to the target.

    Eq 4.7 maximises a sum but δ_t is a distance (smaller is better), so it
    enters negated.
    """
    distance_m: np.ndarray = np.hypot(end_x_m - target_xy_m[0], end_y_m - target_xy_m[1])
    return -distance_m


class TargetDistanceCritic(ScoringCritic):
    """Eq 4.5's δ_t to the step's ``target_distance_xy`` (weight c4).

    Open point (the target t of Eq 4.5): the same target the heading term aims
    at, the current sub-goal.  Measured to the final goal instead, δ_t pulls
    trajectory ends toward it across the sub-goals the path bends around.
    """

    name = "target_distance"

    def __init__(self, config: TargetDistanceConfig) -> None:
        super().__init__()
        self.weight = config.weight

    def score(self, batch: TrajectoryBatch) -> np.ndarray:
        target = self.context().target_distance_xy
        return target_distance_critic(batch.end_x_m, batch.end_y_m, target)
