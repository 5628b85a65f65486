"""The DWA's critics, one per module: the terms of Eq 4.3 / 4.7 and the additions.

:func:`build_critics` makes the list a configuration asks for, in the order
of Eq 4.7 (heading, clearance, velocity, δ_t, δ_g), then the additions
(moving way, passive safety).  A critic whose weight is 0 (or, for passive
safety, that is not enabled) is left out.
"""

from __future__ import annotations

from services.local_planner.config import PlannerConfig
from services.local_planner.critics.base import (
    Critic,
    ScoringCritic,
    StepContext,
    TrajectoryBatch,
    normalise,
)
from services.local_planner.critics.clearance import ClearanceCritic, clearance_critic
from services.local_planner.critics.global_path import (
    GlobalPathCritic,
    global_path_critic,
    nodes_within_lookahead,
)
from services.local_planner.critics.heading import HeadingCritic, heading_critic
from services.local_planner.critics.moving_way import MovingWayCritic, moving_way_critic
from services.local_planner.critics.passive_safety import PassiveSafetyCritic
from services.local_planner.critics.target_distance import (
    TargetDistanceCritic,
    target_distance_critic,
)
from services.local_planner.critics.velocity import VelocityCritic, velocity_critic


def build_critics(config: PlannerConfig) -> list[Critic]:
    """The critics of ``config``: scoring ones with weight > 0, then the enabled rejections."""
    critics = config.critics
    scoring: list[Critic] = [
        HeadingCritic(critics.heading),
        ClearanceCritic(critics.clearance),
        VelocityCritic(critics.velocity),
        TargetDistanceCritic(critics.target_distance),
        GlobalPathCritic(critics.global_path),
        MovingWayCritic(critics.moving_way, config.window.prediction_window_s),
    ]
    chosen = [critic for critic in scoring if critic.weight > 0.0]
    if critics.passive_safety.enabled:
        chosen.append(PassiveSafetyCritic())
    return chosen


__all__ = [
    "ClearanceCritic",
    "Critic",
    "GlobalPathCritic",
    "HeadingCritic",
    "MovingWayCritic",
    "PassiveSafetyCritic",
    "ScoringCritic",
    "StepContext",
    "TargetDistanceCritic",
    "TrajectoryBatch",
    "VelocityCritic",
    "build_critics",
    "clearance_critic",
    "global_path_critic",
    "heading_critic",
    "moving_way_critic",
    "nodes_within_lookahead",
    "normalise",
    "target_distance_critic",
    "velocity_critic",
]
