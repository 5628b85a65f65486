"""Fallback: the navigator's speed cap yields to safety."""

from __future__ import annotations

import math

from services.local_planner.fallbacks.base import FallbackContext, FallbackKind, Proposal


class SpeedCapLift:
    """Under threat with a speed cap, the uncapped window's passively safe selection.

    The navigator caps the speed (its sensing and passage caps, or 0 to rotate
    in place).  When every capped command leaves the robot in a moving
    obstacle's way and an uncapped one does not, safety outranks the cap.
    """

    name = "speed_cap_lift"
    kind: FallbackKind = "plan"

    def propose(self, ctx: FallbackContext) -> Proposal | None:
        if not ctx.threatened or ctx.uncapped is None:
            return None
        result = ctx.uncapped()
        return None if result is None else Proposal(result, contact_s=math.inf)
