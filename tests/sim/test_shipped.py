"""Scenarios and maps by name: a file path, or the name of a file antnav ships."""

from __future__ import annotations

from pathlib import Path

import pytest

from common.data import paper_map_path
from common.map_formats import MapFormatError
from sim.scenario import SCENARIO_DIR, ScenarioError
from sim.shipped import (
    UnknownScenarioError,
    load_named_map,
    load_named_scenario,
    resolve_map,
    resolve_scenario,
    shipped_map_names,
    shipped_scenario_names,
)


def test_the_paper_maps_and_scenarios_are_shipped() -> None:
    assert {"paper-20x20", "paper-30x30"} <= set(shipped_map_names())
    assert {"paper-20x20-dynamic", "sample-small", "u-trap"} <= set(shipped_scenario_names())


def test_a_name_resolves_to_the_shipped_file() -> None:
    assert resolve_scenario("u-trap") == SCENARIO_DIR / "u-trap.toml"
    assert resolve_map("paper-20x20") == paper_map_path("20x20")
    assert load_named_map("paper-30x30").shape == (30, 30)
    assert load_named_scenario("sample-small").name == "sample-small"


def test_a_path_stays_a_path_even_when_missing() -> None:
    assert resolve_scenario("x.toml") == Path("x.toml")
    assert resolve_map("maps/office") == Path("maps/office")


def test_a_file_in_the_working_folder_wins_over_a_shipped_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    Path("paper-20x20").write_text("..\n..\n")
    assert resolve_map("paper-20x20") == Path("paper-20x20")
    assert load_named_map("paper-20x20").shape == (2, 2)


def test_an_unknown_scenario_name_is_a_scenario_error_listing_the_shipped_ones() -> None:
    with pytest.raises(ScenarioError) as err:
        resolve_scenario("no-such-scenario")
    assert isinstance(err.value, UnknownScenarioError)
    assert str(err.value).startswith(
        "no-such-scenario: no such scenario file or shipped scenario (shipped: corridor-oncoming,"
    )
    assert err.value.field == "<file>"


def test_an_unknown_map_name_is_a_map_format_error_listing_the_shipped_ones() -> None:
    with pytest.raises(
        MapFormatError, match=r"^office: no such map file or shipped map \(shipped: "
    ):
        load_named_map("office")
