"""antnav: improved ACO global planning and improved DWA local planning, as a library, a
command line (``antnav``) and Zenoh services.

The library (:mod:`antnav.api`)::

    from antnav import load_map, plan
    result = plan(load_map("paper-20x20"), start=(0, 0), goal=(19, 19))
    result.length_m, result.path_xy_m

``import antnav`` stays cheap: the names below are imported on first use (the planners
pull in numba and compile or load their kernels).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from antnav.api import (
        FleetNavigation,
        GlobalPlan,
        NavigationRun,
        as_grid,
        load_map,
        load_scenario,
        navigate,
        navigate_fleet,
        plan,
        scenario_from_grid,
    )
    from common.grid import GridError, OccupancyGrid
    from common.map_formats import MapFormatError
    from services.global_planner.planner import NoPathError, PlanTooLargeError
    from sim.scenario import Scenario, ScenarioError

_LAZY: dict[str, str] = {
    "plan": "antnav.api",
    "navigate": "antnav.api",
    "navigate_fleet": "antnav.api",
    "FleetNavigation": "antnav.api",
    "load_map": "antnav.api",
    "load_scenario": "antnav.api",
    "scenario_from_grid": "antnav.api",
    "as_grid": "antnav.api",
    "GlobalPlan": "antnav.api",
    "NavigationRun": "antnav.api",
    "OccupancyGrid": "common.grid",
    "GridError": "common.grid",
    "MapFormatError": "common.map_formats",
    "NoPathError": "services.global_planner.planner",
    "PlanTooLargeError": "services.global_planner.planner",
    "Scenario": "sim.scenario",
    "ScenarioError": "sim.scenario",
}

__all__ = [
    "FleetNavigation",
    "GlobalPlan",
    "GridError",
    "MapFormatError",
    "NavigationRun",
    "NoPathError",
    "OccupancyGrid",
    "PlanTooLargeError",
    "Scenario",
    "ScenarioError",
    "as_grid",
    "load_map",
    "load_scenario",
    "navigate",
    "navigate_fleet",
    "plan",
    "scenario_from_grid",
]


def __getattr__(name: str) -> Any:
    """The library's names, imported when first asked for (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:  # a submodule (``from antnav import cli``) or a typo
        raise AttributeError(f"module 'antnav' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
