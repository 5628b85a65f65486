"""What one DWA step returns, and how the planner and its fallbacks build it."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from common.robot import Pose, RobotLimits
from services.local_planner.braking_plans import Plan
from services.local_planner.config import WindowConfig
from services.local_planner.critics import normalise
from services.local_planner.critics.fused import FusedSelection
from services.local_planner.rollout import arc_poses, ramp_step
from services.local_planner.window import braking_command


@dataclass(frozen=True)
class TermScores:
    """One value per evaluation term of Eq 4.7 (0 for a term that did not score)."""

    heading: float = 0.0
    clearance: float = 0.0
    velocity: float = 0.0
    target_distance: float = 0.0
    global_path: float = 0.0
    moving_way: float = 0.0


TERM_NAMES = tuple(TermScores.__dataclass_fields__)


@dataclass(frozen=True, eq=False)
class DWAResult:
    """The outcome of one DWA step.

    ``admissible`` False means no sampled trajectory survived; ``v_mps`` /
    ``w_rps`` are then the maximum-braking command and the scores are zeros.
    ``trajectory`` is the (steps + 1, 3) array of predicted poses (x, y, θ) of
    the command, for display.  ``raw_scores`` are the chosen sample's critic
    values, ``normalised_scores`` the same after π, and ``total_score`` is
    Σ c_i · normalised_i.
    """

    v_mps: float
    w_rps: float
    admissible: bool
    trajectory: np.ndarray
    samples_evaluated: int
    admissible_count: int
    raw_scores: TermScores
    normalised_scores: TermScores
    total_score: float
    collision_distance_m: float
    evasive: bool = False
    """True when no trajectory was free over the window but stopping would be
    hit by a moving obstacle, so the command is the best evasion instead."""
    threatened: bool = False
    """True when braking right after this command would be run into by a
    moving obstacle (the command is not passively safe)."""
    continued: bool = False
    """True when the command follows a kept or searched braking plan rather than
    a window sample (see :mod:`services.local_planner.fallbacks`)."""
    fallback: str | None = None
    """The fallback that gave the command (None: the window's own selection)."""


class ResultBuilder:
    """Builds :class:`DWAResult` for one planner (its window and limits)."""

    def __init__(self, window: WindowConfig, limits: RobotLimits) -> None:
        self.window = window
        self.limits = limits

    def poses(self, pose: Pose, v_mps: float, w_rps: float) -> np.ndarray:
        window = self.window
        return arc_poses(
            pose.x, pose.y, pose.theta, v_mps, w_rps, window.rollout_step_s, window.rollout_steps
        )

    def selected(
        self,
        pose: Pose,
        v_mps: np.ndarray,
        w_rps: np.ndarray,
        index: np.ndarray,
        raw: dict[str, np.ndarray],
        weights: dict[str, float],
        collision_m: float,
        **flags: bool | str,
    ) -> DWAResult:
        """The maximum of G = Σ c_i · π(term_i) (Eq 4.3 / 4.7) over the samples ``index``.

        ``raw`` holds each term's raw scores over ``index``; the first maximum wins.
        """
        normalised = {name: normalise(scores) for name, scores in raw.items()}
        total = np.zeros(int(index.size))
        for name in raw:  # in the terms' order, as Σ c_i · π(term_i) (Eq 4.7) was summed
            total = total + weights[name] * normalised[name]
        best = int(np.argmax(total))
        return self.chosen(
            pose, v_mps, w_rps, index,
            FusedSelection(
                position=best,
                raw={name: float(s[best]) for name, s in raw.items()},
                normalised={name: float(s[best]) for name, s in normalised.items()},
                total=float(total[best]),
            ),
            collision_m, **flags,
        )  # fmt: skip

    def chosen(
        self,
        pose: Pose,
        v_mps: np.ndarray,
        w_rps: np.ndarray,
        index: np.ndarray,
        selection: FusedSelection,
        collision_m: float,
        **flags: bool | str,
    ) -> DWAResult:
        """The result for the sample ``index[selection.position]`` the critics chose."""
        chosen = int(index[selection.position])
        v, w = float(v_mps[chosen]), float(w_rps[chosen])
        return DWAResult(
            v_mps=v,
            w_rps=w,
            admissible=True,
            trajectory=self.poses(pose, v, w),
            samples_evaluated=int(v_mps.size),
            admissible_count=int(index.size),
            raw_scores=TermScores(**selection.raw),
            normalised_scores=TermScores(**selection.normalised),
            total_score=selection.total,
            collision_distance_m=collision_m,
            **flags,  # type: ignore[arg-type]
        )

    def unscored(
        self, pose: Pose, v_mps: float, w_rps: float, samples: int, collision_m: float
    ) -> DWAResult:
        """A command no critic chose (braking, a kept or searched plan): zero scores."""
        return DWAResult(
            v_mps=v_mps,
            w_rps=w_rps,
            admissible=False,
            trajectory=self.poses(pose, v_mps, w_rps),
            samples_evaluated=samples,
            admissible_count=0,
            raw_scores=TermScores(),
            normalised_scores=TermScores(),
            total_score=0.0,
            collision_distance_m=collision_m,
        )

    def braking(self, pose: Pose, samples: int, collision_m: float) -> DWAResult:
        """Maximum braking for one period (the paper's "no valid control")."""
        v, w = braking_command(pose.v, pose.w, self.limits, self.window.control_period_s)
        return self.unscored(pose, v, w, samples, collision_m)

    def plan_step(
        self, pose: Pose, plan: Plan, samples: int, collision_m: float, contact_s: float
    ) -> DWAResult:
        """The first command of a ramping plan: one period toward its (v, w)."""
        limits, dt = self.limits, self.window.control_period_s
        v = ramp_step(pose.v, plan.v_mps, limits.accel_mps2 * dt, limits.decel_mps2 * dt)
        w = ramp_step(pose.w, plan.w_rps, limits.yaw_accel_rps2 * dt, limits.yaw_accel_rps2 * dt)
        touched = not math.isinf(contact_s)
        return replace(
            self.unscored(pose, v, w, samples, collision_m),
            admissible=True, evasive=touched, threatened=touched, continued=True,
        )  # fmt: skip
