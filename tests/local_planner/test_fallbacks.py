"""The fallback chain: its order per configuration and its rule, on stub fallbacks."""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from common.robot import Pose, RobotLimits
from services.local_planner.braking_plans import Plan
from services.local_planner.config import PlannerConfig
from services.local_planner.fallbacks import FallbackChain, Proposal
from services.local_planner.result import DWAResult, ResultBuilder

LIMITS = RobotLimits()
POSE = Pose(1.0, 1.0, 0.0, 0.5, 0.0)


def result(v_mps: float, admissible: bool = True) -> DWAResult:
    builder = ResultBuilder(PlannerConfig().window, LIMITS)
    made = builder.unscored(POSE, v_mps, 0.0, 10, 0.1)
    return made if not admissible else DWAResult(**{**vars(made), "admissible": True})


@dataclass
class Stub:
    name: str
    kind: str
    contact_s: float | None
    v_mps: float

    def propose(self, ctx: object) -> Proposal | None:
        if self.v_mps < 0:
            return None
        plan = Plan(self.v_mps, 0.0, 10) if self.kind == "plan" else None
        return Proposal(result(self.v_mps), self.contact_s, plan)


def decide(chain: list[Stub], threatened: bool, last_resort_contact_s: float) -> str:
    fallbacks = FallbackChain(PlannerConfig(), LIMITS)
    fallbacks.chain = chain  # type: ignore[assignment]
    plans = SimpleNamespace(contact_s=lambda *a, **k: np.array([last_resort_contact_s]))
    ctx = SimpleNamespace(threatened=threatened, step=SimpleNamespace(plans=plans))
    return str(fallbacks.decide(ctx).fallback)  # type: ignore[arg-type]


def test_the_shipped_chain_is_cap_lift_kept_plan_escape_delayed_contact_brake() -> None:
    names = FallbackChain(PlannerConfig.improved(), LIMITS).names
    assert names == [
        "speed_cap_lift", "kept_braking_plan", "escape_search", "delayed_contact", "brake",
    ]  # fmt: skip
    assert FallbackChain(PlannerConfig.paper(), LIMITS).names == ["brake"]


def test_the_first_never_touched_plan_wins_over_everything_after_it() -> None:
    chain = [
        Stub("kept", "plan", 4.0, 0.1),
        Stub("escape", "plan", math.inf, 0.2),
        Stub("later_escape", "plan", math.inf, 0.3),
        Stub("delayed", "last resort", None, 0.4),
        Stub("brake", "last resort", None, 0.0),
    ]
    assert decide(chain, threatened=False, last_resort_contact_s=1.0) == "escape"


def test_without_a_threat_only_a_never_touched_plan_beats_the_last_resort() -> None:
    chain = [Stub("kept", "plan", 9.0, 0.1), Stub("brake", "last resort", None, 0.0)]
    assert decide(chain, threatened=False, last_resort_contact_s=1.0) == "brake"


@pytest.mark.parametrize(
    ("last_resort_contact_s", "winner"), [(1.0, "escape"), (5.0, "delayed"), (6.0, "delayed")]
)
def test_under_threat_the_latest_plan_wins_only_if_strictly_later(
    last_resort_contact_s: float, winner: str
) -> None:
    chain = [
        Stub("kept", "plan", 5.0, 0.1),
        Stub("escape", "plan", 5.0, 0.2),  # a tie with the kept plan: the earlier one wins
        Stub("delayed", "last resort", None, 0.4),
        Stub("brake", "last resort", None, 0.0),
    ]
    expected = "kept" if winner == "escape" else winner
    assert decide(chain, threatened=True, last_resort_contact_s=last_resort_contact_s) == expected


def test_the_first_last_resort_that_applies_is_the_answer() -> None:
    chain = [Stub("delayed", "last resort", None, -1.0), Stub("brake", "last resort", None, 0.0)]
    assert decide(chain, threatened=True, last_resort_contact_s=1.0) == "brake"
