"""The local planner's configuration: frozen, documented msgspec structs, no module globals.

:class:`PlannerConfig` is the root (sections: ``window``, ``collision``,
``critics``, ``braking_plan``, ``fallbacks``, ``navigator``); its presets are
:meth:`~PlannerConfig.paper` (the paper's DWA alone), :meth:`~PlannerConfig.traditional`
and :meth:`~PlannerConfig.improved` (with every addition).  Files are read by
:func:`load_planner_config` and written by :func:`planner_config_toml`.
:class:`DWAConfig` is the older flat form, still accepted everywhere.
"""

from services.local_planner.config.dwa_sections import (
    BrakingPlanConfig,
    ClearanceConfig,
    CollisionConfig,
    ConfigFieldError,
    CriticsConfig,
    DelayedContactConfig,
    EscapeSearchConfig,
    FallbacksConfig,
    GlobalPathConfig,
    HeadingConfig,
    KeptPlanConfig,
    MovingWayConfig,
    PassiveSafetyConfig,
    SpeedCapLiftConfig,
    TargetDistanceConfig,
    VelocityConfig,
    WindowConfig,
)
from services.local_planner.config.files import (
    PRESETS,
    PlannerConfigError,
    load_planner_config,
    planner_config_toml,
)
from services.local_planner.config.legacy import DWAConfig, DWAConfigError, as_planner_config
from services.local_planner.config.navigator_sections import (
    FootprintFittingConfig,
    LookaheadConfig,
    NavigatorConfig,
    PassageMarginConfig,
    ProgressConfig,
    RecoveryConfig,
    RotateInPlaceConfig,
    SensingSpeedCapConfig,
    SubgoalRoomConfig,
    TrackingConfig,
)
from services.local_planner.config.planner import DWAVariant, PlannerConfig

__all__ = [
    "PRESETS",
    "BrakingPlanConfig",
    "ClearanceConfig",
    "CollisionConfig",
    "ConfigFieldError",
    "CriticsConfig",
    "DWAConfig",
    "DWAConfigError",
    "DWAVariant",
    "DelayedContactConfig",
    "EscapeSearchConfig",
    "FallbacksConfig",
    "FootprintFittingConfig",
    "GlobalPathConfig",
    "HeadingConfig",
    "KeptPlanConfig",
    "LookaheadConfig",
    "MovingWayConfig",
    "NavigatorConfig",
    "PassageMarginConfig",
    "PassiveSafetyConfig",
    "PlannerConfig",
    "PlannerConfigError",
    "ProgressConfig",
    "RecoveryConfig",
    "RotateInPlaceConfig",
    "SensingSpeedCapConfig",
    "SpeedCapLiftConfig",
    "SubgoalRoomConfig",
    "TargetDistanceConfig",
    "TrackingConfig",
    "VelocityConfig",
    "WindowConfig",
    "as_planner_config",
    "load_planner_config",
    "planner_config_toml",
]
