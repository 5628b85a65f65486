"""What a fallback sees and proposes when the dynamic window leaves nothing admissible."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from services.local_planner.braking_plans import Plan
from services.local_planner.critics import StepContext
from services.local_planner.result import DWAResult, ResultBuilder
from services.local_planner.rollout import Rollout


@dataclass(frozen=True, eq=False)
class FallbackContext:
    """One step on which no window sample was admissible (or passively safe).

    ``v_mps`` / ``w_rps`` are the step's samples (after the navigator's speed
    cap) and ``rollout`` their last rollout.  ``threatened`` is True when a
    moving obstacle would run into the robot if it braked right now
    (``brake_now_contact_s`` finite).  ``uncapped`` evaluates the window again
    without the speed cap (None when there was none).
    """

    step: StepContext
    v_mps: np.ndarray
    w_rps: np.ndarray
    rollout: Rollout
    threatened: bool
    brake_now_contact_s: float
    uncapped: Callable[[], DWAResult | None] | None
    results: ResultBuilder

    @property
    def samples(self) -> int:
        return int(self.v_mps.size)


@dataclass(frozen=True, eq=False)
class Proposal:
    """A fallback's command, the first contact time of what it starts, and its plan if any.

    ``contact_s`` is inf when nothing known touches it; None when not computed
    (a last resort's, only needed against a plan).
    """

    result: DWAResult
    contact_s: float | None = None
    plan: Plan | None = None

    @property
    def never_touched(self) -> bool:
        return self.contact_s is not None and np.isinf(self.contact_s)


FallbackKind = Literal["plan", "last resort"]


class Fallback(Protocol):
    """One named way out when nothing in the window is admissible.

    ``kind`` "plan": it proposes a command that starts a plan beyond the window
    and wins when that plan is never touched (or, under threat, touched
    later than the last resort); "last resort": the first that proposes is
    what the window itself answers.
    """

    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> FallbackKind: ...

    def propose(self, ctx: FallbackContext) -> Proposal | None:
        """A command for this step, or None when this fallback does not apply."""
