"""The DWA's modules: configuration lives in PlannerConfig, not in module globals; short files."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "services" / "local_planner"
HOSTS = {"core.py", "service.py", "__main__.py", "replay_check.py", "robot_file.py"}
"""The service shell around the planner (the bus, the mission loop), not the planner itself."""

PLANNER_MODULES = sorted(
    path for path in PACKAGE.rglob("*.py") if path.name not in HOSTS or path.parent != PACKAGE
)

PROTOCOL_CONSTANTS = {
    "MOVING_COLUMNS",  # the packed moving-obstacle layout shared by the kernels
    "MOVING_SHAPE_DISC",
    "MOVING_SHAPE_SQUARE",
    "STRAIGHT_YAW_RATE_RPS",  # below it sin(x)/x is 1 to machine precision: not a tuning
    "PRESETS",  # the names a configuration file may start from
    "TERM_NAMES",  # derived from TermScores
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
