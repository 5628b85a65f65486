"""The DWA's configuration sections: window and rollout, critics, braking plans, fallbacks.

Every tuning value of :class:`services.local_planner.dwa.DWAPlanner` is a field
here, with its default and the reason for it (``Meta(description=...)``, also
written as a comment by ``planner_config_toml``).  The paper's own values
(section 5.2) are marked "paper"; the open points of METHOD.md are marked
"open point"; everything marked "addition" is beyond the paper and can be
switched off (a weight of 0, a horizon of 0 or ``enabled = false``).
"""

from typing import Annotated

import msgspec
from msgspec import Meta

from common.robot import CONTROL_PERIOD_S


def doc(text: str) -> Meta:
    """A field's description (its documentation, in the JSON schema and the TOML dump)."""
    return Meta(description=" ".join(text.split()))


Positive = Meta(gt=0)
NonNegative = Meta(ge=0)

_weight_doc = "c_i of Eq 4.7: this term's weight in G = Σ c_i · π(term_i); 0 switches it off."


class Section(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """A frozen configuration section: unknown fields are an error, every field has a default."""


class WindowConfig(Section, frozen=True):
    """The dynamic window (Eq 4.2) and the rollout (Eq 4.1) that predicts each sample."""

    control_period_s: Annotated[
        float,
        Positive,
        doc("Time the chosen command is held: sets the reachable window V_a (Eq 4.2)."),
    ] = CONTROL_PERIOD_S
    v_samples: Annotated[
        int,
        Meta(ge=2),
        doc(
            """Open point (the paper's m is not given): linear velocities sampled across the
        window, both ends included.  21 × 21 = 441 ≥ 400 trajectories; odd counts put the
        window's centre (the current velocity) on the grid."""
        ),
    ] = 21
    w_samples: Annotated[
        int, Meta(ge=2), doc("Yaw rates sampled across the window (see v_samples).")
    ] = 21
    prediction_window_s: Annotated[
        float,
        Positive,
        doc('Paper, section 5.2: "the time window for predicting trajectories is 3 seconds".'),
    ] = 3.0
    rollout_step_s: Annotated[
        float,
        Positive,
        doc(
            """Open point (no integration step is given): one control period, as in
        PythonRobotics.  Each step is integrated exactly along its arc, so the step only
        sets where clearance is sampled (see collision.safety_margin_m)."""
        ),
    ] = 0.1

    def __post_init__(self) -> None:
        steps = self.prediction_window_s / self.rollout_step_s
        if abs(steps - round(steps)) > 1e-9 or round(steps) < 1:
            raise ConfigFieldError(
                "prediction_window_s",
                self.prediction_window_s,
                f"must be a whole number of rollout steps ({self.rollout_step_s} s)",
            )

    @property
    def rollout_steps(self) -> int:
        """Rollout poses after the current one (3.0 s / 0.1 s = 30)."""
        return round(self.prediction_window_s / self.rollout_step_s)

    @property
    def steps_per_period(self) -> int:
        """Rollout steps in one control period (at least 1)."""
        return max(1, round(self.control_period_s / self.rollout_step_s))


class CollisionConfig(Section, frozen=True):
    """When a predicted pose collides (the rejection of Eq 4.2's admissible set)."""

    safety_margin_m: Annotated[
        float,
        NonNegative,
        doc(
            """A pose collides when its clearance is <= robot radius + this margin.  Poses are
        checked every rollout step; between two the robot moves at most v_max·Δt and a
        moving obstacle v_obs·Δt, so any point between is within (1.5 + 0.4)·0.1 / 2 =
        0.095 m of a checked pose: 0.1 m makes "all checked poses free" imply "the swept
        trajectory is free" for the paper's robot and moving obstacle."""
        ),
    ] = 0.1
    margin_relief: Annotated[
        bool,
        doc(
            """Addition: a robot already inside its margin but not touching (a cell sensed late,
        an obstacle closing in) collides only within half its remaining slack, so it can
        drive out instead of braking forever; contact itself is never accepted."""
        ),
    ] = True
    prediction_growth_horizon_s: Annotated[
        float,
        NonNegative,
        doc(
            """Addition (0 = off): each moving obstacle is also grown by its speed × min(t, H),
        the set it could reach if it turned or reversed within H.  1 s still leaves a lane
        beside a 0.4 m disc in a 3-cell corridor (0.4 + 0.4 + 0.1 m margin < 1.5 m).  When
        nothing is free under the grown prediction, the plain one decides."""
        ),
    ] = 1.0


class HeadingConfig(Section, frozen=True):
    """φ: 180° − the angle to the target at the trajectory's end (Eq 4.3)."""

    weight: Annotated[float, NonNegative, doc(_weight_doc + " Paper: c1 = 0.15.")] = 0.15


class ClearanceConfig(Section, frozen=True):
    """δ (κ in Eq 4.7): the trajectory's minimum clearance, capped."""

    weight: Annotated[float, NonNegative, doc(_weight_doc + " Paper: c2 = 0.15.")] = 0.15
    cap_m: Annotated[
        float,
        Positive,
        doc(
            """Open point (how π normalises): clearance beyond 2 m (two cells of the paper's
        maps) stops counting, so the term does not dominate in open space."""
        ),
    ] = 2.0


class VelocityConfig(Section, frozen=True):
    """ϑ: the linear velocity; faster is better (Eq 4.3)."""

    weight: Annotated[float, NonNegative, doc(_weight_doc + " Paper: c3 = 0.2.")] = 0.2


class TargetDistanceConfig(Section, frozen=True):
    """δ_t: distance from the trajectory's end to the target (Eq 4.5), as a score."""

    weight: Annotated[
        float,
        NonNegative,
        doc(_weight_doc + " Paper: c4 = 0.2 (improved DWA); the traditional DWA has no δ_t."),
    ] = 0.2


class GlobalPathConfig(Section, frozen=True):
    """δ_g: distance from the trajectory's end to its nearest next global-path node (Eq 4.6)."""

    weight: Annotated[
        float,
        NonNegative,
        doc(_weight_doc + " Paper: c5 = 0.3 (improved DWA); the traditional DWA has no δ_g."),
    ] = 0.3
    lookahead_m: Annotated[
        float,
        Positive,
        doc(
            """Open point (which nodes are "next"): the nodes ahead of the robot up to this far
        along the path (v_max × window = 1.5 m/s × 3 s), so a trajectory end is never pulled
        toward a later part of the path that merely passes nearby (a U-turn)."""
        ),
    ] = 4.5


class MovingWayConfig(Section, frozen=True):
    """Addition: how far each trajectory's end stays off a moving obstacle's way ahead."""

    weight: Annotated[
        float,
        NonNegative,
        doc(
            """Addition, a safety term (0 = off): without it the DWA sees an oncoming obstacle
        only once every sampled arc collides within 3 s, too late for a robot that
        accelerates at 0.2 m/s² and turns at 0.35 rad/s to step aside."""
        ),
    ] = 0.5
    cap_m: Annotated[float, Positive, doc("Distances beyond this stop counting.")] = 1.5
    horizon_s: Annotated[
        float,
        NonNegative,
        doc("The way an obstacle sweeps in this long after the prediction window."),
    ] = 6.0


class PassiveSafetyConfig(Section, frozen=True):
    """Addition: a command is admissible only if braking right after it is not run into."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: reject every sample whose braking plan (hold it for the window, then
        brake and stand) a moving obstacle predicted at constant velocity runs into; the
        fallbacks decide when that rejects them all."""
        ),
    ] = True


class CriticsConfig(Section, frozen=True):
    """The evaluation terms, in the order of Eq 4.7, then the additions."""

    heading: HeadingConfig = HeadingConfig()
    clearance: ClearanceConfig = ClearanceConfig()
    velocity: VelocityConfig = VelocityConfig()
    target_distance: TargetDistanceConfig = TargetDistanceConfig()
    global_path: GlobalPathConfig = GlobalPathConfig()
    moving_way: MovingWayConfig = MovingWayConfig()
    passive_safety: PassiveSafetyConfig = PassiveSafetyConfig()

    def __post_init__(self) -> None:
        if not any(weight > 0 for weight in self.weights().values()):
            raise ConfigFieldError("weights", self.weights(), "at least one must be positive")

    def weights(self) -> dict[str, float]:
        """Scoring term name → weight, in the order of Eq 4.7 (the additions last)."""
        return {
            "heading": self.heading.weight,
            "clearance": self.clearance.weight,
            "velocity": self.velocity.weight,
            "target_distance": self.target_distance.weight,
            "global_path": self.global_path.weight,
            "moving_way": self.moving_way.weight,
        }


class BrakingPlanConfig(Section, frozen=True):
    """The braking-plan contact test shared by passive safety and the fallbacks."""

    rest_horizon_s: Annotated[
        float,
        NonNegative,
        doc(
            """How long the robot must stand unharmed after its braking plan: 6 s after the
        window, the time the paper's 0.4 m/s obstacle needs to cross the 2.5 m detection
        radius.  Without it a robot may stop on an obstacle's path with the obstacle still
        2 m away, and be hit 5 s later when it can no longer get out of the way."""
        ),
    ] = 6.0
    turn_back_horizon_s: Annotated[
        float,
        NonNegative,
        doc(
            """Addition (0 = off): each obstacle may also turn back now (a back-and-forth route
        ends), held for 3 s.  On 40 random 20×20 scenarios the traditional DWA's collisions
        went from 1 to 0 at the same success rate; 9 s made lanes uncrossable from rest."""
        ),
    ] = 3.0


class SpeedCapLiftConfig(Section, frozen=True):
    """Fallback 1: the navigator's speed cap yields to safety."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: when no capped sample is passively safe and braking would be run into,
        the window is searched again without the navigator's speed cap."""
        ),
    ] = True


class KeptPlanConfig(Section, frozen=True):
    """Fallback 2: keep following the braking plan that made the last command safe."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: the rest of the last passively safe plan (one period less of holding,
        then braking) is checked again and followed when no new sample is safe; toward a
        wall each new whole-window sample may be unsafe while the old plan is not."""
        ),
    ] = True


class EscapeSearchConfig(Section, frozen=True):
    """Fallback 3: plans over the whole velocity space, held 1–3 s, then braking."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: when no window sample is safe and braking would be run into, look for
        a way out the window cannot express: ramp toward any (v, w) at the acceleration
        limits, hold it, then brake.  Shorter holds come first (the least committing)."""
        ),
    ] = True
    v_samples: Annotated[int, Meta(ge=1), doc("Target linear velocities, v_min..v_max.")] = 7
    w_samples: Annotated[int, Meta(ge=1), doc("Target yaw rates, −w_max..w_max.")] = 9
    holds_s: Annotated[
        tuple[float, ...],
        doc("Hold times searched, in order: 7 × 9 × 3 = 189 plans, only when nothing is safe."),
    ] = (1.0, 2.0, 3.0)

    def __post_init__(self) -> None:
        if not self.holds_s or any(not hold > 0 for hold in self.holds_s):
            raise ConfigFieldError("holds_s", list(self.holds_s), "must be positive hold times")


class DelayedContactConfig(Section, frozen=True):
    """Fallback 4: when braking is run into too, the sample touched latest, with most room."""

    enabled: Annotated[
        bool,
        doc(
            """Addition: when no sample is safe and braking now would be hit (the obstacle
        drives into the robot), braking is no escape: take the sample whose braking plan is
        touched latest (it moves out of the way), the most room deciding among them."""
        ),
    ] = True


class FallbacksConfig(Section, frozen=True):
    """What happens when nothing is admissible, in chain order; braking always ends it."""

    speed_cap_lift: SpeedCapLiftConfig = SpeedCapLiftConfig()
    kept_braking_plan: KeptPlanConfig = KeptPlanConfig()
    escape_search: EscapeSearchConfig = EscapeSearchConfig()
    delayed_contact: DelayedContactConfig = DelayedContactConfig()


class ConfigFieldError(ValueError):
    """A value a section cannot use; ``str()`` is ``field: problem (got value)``."""

    def __init__(self, field: str, value: object, problem: str) -> None:
        self.field, self.value, self.problem = field, value, problem
        super().__init__(f"{field}: {problem} (got {value!r})")
