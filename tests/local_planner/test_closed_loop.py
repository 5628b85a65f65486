"""Closed loop on the shipped scenarios: the improved DWA arrives, neither variant collides."""

from __future__ import annotations

import msgspec
import pytest

from antnav.navigation import navigate
from sim.scenario import SCENARIO_DIR, load_scenario, randomized_phases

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
