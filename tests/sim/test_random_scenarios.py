"""The random-scenario recipe: seeded, solvable, obstacles away from start and goal."""

from __future__ import annotations

import math

import msgspec
import pytest

from common.grid import OccupancyGrid
from services.global_planner.astar import astar
from sim.random_scenarios import random_scenario
from sim.scenario import parse_scenario, scenario_grid
from sim.shipped import load_named_scenario


@pytest.mark.parametrize("base_name", ["paper-20x20-dynamic", "paper-30x30-dynamic"])
@pytest.mark.parametrize("k", range(6))
def test_scenario_k_is_seeded_by_k_and_solvable(base_name: str, k: int) -> None:
    base = load_named_scenario(base_name)
    scenario = random_scenario(base, k)
    assert scenario == random_scenario(base, k)
    assert scenario.name == f"{base_name}-random{k}"
    blocked = scenario_grid(scenario).blocked.copy()
    for added in scenario.added_cells:
        for cell in added.cells:
            blocked[cell] = True
    start = tuple(scenario.start.cell or (0, 0))
    goal = tuple(scenario.goal.cell)
    assert astar(OccupancyGrid(blocked), start, goal) is not None  # type: ignore[arg-type]
    assert len(scenario.moving_obstacles) <= 3
    for obstacle in scenario.moving_obstacles:
        assert obstacle.route_cells is not None
        assert min(math.dist(end, start) for end in obstacle.route_cells) >= 3
        assert min(math.dist(end, goal) for end in obstacle.route_cells) >= 2
        assert 0.2 <= obstacle.speed_mps <= 0.5 and 0.25 <= obstacle.size_m <= 0.45


def test_the_scenarios_differ_and_pass_the_scenario_files_validation() -> None:
    base = load_named_scenario("paper-20x20-dynamic")
    scenarios = [random_scenario(base, k) for k in range(4)]
    assert len({msgspec.json.encode(s.moving_obstacles) for s in scenarios}) == 4
    for scenario in scenarios:  # as a file would be checked: through the decoder
        data = msgspec.to_builtins(scenario)
        text = "\n".join(_toml_lines(data))
        assert parse_scenario(text) == scenario


def _toml_lines(data: dict[str, object]) -> list[str]:
    import json

    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    arrays = {k: v for k, v in data.items() if isinstance(v, list) and v and isinstance(v[0], dict)}
    lines = [
        f"{k} = {json.dumps(v)}"
        for k, v in data.items()
        if k not in tables and k not in arrays and not (isinstance(v, list) and not v)
    ]
    for name, table in tables.items():
        if table:
            lines.append(f"[{name}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in table.items() if v is not None]
    for name, items in arrays.items():
        for item in items:
            lines.append(f"[[{name}]]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in item.items() if v is not None]
    return lines
