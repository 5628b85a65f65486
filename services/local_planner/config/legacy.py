"""``DWAConfig``: the flat configuration of the DWA from before :class:`PlannerConfig`.

Kept so that existing callers (``DWAConfig.improved()``, ``DWAConfig.traditional()``,
``DWAConfig(v_samples=..., w_samples=...)``) keep working unchanged: every
planner and navigator that accepts a :class:`PlannerConfig` also accepts a
``DWAConfig`` and turns it into one with :meth:`DWAConfig.to_planner_config`
(every addition on, as before).  New code should use :class:`PlannerConfig`.
Its defaults are the sections' defaults, so the two cannot drift apart.
"""

from __future__ import annotations

import math

import msgspec

from services.local_planner.config.dwa_sections import (
    BrakingPlanConfig,
    ClearanceConfig,
    CollisionConfig,
    CriticsConfig,
    GlobalPathConfig,
    HeadingConfig,
    TargetDistanceConfig,
    VelocityConfig,
    WindowConfig,
)
from services.local_planner.config.planner import DWAVariant, PlannerConfig

_window = WindowConfig()
_collision = CollisionConfig()
_critics = CriticsConfig()
_braking = BrakingPlanConfig()


class DWAConfigError(ValueError):
    """A DWA configuration value that cannot be used."""


class DWAConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    """The DWA's values in one flat struct (see :class:`PlannerConfig` for each one's reason).

    Weights: ``c1_heading`` (φ, Eq 4.3), ``c2_clearance`` (δ/κ, Eq 4.3/4.7),
    ``c3_velocity`` (ϑ), ``c4_target_distance`` (δ_t, Eq 4.5), ``c5_global_path``
    (δ_g, Eq 4.6) and ``c6_moving_way`` (an addition).  A weight of 0 switches
    its term off.  ``rest_threat_horizon_s`` sets both the braking plans' rest
    horizon and the moving-way term's horizon.
    """

    variant: DWAVariant = "improved"
    prediction_window_s: float = _window.prediction_window_s
    rollout_step_s: float = _window.rollout_step_s
    control_period_s: float = _window.control_period_s
    v_samples: int = _window.v_samples
    w_samples: int = _window.w_samples
    c1_heading: float = _critics.heading.weight
    c2_clearance: float = _critics.clearance.weight
    c3_velocity: float = _critics.velocity.weight
    c4_target_distance: float = _critics.target_distance.weight
    c5_global_path: float = _critics.global_path.weight
    c6_moving_way: float = _critics.moving_way.weight
    clearance_cap_m: float = _critics.clearance.cap_m
    safety_margin_m: float = _collision.safety_margin_m
    prediction_growth_horizon_s: float = _collision.prediction_growth_horizon_s
    rest_threat_horizon_s: float = _braking.rest_horizon_s
    turn_back_horizon_s: float = _braking.turn_back_horizon_s
    global_path_lookahead_m: float = _critics.global_path.lookahead_m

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
        for name in ("prediction_growth_horizon_s", "safety_margin_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise DWAConfigError(f"{name} must be >= 0, got {value}")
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

    def to_planner_config(self) -> PlannerConfig:
        """The same values as a :class:`PlannerConfig`, every addition on."""
        return PlannerConfig(
            variant=self.variant,
            window=WindowConfig(
                control_period_s=self.control_period_s,
                v_samples=self.v_samples,
                w_samples=self.w_samples,
                prediction_window_s=self.prediction_window_s,
                rollout_step_s=self.rollout_step_s,
            ),
            collision=CollisionConfig(
                safety_margin_m=self.safety_margin_m,
                prediction_growth_horizon_s=self.prediction_growth_horizon_s,
            ),
            critics=msgspec.structs.replace(
                _critics,
                heading=HeadingConfig(weight=self.c1_heading),
                clearance=ClearanceConfig(weight=self.c2_clearance, cap_m=self.clearance_cap_m),
                velocity=VelocityConfig(weight=self.c3_velocity),
                target_distance=TargetDistanceConfig(weight=self.c4_target_distance),
                global_path=GlobalPathConfig(
                    weight=self.c5_global_path, lookahead_m=self.global_path_lookahead_m
                ),
                moving_way=msgspec.structs.replace(
                    _critics.moving_way,
                    weight=self.c6_moving_way,
                    horizon_s=self.rest_threat_horizon_s,
                ),
            ),
            braking_plan=BrakingPlanConfig(
                rest_horizon_s=self.rest_threat_horizon_s,
                turn_back_horizon_s=self.turn_back_horizon_s,
            ),
        )


def as_planner_config(config: DWAConfig | PlannerConfig | None) -> PlannerConfig:
    """A :class:`PlannerConfig` from either kind (None: :meth:`PlannerConfig.improved`)."""
    if config is None:
        return PlannerConfig.improved()
    if isinstance(config, DWAConfig):
        return config.to_planner_config()
    return config


__all__ = ["DWAConfig", "DWAConfigError", "as_planner_config"]
