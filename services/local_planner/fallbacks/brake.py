"""The last fallback: maximum braking (the paper's "no valid control")."""

from __future__ import annotations

from dataclasses import replace

from services.local_planner.fallbacks.base import FallbackContext, FallbackKind, Proposal


class Brake:
    """v toward 0 by v̇_d·Δt, w toward 0 by ẇ·Δt; ``admissible`` False.  Always applies."""

    name = "brake"
    kind: FallbackKind = "last resort"

    def propose(self, ctx: FallbackContext) -> Proposal:
        step = ctx.step
        result = ctx.results.braking(step.pose, ctx.samples, step.collision_distance_m)
        return Proposal(replace(result, threatened=ctx.threatened))
