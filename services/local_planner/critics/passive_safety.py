"""Addition: passive safety, a rejection rule: braking right after a command is not run into."""

from __future__ import annotations

import numpy as np

from services.local_planner.critics.base import ScoringCritic, TrajectoryBatch


class PassiveSafetyCritic(ScoringCritic):
    """Admits a sample only if its braking plan is never touched by a moving obstacle.

    The plan holds the sample for the prediction window, then brakes both
    speeds to zero and stands for ``braking_plan.rest_horizon_s``; every pose is
    checked against the known map and the moving obstacles predicted at their
    observed velocity (and turning back, see ``braking_plan``), see
    :class:`services.local_planner.braking_plans.BrakingPlans`.  With no moving
    obstacle near it admits everything.  When it rejects every sample the
    fallbacks decide (:mod:`services.local_planner.fallbacks`).
    """

    name = "passive_safety"

    def reject(self, batch: TrajectoryBatch) -> np.ndarray | None:
        step = self.context()
        if step.moving.shape[0] == 0:
            return None
        # The batch holds only samples whose rollout touched nothing (the admissible set).
        contact_s = step.plans.contact_s(batch.v_mps, batch.w_rps, rollout_clear=True)
        return np.asarray(np.isinf(contact_s))

    def score(self, batch: TrajectoryBatch) -> None:
        return None
