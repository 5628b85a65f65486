"""Scenarios back to TOML (``sim.scenario.encoding``): every shipped scenario and random
fleets read back equal, and ``antnav random-fleet`` writes files others can run."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import msgspec
import pytest

from sim.random_fleet import random_fleet
from sim.scenario import load_scenario, parse_scenario, shipped_scenarios
from sim.scenario.encoding import scenario_toml

FLEET_DIR = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "fleet"


@pytest.mark.parametrize(
    "path", [*shipped_scenarios(), *sorted(FLEET_DIR.glob("*.toml"))], ids=lambda p: p.stem
)
def test_every_shipped_scenario_reads_back_equal(path: Path, tmp_path: Path) -> None:
    scenario = load_scenario(path)
    copy = tmp_path / "deeper" / path.name
    copy.parent.mkdir()
    copy.write_text(scenario_toml(scenario, copy.parent))
    again = load_scenario(copy)
    if scenario.map.file is not None:  # the same map file, by another relative path
        assert (copy.parent / str(again.map.file)).resolve() == (
            path.parent / scenario.map.file
        ).resolve()
        again = msgspec.structs.replace(again, map=scenario.map)
    assert again == scenario


def test_a_random_fleet_reads_back_equal_with_its_map_relative_to_the_file(
    tmp_path: Path,
) -> None:
    fleet = random_fleet("warehouse-64x64", 12, 3)
    out = tmp_path / "fleet.toml"
    out.write_text(scenario_toml(fleet, tmp_path))
    text = out.read_text()
    assert 'file = "/' not in text  # relative, so the folder can move with its map
    assert "start = { cell = [" in text  # a robot per [[robots]] table, as shipped files
    again = load_scenario(out)
    assert again.robots == fleet.robots and again.robot == fleet.robot
    assert again.seed == fleet.seed and again.name == fleet.name


def test_without_a_folder_the_map_is_absolute_and_odd_strings_survive() -> None:
    fleet = random_fleet("warehouse-64x64", 2, 0)
    odd = msgspec.structs.replace(fleet, name='quote " back\\slash tab\t é')
    text = scenario_toml(odd)
    assert f'file = "{Path(str(fleet.map.file)).resolve()}"' in text
    assert parse_scenario(text, source="odd.toml").name == odd.name


def antnav(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "antnav.cli", *args],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip


def test_random_fleet_command_writes_the_experiments_fleet(tmp_path: Path) -> None:
    out = tmp_path / "f.toml"
    proc = antnav("random-fleet", "--robots", "5", "--seed", "2", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert load_scenario(out).robots == random_fleet("warehouse-64x64", 5, 2).robots
    printed = antnav("random-fleet", "--robots", "5", "--seed", "2", "--time-limit-s", "90")
    assert printed.returncode == 0, printed.stderr
    assert parse_scenario(printed.stdout, source="-").time_limit_s == 90.0


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--robots", "5000"], "r"),
        (["--robots", "2", "--map", "no-such-map"], "no-such-map"),
        (["--robots", "0"], "--robots"),
        (["--robots", "2", "--seed", "-1"], "--seed"),
        (["--robots", "2", "--out", "/proc/no/such/f.toml"], "cannot write"),
    ],
)
def test_random_fleet_command_bad_arguments_are_one_line(args: list[str], says: str) -> None:
    proc = antnav("random-fleet", *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and "Traceback" not in proc.stderr
