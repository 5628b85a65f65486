"""antnav as a library: `from antnav import plan, navigate, load_map, load_scenario`."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import antnav
from antnav import (
    GlobalPlan,
    GridError,
    NavigationRun,
    OccupancyGrid,
    ScenarioError,
    load_map,
    load_scenario,
    navigate,
    plan,
    scenario_from_grid,
)

REPO = Path(__file__).resolve().parents[2]


def run_python(code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=300
    )


def test_import_antnav_loads_no_numerics(tmp_path: Path) -> None:
    proc = run_python(
        "import sys, antnav\n"
        "print(sorted(m for m in ('numpy', 'numba', 'matplotlib', 'zenoh') if m in sys.modules))",
        tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_every_public_name_resolves_and_submodules_still_import() -> None:
    for name in antnav.__all__:
        assert getattr(antnav, name) is not None, name
    from antnav import errors

    assert errors.EXIT_BAD_INPUT == 2
    with pytest.raises(AttributeError, match="no_such_name"):
        antnav.no_such_name  # noqa: B018


# --- plan ------------------------------------------------------------------------------


@pytest.fixture
def wall() -> np.ndarray:
    """4 × 8 cells, a wall in column 3 with a gap in the bottom row."""
    blocked = np.zeros((4, 8), dtype=bool)
    blocked[0:3, 3] = True
    return blocked


def test_plan_on_a_numpy_grid_between_points_in_metres(wall: np.ndarray) -> None:
    result = plan(
        wall, start_xy_m=(10.1, 0.9), goal_xy_m=(11.9, 0.9), cell_size_m=0.25,
        origin_xy_m=(10.0, 0.0), algorithm="astar",
    )  # fmt: skip
    assert isinstance(result, GlobalPlan)
    assert result.path[0] == (0, 0) and result.path[-1] == (0, 7)
    assert result.path_xy_m[0] == (10.125, 0.875)
    assert result.path_xy_m[-1] == (11.875, 0.875)
    assert result.length_cells == pytest.approx(3 + 5 * math.sqrt(2))  # down, through, up
    assert result.length_m == pytest.approx(0.25 * result.length_cells)
    assert result.pruned_length_m <= result.length_m
    assert len(result.pruned_path_xy_m) == len(result.pruned_path)
    assert result.convergence_iteration is None


def test_plan_on_an_occupancy_grid_between_cells(wall: np.ndarray) -> None:
    grid = OccupancyGrid(wall, 2.0)
    result = plan(grid, start=(0, 0), goal=(0, 7), seed=3, iterations=5, ants=4)
    assert result.algorithm == "improved-aco"
    assert result.length_m == pytest.approx(2.0 * result.length_cells)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"start_xy_m": (2.0, 0.5), "goal": (0, 7)}, GridError, r"start_xy_m \(2, 0.5\) m is off"),
        ({"start": (0, 0), "goal_xy_m": (0.8, 0.9)}, GridError, r"in blocked cell \(0, 3\)"),
        ({"start": (0, 0), "goal": (0, 3)}, GridError, r"goal cell \(0, 3\) is blocked"),
        ({"start": (0, 0), "start_xy_m": (0.1, 0.1), "goal": (0, 7)}, ValueError, "exactly one"),
        ({"goal": (0, 7)}, ValueError, "exactly one"),
    ],
)
def test_plan_refuses_bad_ends_with_typed_errors(
    wall: np.ndarray, kwargs: dict[str, object], error: type[Exception], match: str
) -> None:
    with pytest.raises(error, match=match):
        plan(wall, cell_size_m=0.25, algorithm="astar", **kwargs)  # type: ignore[arg-type]


def test_a_grid_keeps_its_own_placement_and_an_array_must_be_boolean(wall: np.ndarray) -> None:
    with pytest.raises(ValueError, match="own cell size"):
        plan(OccupancyGrid(wall), start=(0, 0), goal=(0, 7), cell_size_m=0.5)
    with pytest.raises(GridError, match="boolean"):
        plan(wall.astype(int), start=(0, 0), goal=(0, 7))


# --- maps, scenarios, navigate -----------------------------------------------------------


def test_load_map_and_load_scenario_take_shipped_names() -> None:
    assert load_map("paper-20x20").shape == (20, 20)
    assert load_map("paper-20x20", cell_size_m=0.5).cell_size_m == 0.5
    assert load_scenario("sample-small").name == "sample-small"
    with pytest.raises(ScenarioError, match="no such scenario"):
        load_scenario("no-such-scenario")


def test_navigate_a_scenario_made_from_a_numpy_grid(wall: np.ndarray) -> None:
    scenario = scenario_from_grid(
        wall, start_xy_m=(0.5, 3.5), goal=(0, 7), time_limit_s=60.0, name="wall"
    )
    run = navigate(scenario)
    assert isinstance(run, NavigationRun)
    assert run.reached, run.reason
    assert run.scenario == "wall"
    assert run.trajectory_xy_m[0] == (0.5, 3.5)
    assert run.global_path[0] == (0, 0) and run.global_path[-1] == (0, 7)
    assert run.global_path_xy_m[-1] == (7.5, 3.5)
    assert math.dist(run.trajectory_xy_m[-1], (7.5, 3.5)) < 0.5


def test_a_scenario_cannot_hold_a_map_origin(wall: np.ndarray) -> None:
    with pytest.raises(ValueError, match="origin"):
        scenario_from_grid(OccupancyGrid(wall, 1.0, (5.0, 0.0)), start=(0, 0), goal=(0, 7))
    with pytest.raises(ScenarioError, match="blocked"):
        scenario_from_grid(wall, start=(0, 3), goal=(0, 7))


# --- the README's example, exactly as written -----------------------------------------------


def readme_library_example() -> tuple[str, str]:
    """The first ``python`` block under ``## Library`` and the output block after it."""
    readme = (REPO / "README.md").read_text()
    section = readme.split("\n## Library\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```(\w*)\n(.*?)```", section, flags=re.DOTALL)
    code = next(body for lang, body in blocks if lang == "python")
    output = blocks[[body for _, body in blocks].index(code) + 1][1]
    return code, output


def test_the_readme_library_example_runs_and_prints_what_it_says(tmp_path: Path) -> None:
    code, expected = readme_library_example()
    proc = run_python(code, tmp_path)  # any folder: the installed packages, no checkout paths
    assert proc.returncode == 0, proc.stderr
    printed, shown = proc.stdout.splitlines(), expected.splitlines()
    assert len(printed) == len(shown), proc.stdout
    assert printed[:-1] == shown[:-1]  # the plans are deterministic
    # A whole run: its numbers move with the local planner's tuning, its shape does not.
    assert re.fullmatch(r"True \d+\.\d+ s, \d+\.\d\d m", printed[-1]), printed[-1]
    assert shown[-1].split()[0] == "True"


def test_navigate_fleet_runs_every_robot_and_navigate_refuses_a_fleet() -> None:
    from antnav import navigate_fleet

    crossing = "sim/scenarios/fleet/fleet-open-crossing.toml"
    fleet = navigate_fleet(str(REPO / crossing))
    assert list(fleet.robots) == ["north", "south", "west", "east"]
    assert fleet.reached == 4 and fleet.robot_collisions == 0 and fleet.makespan_s > 0
    north = fleet.robots["north"]
    assert north.reached and north.trajectory_xy_m[0] == pytest.approx((7.5, 12.5))
    with pytest.raises(ValueError, match="navigate_fleet"):
        navigate(str(REPO / crossing))
