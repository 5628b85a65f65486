"""δ (κ in Eq 4.7), the clearance term: the trajectory's minimum clearance, capped."""

from __future__ import annotations

import numpy as np

from services.local_planner.config import ClearanceConfig
from services.local_planner.critics.base import ScoringCritic, TrajectoryBatch


def clearance_critic(min_clearance_m: np.ndarray, clearance_cap_m: float) -> np.ndarray:
    """δ(v, w) of Eq 4.3 (κ in Eq 4.7): the trajectory's minimum clearance, capped.

    Beyond ``clearance_cap_m`` more room stops counting (see
    :class:`services.local_planner.config.ClearanceConfig`).
    """
    return np.asarray(np.minimum(min_clearance_m, clearance_cap_m))


class ClearanceCritic(ScoringCritic):
    """Eq 4.3's δ over the rollout's minimum clearance (weight c2)."""

    name = "clearance"

    def __init__(self, config: ClearanceConfig) -> None:
        super().__init__()
        self.weight = config.weight
        self.cap_m = config.cap_m

    def score(self, batch: TrajectoryBatch) -> np.ndarray:
        return clearance_critic(batch.min_clearance_m, self.cap_m)
