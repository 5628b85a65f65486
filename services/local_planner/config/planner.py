"""The root of the local planner's configuration, its presets, and the list of additions.

:class:`PlannerConfig` holds every value the local planner decides that is not a
robot limit (those are :class:`common.robot.RobotLimits`):

* ``window``, ``collision``, ``critics``, ``braking_plan``, ``fallbacks``: the DWA
  (:mod:`services.local_planner.dwa`);
* ``navigator``: the loop around it (:mod:`services.local_planner.navigator`).

Presets
-------
* :meth:`PlannerConfig.paper` is the paper's DWA and nothing else: Eq 4.3
  (traditional, c1..c3 = 0.15, 0.15, 0.2) or Eq 4.7 (improved, c1..c5 = 0.15,
  0.15, 0.2, 0.2, 0.3), every addition switched off.
* :meth:`PlannerConfig.traditional` and :meth:`PlannerConfig.improved` are what
  antnav runs: the same two variants with every addition on.  The paper prints
  no separate weights for the baseline, so the traditional DWA uses c1..c3 as
  printed and c4 = c5 = 0 (renormalising them to sum to 1 scales G by a positive
  constant and cannot change the winner).

What the variants follow (the caller's part, see the navigator): the improved
DWA tracks the pruned path (section 4.2.1) from the Eq 4.4 heading, δ_g over the
unpruned path's nodes ahead; the traditional DWA tracks the unpruned cell path
from a fixed heading.
"""

from typing import Literal

import msgspec

from services.local_planner.config.dwa_sections import (
    BrakingPlanConfig,
    CollisionConfig,
    CriticsConfig,
    FallbacksConfig,
    GlobalPathConfig,
    Section,
    TargetDistanceConfig,
    WindowConfig,
)
from services.local_planner.config.navigator_sections import NavigatorConfig

DWAVariant = Literal["traditional", "improved"]

_ADDITIONS: dict[str, tuple[str, ...]] = {
    "margin_relief": ("collision", "margin_relief"),
    "prediction_growth": ("collision", "prediction_growth_horizon_s"),
    "moving_way": ("critics", "moving_way", "weight"),
    "passive_safety": ("critics", "passive_safety", "enabled"),
    "turn_back_prediction": ("braking_plan", "turn_back_horizon_s"),
    "speed_cap_lift": ("fallbacks", "speed_cap_lift", "enabled"),
    "kept_braking_plan": ("fallbacks", "kept_braking_plan", "enabled"),
    "escape_search": ("fallbacks", "escape_search", "enabled"),
    "delayed_contact": ("fallbacks", "delayed_contact", "enabled"),
    "lookahead": ("navigator", "lookahead", "enabled"),
    "sensing_speed_cap": ("navigator", "sensing_speed_cap", "enabled"),
    "passage_margin": ("navigator", "passage_margin", "enabled"),
    "route_margin": ("navigator", "passage_margin", "from_route"),
    "rotate_in_place": ("navigator", "rotate_in_place", "enabled"),
    "recovery": ("navigator", "recovery", "enabled"),
    "footprint_fitting": ("navigator", "footprint_fitting", "enabled"),
    "room_path": ("navigator", "footprint_fitting", "room_path"),
    "subgoal_room": ("navigator", "subgoal_room", "enabled"),
    "resting_obstacles": ("navigator", "resting_obstacles", "enabled"),
    "cooperation": ("navigator", "cooperation", "enabled"),
}
"""Every behaviour beyond the paper → the field that switches it (False or 0 is off)."""


class PlannerConfig(Section, frozen=True):
    """Everything the local planner decides: the DWA's sections and the navigator's."""

    variant: DWAVariant = "improved"
    window: WindowConfig = WindowConfig()
    collision: CollisionConfig = CollisionConfig()
    critics: CriticsConfig = CriticsConfig()
    braking_plan: BrakingPlanConfig = BrakingPlanConfig()
    fallbacks: FallbacksConfig = FallbacksConfig()
    navigator: NavigatorConfig = NavigatorConfig()

    @classmethod
    def improved(cls) -> "PlannerConfig":
        """Improved DWA, Eq 4.7 (c1..c5 = 0.15, 0.15, 0.2, 0.2, 0.3), every addition on."""
        return cls(variant="improved")

    @classmethod
    def traditional(cls) -> "PlannerConfig":
        """Traditional DWA, Eq 4.3 (c1..c3 as printed, no δ_t or δ_g), every addition on."""
        critics = msgspec.structs.replace(
            CriticsConfig(),
            target_distance=TargetDistanceConfig(weight=0.0),
            global_path=GlobalPathConfig(weight=0.0),
        )
        return cls(variant="traditional", critics=critics)

    @classmethod
    def paper(cls, variant: DWAVariant = "traditional") -> "PlannerConfig":
        """The paper's DWA (section 4.1 or 4.2) with none of the additions."""
        preset = cls.traditional() if variant == "traditional" else cls.improved()
        return preset.without_additions()

    def additions(self) -> dict[str, bool]:
        """Each behaviour beyond the paper → whether it is switched on."""
        return {name: bool(self._field(path)) for name, path in _ADDITIONS.items()}

    def enabled_additions(self) -> list[str]:
        """The names of the additions switched on (none for :meth:`paper`)."""
        return [name for name, on in self.additions().items() if on]

    def variant_additions(self) -> list[str]:
        """The additions that can change what this configuration's variant does.

        The look-ahead shapes the traditional DWA's tracking of the cell path;
        footprint fitting, its room path, the route margin and the sub-goal room
        shape the improved DWA's pruned path.  Every other addition serves both.
        """
        only: dict[str, DWAVariant] = {
            "lookahead": "traditional",
            "footprint_fitting": "improved",
            "room_path": "improved",
            "route_margin": "improved",
            "subgoal_room": "improved",
        }
        return [name for name in _ADDITIONS if only.get(name, self.variant) == self.variant]

    def without(self, *names: str) -> "PlannerConfig":
        """This configuration with the named additions (see :meth:`additions`) switched off."""
        config = self
        for name in names:
            if name not in _ADDITIONS:
                raise KeyError(f"no addition {name!r}; the additions are {', '.join(_ADDITIONS)}")
            path = _ADDITIONS[name]
            off = False if isinstance(self._field(path), bool) else 0.0
            config = _replace_in(config, path, off)  # type: ignore[assignment]
        return config

    def without_additions(self) -> "PlannerConfig":
        """This configuration with every addition switched off."""
        return self.without(*_ADDITIONS)

    def _field(self, path: tuple[str, ...]) -> object:
        value: object = self
        for name in path:
            value = getattr(value, name)
        return value


def _replace_in(struct: msgspec.Struct, path: tuple[str, ...], value: object) -> msgspec.Struct:
    """A copy of ``struct`` with the field at ``path`` (names of nested sections) replaced."""
    head, *rest = path
    if rest:
        value = _replace_in(getattr(struct, head), tuple(rest), value)
    return msgspec.structs.replace(struct, **{head: value})


__all__ = ["DWAVariant", "PlannerConfig"]
