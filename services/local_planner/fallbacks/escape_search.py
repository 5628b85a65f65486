"""Fallback: an escape plan over the whole velocity space, when braking would be run into."""

from __future__ import annotations

import numpy as np

from common.robot import RobotLimits
from services.local_planner.braking_plans import Plan
from services.local_planner.config import EscapeSearchConfig, WindowConfig
from services.local_planner.fallbacks.base import FallbackContext, FallbackKind, Proposal


def escape_plans(
    config: EscapeSearchConfig, window: WindowConfig, limits: RobotLimits
) -> list[Plan]:
    """Plans (v, w, hold steps) over the whole (v, w) range: shorter holds first, fast first."""
    steps_per_s = round(1.0 / window.rollout_step_s)
    v_low, w_max = max(0.0, limits.min_speed_mps), limits.max_yaw_rate_rps
    v_targets = np.linspace(v_low, limits.max_speed_mps, config.v_samples)
    w_targets = np.linspace(-w_max, w_max, config.w_samples)
    return [
        Plan(float(v), float(w), round(hold_s * steps_per_s))
        for hold_s in config.holds_s
        for v in v_targets[::-1]
        for w in w_targets
    ]


class EscapeSearch:
    """Under threat, the plan touched latest (never, at best) of ``escape_plans``.

    When no sample of the dynamic window is passively safe and braking would be
    run into, the robot looks for a way out the window cannot express:
    speeding up toward any (v, w) at the acceleration limits, holding it, then
    braking.  Shorter holds come first: the least committing plan wins ties.
    """

    name = "escape_search"
    kind: FallbackKind = "plan"

    def __init__(
        self, config: EscapeSearchConfig, window: WindowConfig, limits: RobotLimits
    ) -> None:
        self.plans = escape_plans(config, window, limits)

    def propose(self, ctx: FallbackContext) -> Proposal | None:
        if not ctx.threatened or not self.plans:
            return None
        contact = ctx.step.plans.plan_contacts_s(self.plans)
        best = int(np.argmax(contact))  # the first never-touched plan, else the first latest
        plan, contact_s = self.plans[best], float(contact[best])
        step = ctx.step
        result = ctx.results.plan_step(
            step.pose, plan, ctx.samples, step.collision_distance_m, contact_s
        )
        return Proposal(result, contact_s, plan)
