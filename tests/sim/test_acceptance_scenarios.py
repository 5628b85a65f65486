"""The acceptance scenarios (``benchmarks/acceptance``) load, and their runner reads its results."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.scenario import load_scenario

ACCEPTANCE = Path(__file__).resolve().parents[2] / "benchmarks" / "acceptance"


@pytest.mark.parametrize("path", sorted(ACCEPTANCE.glob("*.toml")), ids=lambda p: p.stem)
def test_every_acceptance_scenario_loads(path: Path) -> None:
    scenario = load_scenario(path)
    assert scenario.name


def test_there_are_twelve() -> None:
    assert len(list(ACCEPTANCE.glob("*.toml"))) == 12
