"""Closed loop on the shipped scenarios: the improved DWA arrives, neither variant collides."""

from __future__ import annotations

import msgspec
import pytest

from antnav.navigation import navigate
from services.global_planner.planner import plan
from services.local_planner.config import PlannerConfig
from services.local_planner.navigator import Navigator
from sim.scenario import (
    SCENARIO_DIR,
    build_world,
    load_scenario,
    randomized_phases,
    scenario_grid,
    start_cell,
    start_pose,
)

SHIPPED = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


@pytest.mark.parametrize("name", SHIPPED)
def test_improved_dwa_reaches_every_shipped_scenario_without_collision(name: str) -> None:
    outcome = navigate(load_scenario(SCENARIO_DIR / f"{name}.toml"), "improved")
    assert outcome.collisions == 0, outcome.reason
    assert outcome.reached, outcome.reason


@pytest.mark.parametrize("name", SHIPPED)
def test_traditional_dwa_never_collides_on_a_shipped_scenario(name: str) -> None:
    outcome = navigate(load_scenario(SCENARIO_DIR / f"{name}.toml"), "traditional")
    assert outcome.collisions == 0, outcome.reason


@pytest.mark.parametrize("name", ["paper-20x20-dynamic", "paper-30x30-dynamic"])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_improved_dwa_reaches_paper_scenarios_for_other_phases_and_seeds(name: str, k: int) -> None:
    scenario = randomized_phases(load_scenario(SCENARIO_DIR / f"{name}.toml"), k)
    outcome = navigate(scenario, "improved", seed=k)
    assert outcome.collisions == 0, outcome.reason
    assert outcome.reached, outcome.reason


@pytest.mark.parametrize(
    "name", ["corridor-oncoming", "u-trap", "wall-blocks-path", "paper-30x30-dynamic"]
)
def test_traditional_dwa_reaches_the_scenarios_it_can(name: str) -> None:
    outcome = navigate(load_scenario(SCENARIO_DIR / f"{name}.toml"), "traditional")
    assert outcome.collisions == 0, outcome.reason
    assert outcome.reached, outcome.reason


@pytest.mark.parametrize("name", ["paper-20x20-dynamic", "paper-30x30-dynamic"])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_traditional_dwa_never_collides_for_other_phases_and_seeds(name: str, k: int) -> None:
    scenario = randomized_phases(load_scenario(SCENARIO_DIR / f"{name}.toml"), k)
    assert navigate(scenario, "traditional", seed=k).collisions == 0


@pytest.mark.parametrize(
    ("k", "what"),
    [
        (9, "the rotate-in-place cap left it braking in the square's lane: run over"),
        (16, "slowing into the lane, every new braking plan hit a wall: run over"),
        (0, "the way behind the square counted: it waited at the lane for the whole run"),
    ],
)
def test_traditional_dwa_crosses_the_squares_lane_on_phases_that_once_failed(
    k: int, what: str
) -> None:
    scenario = randomized_phases(load_scenario(SCENARIO_DIR / "paper-20x20-dynamic.toml"), k)
    outcome = navigate(scenario, "traditional", seed=k)
    assert outcome.collisions == 0, what
    assert outcome.reached, f"{what}: {outcome.reason}"


def test_the_improved_dwa_follows_pruned_paths_its_footprint_fits_along() -> None:
    """A 0.3 m robot on the 30×30 map: any-angle pruned segments that graze a corner
    are replaced by the global path there (before: stuck at the first corner, 5/5 phases)."""
    scenario = load_scenario(SCENARIO_DIR / "paper-30x30-dynamic.toml")
    robot = msgspec.structs.replace(scenario.robot, radius_m=0.3)
    outcome = navigate(msgspec.structs.replace(scenario, robot=robot), "improved")
    assert outcome.collisions == 0, outcome.reason
    assert outcome.reached, outcome.reason


def _drive_with(config: PlannerConfig, name: str) -> tuple[str, bool]:
    """navigate()'s loop, with a PlannerConfig: (how it ended, whether it collided)."""
    scenario = load_scenario(SCENARIO_DIR / f"{name}.toml")
    grid = scenario_grid(scenario)
    goal = scenario.goal.cell
    nav = Navigator(grid, goal, scenario.robot, config, scenario.detection_radius_m)
    nav.set_global_path(plan(grid, start_cell(scenario, grid), goal, seed=scenario.seed).path, 0.0)
    pose0 = start_pose(scenario, grid)
    improved = config.variant == "improved"
    world = build_world(
        scenario, theta_rad=nav.initial_heading_rad((pose0.x, pose0.y)) if improved else None
    )
    while world.time_s < scenario.time_limit_s and not world.collided:
        command = nav.step(world.pose, world.time_s, world.sense())
        if command.status in ("reached", "stuck"):
            return command.status, world.collided
        if command.replan_reason is not None:
            start = nav.replan_start(world.pose)
            replanned = plan(nav.known_grid, start, goal, seed=scenario.seed + nav.replans)
            nav.set_global_path(replanned.path, world.time_s, world.pose)
        world.step(command.v_mps, command.w_rps, world.time_s)
    return "time limit", world.collided


@pytest.mark.parametrize("name", ["sample-small", "paper-20x20-dynamic"])
def test_the_papers_improved_dwa_alone_reaches_the_goal(name: str) -> None:
    """PlannerConfig.paper("improved"): Eq 4.7, none of the additions, a working stack."""
    ended, collided = _drive_with(PlannerConfig.paper("improved"), name)
    assert (ended, collided) == ("reached", False)
