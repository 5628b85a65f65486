"""Configuration of the local planner: traditional DWA (section 4.1) and improved DWA (4.2).

Every open point of the paper that concerns the DWA is decided here, as a
named constant or a field default with its reason.  The robot's own limits
(speeds, accelerations, braking deceleration, radius) live in
:class:`common.robot.RobotLimits`; this object holds only what the planner
decides.

What the two variants differ in
-------------------------------
* **improved** (Eq 4.7): five terms, c1..c5 = 0.15, 0.15, 0.2, 0.2, 0.3 as
  printed in section 5.2.  The caller tracks the *pruned* global path
  (section 4.2.1): the heading/δ_t target is the current sub-goal of the pruned
  path, the initial heading is set by Eq 4.4, and δ_g uses the nodes of the
  unpruned global path ahead of the robot.
* **traditional** (Eq 4.3): three terms.  The paper prints no separate weights
  for the baseline, so it uses c1..c3 = 0.15, 0.15, 0.2 *as printed* and
  c4 = c5 = 0.  Renormalising them to sum to 1 (0.3, 0.3, 0.4) would scale the
  total score by a positive constant and cannot change which trajectory wins, so
  we keep the printed numbers.  The caller tracks the *unpruned* global cell
  path node by node, with a fixed initial heading (no Eq 4.4).
"""

from __future__ import annotations

import math
from typing import Literal

import msgspec

from common.robot import CONTROL_PERIOD_S

DWAVariant = Literal["traditional", "improved"]

PAPER_PREDICTION_WINDOW_S = 3.0
"""Section 5.2: "the time window for predicting trajectories is 3 seconds"."""

ROLLOUT_STEP_S = 0.1
"""Open point: the paper gives no integration step; one control period (0.1 s)
as in PythonRobotics.  Each step is integrated exactly along its arc, so the
step only sets where clearance is sampled (see ``SAFETY_MARGIN_M``)."""

VELOCITY_SAMPLES = 21
YAW_RATE_SAMPLES = 21
"""Open point: the paper's m (number of sampled velocities) is not given.
21 × 21 = 441 ≥ 400 trajectories per step; odd counts put the window's centre
(the current velocity) on the grid."""

CLEARANCE_CAP_M = 2.0
"""Clearance beyond 2 m (two cells of the paper's maps) stops counting: a
trajectory 5 m from every obstacle is not safer than one 2 m away, and an
uncapped clearance term would dominate in open space."""

SAFETY_MARGIN_M = 0.1
"""A pose collides when its clearance is <= robot radius + this margin.  Poses
are sampled every rollout step; between two samples the robot moves at most
v_max·Δt (and a moving obstacle v_obs·Δt), so any point in between is within
(v_max + v_obs)·Δt / 2 = (1.5 + 0.4)·0.1 / 2 = 0.095 m of a checked pose.  A
margin of 0.1 m therefore makes "all sampled poses free" imply "the whole swept
trajectory is free" for the paper's robot and moving obstacle."""

REST_THREAT_HORIZON_S = 6.0
"""A trajectory is also rejected when the pose it ends in would be run over in
the 6 s after the window by a moving obstacle continuing at its observed
velocity.  The window's rollout holds (v, w) for 3 s only, so without this a
robot may stop (or turn in place) on a moving obstacle's path with the
obstacle still 2 m away — and be hit 5 s later, when no slow robot can get
out of the way any more (0.2 m/s² and 0.35 rad/s are small).  6 s is the time
the paper's 0.4 m/s obstacle needs to cross the 2.5 m detection radius."""

MOVING_WAY_WEIGHT = 0.5
MOVING_WAY_CAP_M = 1.5
"""Beyond the paper, in both variants (a safety term, like the rejection of
colliding trajectories): a sixth term scores how far each trajectory's end pose
stays from the way a sensed moving obstacle will sweep in the
``rest_threat_horizon_s`` after the window (capped at 1.5 m; all equal, so
inert, when nothing moves nearby).  Without it the DWA sees an oncoming
obstacle only once every sampled arc collides within 3 s — too late for a
robot that accelerates at 0.2 m/s² and turns at 0.35 rad/s to step aside."""

TURN_BACK_HORIZON_S = 3.0
"""Open point (how moving obstacles are predicted), for the passive-safety test
only: besides going on at its observed velocity, each obstacle may turn back
now (a back-and-forth route ends), and that second prediction is held for 3 s.
A robot may then not come to rest in an obstacle's lane right behind it.
Measured during development on 40 random scenarios on the 20×20 map (1–3
obstacles on short back-and-forth routes across the path; an earlier draw of
``benchmarks.random_scenarios``' recipe): the traditional DWA's collisions went
from 1 to 0 at the same success rate; 9 s (the whole braking plan) made lanes
uncrossable from a standstill (6 more runs stuck)."""

PREDICTION_GROWTH_HORIZON_S = 1.0
"""Open point: how moving obstacles are predicted.  The paper's constant
velocity, made conservative: each obstacle is also grown by its speed ×
min(t, 1 s), the set it could reach if it turned or reversed (a pingpong
route's end) within the next second, i.e. within 10 control periods of the
re-planned prediction.  The growth stops at 1 s so a 0.4 m disc in the middle
of a 3-cell corridor still leaves a lane beside it (0.4 + 0.4 · 1 + 0.1 margin
= 0.9 m < 1.1 m + 0.4 m).  If no trajectory is free under the grown
prediction, the plain constant-velocity prediction (growth 0) decides; only if
nothing is free under that either does the robot brake (see
``DWAPlanner.compute_velocity_command``)."""

PAPER_WEIGHTS_C1_TO_C5 = (0.15, 0.15, 0.2, 0.2, 0.3)
"""Section 5.2: heading, clearance, velocity, δ_t, δ_g."""


class DWAConfigError(ValueError):
    """A DWA configuration value that cannot be used."""


class DWAConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """Everything the DWA decides that is not a robot limit.

    Weights: ``c1_heading`` (φ, Eq 4.3), ``c2_clearance`` (δ/κ, Eq 4.3/4.7),
    ``c3_velocity`` (ϑ), ``c4_target_distance`` (δ_t, Eq 4.5) and
    ``c5_global_path`` (δ_g, Eq 4.6).  A weight of 0 switches its term off.
    """

    variant: DWAVariant = "improved"
    prediction_window_s: float = PAPER_PREDICTION_WINDOW_S
    rollout_step_s: float = ROLLOUT_STEP_S
    control_period_s: float = CONTROL_PERIOD_S
    """Time the chosen command is held: sets the reachable window V_a (Eq 4.2)."""
    v_samples: int = VELOCITY_SAMPLES
    w_samples: int = YAW_RATE_SAMPLES
    c1_heading: float = PAPER_WEIGHTS_C1_TO_C5[0]
    c2_clearance: float = PAPER_WEIGHTS_C1_TO_C5[1]
    c3_velocity: float = PAPER_WEIGHTS_C1_TO_C5[2]
    c4_target_distance: float = PAPER_WEIGHTS_C1_TO_C5[3]
    c5_global_path: float = PAPER_WEIGHTS_C1_TO_C5[4]
    c6_moving_way: float = MOVING_WAY_WEIGHT
    clearance_cap_m: float = CLEARANCE_CAP_M
    safety_margin_m: float = SAFETY_MARGIN_M
    prediction_growth_horizon_s: float = PREDICTION_GROWTH_HORIZON_S
    rest_threat_horizon_s: float = REST_THREAT_HORIZON_S
    turn_back_horizon_s: float = TURN_BACK_HORIZON_S
    global_path_lookahead_m: float = 4.5
    """δ_g considers the global-path nodes ahead of the robot up to this far along
    the path (v_max × window = 1.5 m/s × 3 s): a trajectory end is never pulled
    toward a later part of the path that merely passes nearby (a U-turn)."""

    def __post_init__(self) -> None:
        positive = {
            "prediction_window_s": self.prediction_window_s,
            "rollout_step_s": self.rollout_step_s,
            "control_period_s": self.control_period_s,
            "clearance_cap_m": self.clearance_cap_m,
            "global_path_lookahead_m": self.global_path_lookahead_m,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise DWAConfigError(f"{name} must be a positive number, got {value}")
        if not (
            math.isfinite(self.prediction_growth_horizon_s)
            and self.prediction_growth_horizon_s >= 0
        ):
            raise DWAConfigError(
                f"prediction_growth_horizon_s must be >= 0, got {self.prediction_growth_horizon_s}"
            )
        if not (math.isfinite(self.safety_margin_m) and self.safety_margin_m >= 0):
            raise DWAConfigError(f"safety_margin_m must be >= 0, got {self.safety_margin_m}")
        steps = self.prediction_window_s / self.rollout_step_s
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise DWAConfigError(
                f"prediction_window_s ({self.prediction_window_s}) must be a whole number "
                f"of rollout steps ({self.rollout_step_s})"
            )
        if self.v_samples < 2 or self.w_samples < 2:
            raise DWAConfigError("v_samples and w_samples must be at least 2 (the window ends)")
        for name, weight in self.weights().items():
            if not (math.isfinite(weight) and weight >= 0):
                raise DWAConfigError(f"weight {name} must be >= 0, got {weight}")
        if not any(weight > 0 for weight in self.weights().values()):
            raise DWAConfigError("at least one weight must be positive")

    @property
    def rollout_steps(self) -> int:
        """Number of rollout poses after the current one (3.0 s / 0.1 s = 30)."""
        return round(self.prediction_window_s / self.rollout_step_s)

    def weights(self) -> dict[str, float]:
        """Term name → weight, in the order of Eq 4.7."""
        return {
            "heading": self.c1_heading,
            "clearance": self.c2_clearance,
            "velocity": self.c3_velocity,
            "target_distance": self.c4_target_distance,
            "global_path": self.c5_global_path,
            "moving_way": self.c6_moving_way,
        }

    @classmethod
    def traditional(cls) -> DWAConfig:
        """Traditional DWA, Eq 4.3: c1..c3 = 0.15, 0.15, 0.2 as printed, no δ_t or δ_g."""
        return cls(variant="traditional", c4_target_distance=0.0, c5_global_path=0.0)

    @classmethod
    def improved(cls) -> DWAConfig:
        """Improved DWA, Eq 4.7: c1..c5 = 0.15, 0.15, 0.2, 0.2, 0.3 (section 5.2)."""
        return cls(variant="improved")
