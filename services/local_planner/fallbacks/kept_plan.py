"""Fallback: keep following the braking plan that made the last command passively safe."""

from __future__ import annotations

from services.local_planner.braking_plans import Plan
from services.local_planner.config import WindowConfig
from services.local_planner.fallbacks.base import FallbackContext, FallbackKind, Proposal
from services.local_planner.result import DWAResult


class KeptBrakingPlan:
    """The rest of the last safe plan: one period less of holding, then braking.

    A sample was safe because holding it for the window and then braking is
    not run into.  One period later the robot is on that plan, but the new
    samples hold for a whole window *from now*, a different plan, and toward a
    wall each of them may be unsafe.  The rest of the old plan is checked
    again against the current prediction and followed when it is never
    touched (or, under threat, touched latest).
    """

    name = "kept_braking_plan"
    kind: FallbackKind = "plan"

    def __init__(self, window: WindowConfig) -> None:
        self._window = window
        self.kept: Plan | None = None
        """(v, w, hold steps left) of the last passively safe braking plan."""

    def propose(self, ctx: FallbackContext) -> Proposal | None:
        if self.kept is None:
            return None
        contact_s = float(ctx.step.plans.plan_contacts_s([self.kept])[0])
        step = ctx.step
        result = ctx.results.plan_step(
            step.pose, self.kept, ctx.samples, step.collision_distance_m, contact_s
        )
        return Proposal(result, contact_s, self.kept)

    def remember(self, result: DWAResult, followed: Plan | None) -> None:
        """After each step: the plan that keeps ``result`` safe, if any.

        A followed plan that is never touched goes on (one period less of
        holding); a passively safe window command starts a new one; anything
        else (braking, a threatened command) keeps none.
        """
        steps = self._window.steps_per_period
        if result.continued and not result.threatened and followed is not None:
            v, w, hold = followed
            self.kept = Plan(v, w, hold - steps) if hold > steps else None
        elif result.admissible and not result.threatened and not result.evasive:
            self.kept = Plan(result.v_mps, result.w_rps, self._window.rollout_steps - steps)
        else:
            self.kept = None
