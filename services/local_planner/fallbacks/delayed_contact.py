"""Fallback: when braking now would be hit too, the sample whose braking plan is hit latest."""

from __future__ import annotations

import numpy as np

from services.local_planner.fallbacks.base import FallbackContext, FallbackKind, Proposal


class DelayedContact:
    """Decision (a moving obstacle on a collision course): delay the contact longest.

    When no sample is passively safe and braking now would be run into too
    (the obstacle drives into the robot), braking is no escape: among all
    samples, those whose braking plan is touched latest — they move out of the
    obstacle's way — if later than braking's; the most room decides among them.
    The command is flagged evasive and threatened.
    """

    name = "delayed_contact"
    kind: FallbackKind = "last resort"

    def propose(self, ctx: FallbackContext) -> Proposal | None:
        if not ctx.threatened:
            return None
        contact_s = ctx.step.plans.contact_s(ctx.v_mps, ctx.w_rps)
        latest = float(contact_s.max())
        if not latest > ctx.brake_now_contact_s:
            return None
        index = np.flatnonzero(contact_s >= latest - 1e-9)
        step = ctx.step
        result = ctx.results.selected(
            step.pose, ctx.v_mps, ctx.w_rps, index,
            {"clearance": ctx.rollout.min_clearance_m[index]}, {"clearance": 1.0},
            step.collision_distance_m, evasive=True, threatened=True,
        )  # fmt: skip
        return Proposal(result)
