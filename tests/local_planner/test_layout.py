"""The DWA's modules: configuration lives in PlannerConfig, not in module globals; short files."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "services" / "local_planner"
PLANNER_PACKAGES = ("behaviours", "config", "critics", "fallbacks")
PLANNER_FILES = (
    "braking_plans", "distance_field", "dwa", "free_space", "kernels", "navigator", "result",
    "rollout", "rollout_reference", "tracking", "window",
)  # fmt: skip
"""The planner itself; the service shell around it (core, service, ...) is not listed."""

PLANNER_MODULES = sorted(
    [PACKAGE / f"{name}.py" for name in PLANNER_FILES]
    + [path for package in PLANNER_PACKAGES for path in (PACKAGE / package).glob("*.py")]
)

PROTOCOL_CONSTANTS = {
    "MOVING_COLUMNS",  # the packed moving-obstacle layout shared by the kernels
    "MOVING_SHAPE_DISC",
    "MOVING_SHAPE_SQUARE",
    "STRAIGHT_YAW_RATE_RPS",  # below it sin(x)/x is 1 to machine precision: not a tuning
    "PRESETS",  # the names a configuration file may start from
    "TERM_NAMES",  # derived from TermScores
    "FUSED_TERMS",  # the compiled scoring pass's term layout
    "FUSED_CRITICS",  # the critic classes it computes
}


def _module_constants(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = []
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if isinstance(node, ast.AnnAssign):
            targets = [node.target]
        names += [t.id for t in targets if isinstance(t, ast.Name)]
    return [n for n in names if n.lstrip("_").isupper() and n not in PROTOCOL_CONSTANTS]


@pytest.mark.parametrize("path", PLANNER_MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_planner_module_holds_a_tuning_constant_or_switch_at_module_level(path: Path) -> None:
    allowed_tolerances = {"_GAP_TOL_CELLS", "_SAME_VALUE_TOL", "_ADDITIONS", "_AT", "_MISSING"}
    assert set(_module_constants(path)) <= allowed_tolerances


@pytest.mark.parametrize("path", PLANNER_MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_planner_module_stays_under_450_lines(path: Path) -> None:
    assert len(path.read_text(encoding="utf-8").splitlines()) <= 450
