"""What the DWA does when its window leaves nothing admissible: an ordered chain of fallbacks.

The chain, in order (each its own module and class, each switchable in
``fallbacks`` of :class:`services.local_planner.config.PlannerConfig` except
the last):

1. :class:`SpeedCapLift` — under threat, the window again without the speed cap;
2. :class:`KeptBrakingPlan` — the rest of the last passively safe plan;
3. :class:`EscapeSearch` — under threat, a plan over the whole velocity space;
4. :class:`DelayedContact` — under threat, the sample whose braking is hit latest;
5. :class:`Brake` — maximum braking, the paper's "no valid control".

The rule (:meth:`FallbackChain.decide`): the first proposal of 1–3 whose plan
is never touched wins.  Otherwise the window's own answer is the first of 4–5
that applies; under threat, the proposal of 1–3 touched latest replaces it if
strictly later (a wall is not outrun: without a threat only a never-touched
plan beats braking).  On a tie the earlier fallback wins.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from common.robot import RobotLimits
from services.local_planner.braking_plans import Plan
from services.local_planner.config import PlannerConfig
from services.local_planner.fallbacks.base import Fallback, FallbackContext, Proposal
from services.local_planner.fallbacks.brake import Brake
from services.local_planner.fallbacks.delayed_contact import DelayedContact
from services.local_planner.fallbacks.escape_search import EscapeSearch, escape_plans
from services.local_planner.fallbacks.kept_plan import KeptBrakingPlan
from services.local_planner.fallbacks.speed_cap_lift import SpeedCapLift
from services.local_planner.result import DWAResult


class FallbackChain:
    """The enabled fallbacks of one planner, in order, and the braking plan it follows."""

    def __init__(self, config: PlannerConfig, limits: RobotLimits) -> None:
        fallbacks, window = config.fallbacks, config.window
        self.kept = KeptBrakingPlan(window) if fallbacks.kept_braking_plan.enabled else None
        chain: list[Fallback | None] = [
            SpeedCapLift() if fallbacks.speed_cap_lift.enabled else None,
            self.kept,
            EscapeSearch(fallbacks.escape_search, window, limits)
            if fallbacks.escape_search.enabled
            else None,
            DelayedContact() if fallbacks.delayed_contact.enabled else None,
            Brake(),
        ]
        self.chain: list[Fallback] = [fallback for fallback in chain if fallback is not None]
        self._followed: Plan | None = None

    @property
    def names(self) -> list[str]:
        return [fallback.name for fallback in self.chain]

    def decide(self, ctx: FallbackContext) -> DWAResult:
        """The command for a step on which nothing in the window is admissible (see module doc)."""
        self._followed = None
        best: tuple[Fallback, Proposal] | None = None
        answer: tuple[Fallback, Proposal] | None = None
        for fallback in self.chain:
            if fallback.kind == "last resort":
                if answer is None and (proposal := fallback.propose(ctx)) is not None:
                    answer = (fallback, proposal)
                continue
            proposal = fallback.propose(ctx)
            if proposal is None:
                continue
            if proposal.never_touched:
                return self._chosen(fallback, proposal)
            assert proposal.contact_s is not None
            if best is None or proposal.contact_s > best[1].contact_s:  # type: ignore[operator]
                best = (fallback, proposal)
        assert answer is not None, "Brake always applies"
        if ctx.threatened and best is not None:
            result = answer[1].result
            answer_contact_s = ctx.step.plans.contact_s(
                np.array([result.v_mps]), np.array([result.w_rps]),
                hold_steps=0 if not result.admissible else None, ramp=True,
            )[0]  # fmt: skip
            if best[1].contact_s > answer_contact_s:
                return self._chosen(*best)
        return self._chosen(*answer)

    def _chosen(self, fallback: Fallback, proposal: Proposal) -> DWAResult:
        self._followed = proposal.plan
        return replace(proposal.result, fallback=fallback.name)

    def after_step(self, result: DWAResult) -> None:
        """Remember the braking plan that keeps this step's command safe (if any)."""
        if self.kept is not None:
            self.kept.remember(result, self._followed)
        self._followed = None


__all__ = [
    "Brake",
    "DelayedContact",
    "EscapeSearch",
    "Fallback",
    "FallbackChain",
    "FallbackContext",
    "KeptBrakingPlan",
    "Proposal",
    "SpeedCapLift",
    "escape_plans",
]
