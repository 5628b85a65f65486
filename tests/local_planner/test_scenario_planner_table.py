"""A scenario's ``[planner]`` table: the local planner's tuning shipped with the scenario."""

from __future__ import annotations

from pathlib import Path

import pytest

from antnav.mission import run_in_process
from services.local_planner.config import PlannerConfig
from services.local_planner.core import LocalPlannerSettings
from sim.scenario import ScenarioError, load_scenario, parse_scenario

BASE = """
name = "tuned"
time_limit_s = 60
[map]
inline = \"\"\"
.....
.....
.....
\"\"\"
[start]
cell = [0, 0]
[goal]
cell = [2, 4]
"""


def scenario_text(planner_table: str) -> str:
    return BASE + planner_table


def test_a_scenario_without_a_table_runs_the_variants_preset() -> None:
    settings = LocalPlannerSettings.from_scenario(parse_scenario(BASE), "traditional")
    assert settings.planner_config is None and settings.variant == "traditional"


@pytest.mark.parametrize("variant", ["traditional", "improved"])
def test_the_table_is_laid_over_the_preset_of_the_variant_run(variant: str) -> None:
    table = "[planner.window]\nv_samples = 11\n[planner.collision]\nsafety_margin_m = 0.15\n"
    scenario = parse_scenario(scenario_text(table))
    config = LocalPlannerSettings.from_scenario(scenario, variant).planner_config  # type: ignore[arg-type]
    preset = getattr(PlannerConfig, variant)()
    assert config is not None and config.variant == variant
    assert config.window.v_samples == 11 and config.collision.safety_margin_m == 0.15
    assert config.critics == preset.critics and config.fallbacks == preset.fallbacks


def test_preset_paper_starts_from_the_papers_dwa_of_the_variant() -> None:
    scenario = parse_scenario(scenario_text('[planner]\npreset = "paper"\n'))
    config = LocalPlannerSettings.from_scenario(scenario, "improved").planner_config
    assert config == PlannerConfig.paper("improved")


@pytest.mark.parametrize(
    ("table", "field", "words"),
    [
        ("[planner.window]\nbogus = 3\n", "planner.window.bogus", "unknown field"),
        ("[planner.window]\nv_samples = -2\n", "planner.window.v_samples", ">="),
        ('[planner]\nvariant = "traditional"\n', "planner.variant", "--planner"),
        ('[planner]\npreset = "improved"\n', "planner.preset", '"paper"'),
        ("[planner]\nwindow = 3\n", "planner.window", "expected"),
    ],
)
def test_a_bad_table_is_refused_at_load_naming_file_and_field(
    table: str, field: str, words: str, tmp_path: Path
) -> None:
    path = tmp_path / "tuned.toml"
    path.write_text(scenario_text(table))
    with pytest.raises(ScenarioError) as caught:
        load_scenario(path)
    message = str(caught.value)
    assert caught.value.field == field
    assert message.startswith(f"{path}: {field}") and words in message
    assert "\n" not in message


def test_the_table_changes_the_mission_and_an_explicit_config_replaces_it() -> None:
    """Fewer samples per step with a coarser window; ``config`` (``--planner-config``) wins."""
    tuned = parse_scenario(scenario_text("[planner.window]\nv_samples = 5\nw_samples = 5\n"))
    plain = parse_scenario(BASE)
    tuned_run = run_in_process(tuned, "improved", seed=0)
    plain_run = run_in_process(plain, "improved", seed=0)
    assert tuned_run.outcome.samples_per_step < plain_run.outcome.samples_per_step
    replaced = run_in_process(tuned, "improved", seed=0, config=PlannerConfig.improved())
    assert replaced.outcome.samples_per_step == plain_run.outcome.samples_per_step
