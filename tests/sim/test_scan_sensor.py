"""The simulated laser scanner and sensing through it ([sensor] kind = "scan")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.grid import OccupancyGrid
from services.simulator.core import SimulatorCore
from sim.collision import ObstacleFootprint
from sim.scan_sensor import cast_ranges
from sim.scenario import ScenarioError, parse_scenario
from sim.scenario.encoding import scenario_toml

SCENARIO = '''
name = "scan-room"
time_limit_s = 30.0
detection_radius_m = 3.0

[map]
cell_size_m = 0.5
inline = """
..........
..........
..........
..........
..........
..........
"""

[start]
x = 0.75
y = 1.25
theta_rad = 0.0

[goal]
cell = [3, 9]

[sensor]
kind = "scan"
beams = 180
noise_m = 0.0

[[added_cells]]
time_s = 0.0
cells = [[2, 4], [3, 4]]
'''


def test_a_beam_stops_at_the_first_blocked_cell_or_obstacle() -> None:
    blocked = np.zeros((4, 8), dtype=bool)
    blocked[:, 6] = True  # a wall at x 6..7 m
    grid = OccupancyGrid(blocked, 1.0)
    ahead = cast_ranges(grid, [], (1.5, 2.0, 0.0), 10.0, 4)[2]  # beam 2 looks along +x
    assert ahead == pytest.approx(4.5, abs=0.05)
    disc = ObstacleFootprint("disc", 3.5, 2.0, 0.5)
    assert cast_ranges(grid, [disc], (1.5, 2.0, 0.0), 10.0, 4)[2] == pytest.approx(1.5, abs=0.05)
    behind = cast_ranges(grid, [], (1.5, 2.0, 0.0), 1.0, 4)[
        0
    ]  # beam 0 looks back: the edge at 1.5 m
    assert math.isinf(behind)  # beyond the range


def test_a_scan_scenario_reads_its_sensor_table_and_writes_it_back() -> None:
    scenario = parse_scenario(SCENARIO)
    assert (scenario.sensor.kind, scenario.sensor.beams, scenario.sensor.noise_m) == (
        "scan",
        180,
        0.0,
    )
    assert parse_scenario(scenario_toml(scenario)).sensor == scenario.sensor


def test_a_bad_sensor_kind_names_the_field() -> None:
    with pytest.raises(ScenarioError, match="sensor"):
        parse_scenario(SCENARIO.replace('kind = "scan"', 'kind = "sonar"'))


def test_an_appeared_wall_is_sensed_as_blocked_cells_once_the_tracker_confirms_it() -> None:
    core = SimulatorCore(parse_scenario(SCENARIO))
    readings = [core._sensed(k) for k in range(4)]  # the world stands still: same scan
    assert readings[0].cells == [] and readings[0].moving  # first seen: a disc at rest
    assert set(readings[-1].cells) <= {(2, 4), (3, 4)} and readings[-1].cells
    assert core._sensed(3) is readings[-1]  # a re-sent tick is the same reading


def test_the_same_seed_gives_the_same_noisy_readings() -> None:
    noisy = parse_scenario(SCENARIO.replace("noise_m = 0.0", "noise_m = 0.03"))
    first = [SimulatorCore(noisy)._sensed(0) for _ in range(2)]
    assert first[0] == first[1]
