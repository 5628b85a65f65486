"""PlannerConfig: the paper's values, the presets, the additions switch, files; DWAConfig."""

from __future__ import annotations

import tomllib
from pathlib import Path

import msgspec
import pytest

from services.local_planner.config import (
    PRESETS,
    DWAConfig,
    DWAConfigError,
    PlannerConfig,
    PlannerConfigError,
    load_planner_config,
    planner_config_toml,
)

MOVING_WAY_WEIGHT = PlannerConfig().critics.moving_way.weight


def test_defaults_sample_at_least_400_trajectories_over_3_s_at_0_1_s() -> None:
    window = PlannerConfig().window
    assert window.v_samples * window.w_samples >= 400
    assert window.prediction_window_s == 3.0
    assert window.rollout_step_s == 0.1
    assert window.rollout_steps == 30
    assert DWAConfig().rollout_steps == 30


def test_improved_uses_the_five_printed_weights_plus_the_moving_way_safety_term() -> None:
    config = PlannerConfig.improved()
    assert config.variant == "improved"
    assert list(config.critics.weights().values()) == [0.15, 0.15, 0.2, 0.2, 0.3, 0.5]
    assert list(DWAConfig.improved().weights().values()) == list(config.critics.weights().values())


def test_traditional_uses_c1_to_c3_as_printed_and_no_target_or_path_terms() -> None:
    config = PlannerConfig.traditional()
    assert config.variant == "traditional"
    assert list(config.critics.weights().values()) == [0.15, 0.15, 0.2, 0.0, 0.0, MOVING_WAY_WEIGHT]


@pytest.mark.parametrize("variant", ["traditional", "improved"])
def test_the_papers_dwa_is_a_configuration_with_none_of_the_additions(variant: str) -> None:
    paper = PlannerConfig.paper(variant)  # type: ignore[arg-type]
    assert paper.enabled_additions() == []
    assert paper.critics.moving_way.weight == 0.0
    assert not paper.critics.passive_safety.enabled
    assert paper.critics.weights() == {
        **getattr(PlannerConfig, variant)().critics.weights(),
        "moving_way": 0.0,
    }
    shipped = getattr(PlannerConfig, variant)()
    assert all(shipped.additions().values())
    assert shipped.without_additions() == paper


def test_the_flat_dwa_config_is_the_same_configuration_as_the_presets() -> None:
    assert DWAConfig.improved().to_planner_config() == PlannerConfig.improved()
    assert DWAConfig.traditional().to_planner_config() == PlannerConfig.traditional()
    custom = DWAConfig(v_samples=8, w_samples=13, rest_threat_horizon_s=4.0).to_planner_config()
    assert (custom.window.v_samples, custom.window.w_samples) == (8, 13)
    assert custom.braking_plan.rest_horizon_s == custom.critics.moving_way.horizon_s == 4.0


def test_config_round_trips_through_json() -> None:
    config = DWAConfig.traditional()
    assert msgspec.json.decode(msgspec.json.encode(config), type=DWAConfig) == config
    planner = PlannerConfig.paper()
    assert msgspec.json.decode(msgspec.json.encode(planner), type=PlannerConfig) == planner


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_round_trips_through_its_toml_dump(preset: str, tmp_path: Path) -> None:
    config = PRESETS[preset]()
    text = planner_config_toml(config)
    assert load_planner_config(tomllib.loads(text)) == config
    path = tmp_path / "planner.toml"
    path.write_text(text, encoding="utf-8")
    assert load_planner_config(path) == config
    assert "# Paper, section 5.2" in text  # every field says what it is


def test_a_file_overrides_its_preset_table_by_table() -> None:
    config = load_planner_config(
        {"preset": "paper-traditional", "window": {"v_samples": 11}, "critics": {"heading": {}}}
    )
    assert config.window.v_samples == 11
    assert config.window.w_samples == 21
    assert config == msgspec.structs.replace(
        PlannerConfig.paper(), window=msgspec.structs.replace(config.window, v_samples=11)
    )


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"window": {"prediction_window_s": 3.05}}, "p.toml: window.prediction_window_s = 3.05: "),
        ({"window": {"v_samples": 1}}, "p.toml: window.v_samples = 1: expected `int` >= 2"),
        ({"critics": {"heading": {"wieght": 1}}}, "p.toml: critics.heading.wieght = 1: unknown"),
        ({"collision": {"safety_margin_m": float("nan")}}, "collision.safety_margin_m = nan"),
        ({"collision": {"safety_margin_m": -0.1}}, "collision.safety_margin_m = -0.1: expected"),
        ({"fallbacks": {"escape_search": {"holds_s": [1.0, 0.0]}}}, "holds_s = [1.0, 0.0]: must"),
        ({"navigator": {"recovery": {"enabled": "yes"}}}, "navigator.recovery.enabled = 'yes'"),
        ({"variant": "fast"}, "p.toml: variant = 'fast': invalid enum value"),
        ({"preset": "fastest"}, "p.toml: preset = 'fastest': must be one of"),
        (
            {"critics": {name: {"weight": 0.0} for name in PlannerConfig().critics.weights()}},
            "p.toml: critics.weights: at least one must be positive",
        ),
    ],
)
def test_bad_input_fails_with_one_line_naming_source_field_and_value(
    data: dict[str, object], message: str
) -> None:
    with pytest.raises(PlannerConfigError) as error:
        load_planner_config(data, source="p.toml")
    assert message in str(error.value)
    assert "\n" not in str(error.value)


def test_an_unreadable_or_malformed_file_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(PlannerConfigError, match=r"missing\.toml: <file>"):
        load_planner_config(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[window\n", encoding="utf-8")
    with pytest.raises(PlannerConfigError, match=r"broken\.toml: <toml>: TOML syntax error"):
        load_planner_config(broken)


@pytest.mark.parametrize(
    "changes",
    [
        {"prediction_window_s": 0.0},
        {"rollout_step_s": -0.1},
        {"prediction_window_s": 3.05},
        {"v_samples": 1},
        {"c1_heading": -1.0},
        {"safety_margin_m": -0.1},
        {
            "c1_heading": 0.0,
            "c2_clearance": 0.0,
            "c3_velocity": 0.0,
            "c4_target_distance": 0.0,
            "c5_global_path": 0.0,
            "c6_moving_way": 0.0,
        },
    ],
)
def test_unusable_flat_values_are_rejected(changes: dict[str, float]) -> None:
    with pytest.raises(DWAConfigError):
        DWAConfig(**changes)


def test_bad_values_fail_at_decode_with_a_validation_error() -> None:
    with pytest.raises(msgspec.ValidationError):
        msgspec.json.decode(b'{"v_samples": 1}', type=DWAConfig)
    with pytest.raises(msgspec.ValidationError):
        msgspec.json.decode(b'{"window": {"v_samples": 1}}', type=PlannerConfig)


def test_an_unknown_addition_cannot_be_switched_off() -> None:
    with pytest.raises(KeyError, match="no addition 'teleport'"):
        PlannerConfig().without("teleport")
