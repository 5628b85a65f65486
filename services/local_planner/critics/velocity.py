"""ϑ, the velocity term of Eq 4.3: faster is better."""

from __future__ import annotations

import numpy as np

from services.local_planner.config import VelocityConfig
from services.local_planner.critics.base import ScoringCritic, TrajectoryBatch


def velocity_critic(v_mps: np.ndarray) -> np.ndarray:
    """ϑ(v, w) of Eq 4.3: the linear velocity; faster is better."""
    return np.asarray(v_mps, dtype=np.float64).copy()


class VelocityCritic(ScoringCritic):
    """Eq 4.3's ϑ (weight c3)."""

    name = "velocity"

    def __init__(self, config: VelocityConfig) -> None:
        super().__init__()
        self.weight = config.weight

    def score(self, batch: TrajectoryBatch) -> np.ndarray:
        return velocity_critic(batch.v_mps)
