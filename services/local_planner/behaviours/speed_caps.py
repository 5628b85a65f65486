"""Speed caps: no faster than the sensor's range allows, nor than a narrowed margin covers."""

from __future__ import annotations

import math
from dataclasses import dataclass

import msgspec

from common.robot import RobotLimits
from services.local_planner.config import (
    PassageMarginConfig,
    PlannerConfig,
    SensingSpeedCapConfig,
)

_sensing = SensingSpeedCapConfig()
_passage = PassageMarginConfig()


def sensing_speed_limit_mps(
    detection_radius_m: float,
    limits: RobotLimits,
    margin_m: float,
    obstacle_speed_mps: float = _sensing.assumed_obstacle_speed_mps,
) -> float:
    """The fastest speed from which the robot stops within what its sensor sees.

    Braking from v takes v/a and v²/(2a) metres while an obstacle first seen
    at the edge of the detection disc closes in at ``obstacle_speed_mps``:
    v²/(2a) + v_o·v/a + margin ≤ R, solved for v (capped at the robot's
    maximum).  See :class:`services.local_planner.config.SensingSpeedCapConfig`.
    """
    a = limits.decel_mps2
    reach_m = max(detection_radius_m - margin_m - limits.radius_m, 0.0)
    # v² + 2·v_o·v − 2·a·reach = 0
    v = -obstacle_speed_mps + math.sqrt(obstacle_speed_mps**2 + 2.0 * a * reach_m)
    return min(limits.max_speed_mps, max(v, 0.0))


def passage_margin_m(
    cell_size_m: float,
    radius_m: float,
    margin_m: float,
    min_margin_m: float = _passage.min_margin_m,
) -> float:
    """The safety margin a one-cell passage leaves room for: at most half its slack.

    The centre line of a one-cell passage is cell/2 from both walls, so the
    margin shrinks to (cell/2 − radius)/2, never below ``min_margin_m``.  For
    the paper's 1 m cells and point robot the margin stays 0.1 m.
    """
    slack_m = 0.5 * cell_size_m - radius_m
    return min(margin_m, max(0.5 * slack_m, min_margin_m))


def margin_speed_limit_mps(
    margin_m: float,
    step_s: float,
    obstacle_speed_mps: float = _passage.assumed_obstacle_speed_mps,
    min_speed_mps: float = _passage.min_speed_mps,
) -> float:
    """The speed at which poses checked every ``step_s`` still cover the swept path.

    Between two checked poses the robot and an obstacle close in by at most
    (v + v_o)·Δt, so a point between them is within (v + v_o)·Δt/2 of a checked
    pose: the margin covers it for v ≤ 2·margin/Δt − v_o (see
    ``collision.safety_margin_m``).
    """
    return max(2.0 * margin_m / step_s - obstacle_speed_mps, min_speed_mps)


@dataclass(frozen=True)
class SpeedCaps:
    """The effective safety margin and speed cap of one robot on one map."""

    safety_margin_m: float
    cap_mps: float | None
    """The sensing and passage caps, whichever is lower (None: neither applies)."""

    @classmethod
    def resolve(
        cls,
        config: PlannerConfig,
        cell_size_m: float,
        limits: RobotLimits,
        detection_radius_m: float | None,
        passages: bool = True,
    ) -> SpeedCaps:
        """The caps of ``config`` on this map; ``passages`` False: the full margin stays
        (a route that needs no one-cell passage, see ``passage_margin.from_route``)."""
        nav, margin_m = config.navigator, config.collision.safety_margin_m
        caps = []
        passage = nav.passage_margin
        if passage.enabled and passages:
            narrowed_m = passage_margin_m(
                cell_size_m, limits.radius_m, margin_m, passage.min_margin_m
            )
            if narrowed_m < margin_m:
                margin_m = narrowed_m
                step_s = config.window.rollout_step_s
                obstacle_mps, floor_mps = passage.assumed_obstacle_speed_mps, passage.min_speed_mps
                caps.append(margin_speed_limit_mps(margin_m, step_s, obstacle_mps, floor_mps))
        sensing = nav.sensing_speed_cap
        if sensing.enabled and detection_radius_m is not None:
            caps.append(
                sensing_speed_limit_mps(
                    detection_radius_m, limits, margin_m, sensing.assumed_obstacle_speed_mps
                )
            )
        return cls(margin_m, min(caps) if caps else None)

    def applied_to(self, config: PlannerConfig) -> PlannerConfig:
        """``config`` with this safety margin."""
        if self.safety_margin_m == config.collision.safety_margin_m:
            return config
        collision = msgspec.structs.replace(config.collision, safety_margin_m=self.safety_margin_m)
        return msgspec.structs.replace(config, collision=collision)
