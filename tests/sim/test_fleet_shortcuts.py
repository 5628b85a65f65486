"""The fleet simulator's shortcuts change nothing (sim.fleet, sim.world; issue 11's cost).

A fleet's tick once spent most of its time on every robot's swept check asking every
other robot's arc position one call at a time, and on discs farther than the nearest
shelf.  The shortcuts — one arc call per robot a period, only the robots that may be
nearer than the nearest static obstacle, the grid searched only when it is within
reach, the sensor looking at the appeared cells only — must give the same poses,
clearances, collisions and readings, bit for bit, as the plain way.
"""

from __future__ import annotations

import math
import random

import pytest

from common.robot import Pose
from sim import world as world_module
from sim.collision import cells_meeting_disc
from sim.fleet import Fleet
from sim.random_fleet import random_fleet
from sim.scenario import Scenario, build_fleet, build_world, parse_scenario
from sim.shipped import load_named_scenario

ROOM = """
name = "room"
time_limit_s = 60
[map]
inline = '''
........
........
...##...
........
........
'''
[robot]
radius_m = 0.3
""" + "".join(
    f"""
[[robots]]
name = "r{i}"
start = {{ cell = [{row}, {col}], theta_rad = {theta} }}
"""
    for i, (row, col, theta) in enumerate(
        [(0, 0, 0.0), (0, 7, 3.1), (4, 0, 0.5), (4, 7, 2.5), (1, 3, -1.5), (3, 4, 1.5)]
    )
)


def _plain_arcs(fleet: Fleet) -> None:
    """No precomputed arcs: every position comes from its own call, every robot is asked."""
    fleet._time_column = {}


def _plain_max_speed(fleet: Fleet, name: str) -> float:
    """The fastest other robot, by looking at every one (no top-two list)."""
    return max((abs(m.v_mps) for n, m in fleet.motions.items() if n != name), default=0.0)


def _snapshot(fleet: Fleet) -> list[tuple[object, ...]]:
    rows = []
    for name, world in fleet.worlds.items():
        reading = world.sense()
        cells_seen = sorted(
            cell
            for cell in cells_meeting_disc(world.grid, world.pose.x, world.pose.y,
                                           world.detection_radius_m)
            if cell in set(world.appeared_cells)
        )  # fmt: skip
        assert reading.cells == cells_seen  # what the sensor looked for before the shortcut
        rows.append((name, world.pose, world.min_clearance_m, world.path_length_m,
                     world.collision, fleet.collided_with(name), reading.moving))  # fmt: skip
        world.min_clearance_m = math.inf  # the next row: the nearest miss of the next period
    return rows


def _drive(
    scenario: Scenario, pursue: bool, plain: bool, monkeypatch: pytest.MonkeyPatch
) -> list[list[tuple[object, ...]]]:
    with monkeypatch.context() as patch:
        if plain:
            patch.setattr(Fleet, "_fill_arc_positions", _plain_arcs)
            patch.setattr(Fleet, "max_speed_except", _plain_max_speed)
            contact = world_module.footprint_contact
            patch.setattr(
                world_module,
                "footprint_contact",
                lambda grid, footprints, x, y, r, static_m=None: contact(grid, footprints, x, y, r),
            )
        fleet = build_fleet(scenario)
        rng = random.Random(7)
        names = list(fleet.worlds)
        history = []
        for _ in range(120):
            commands = {}
            for i, name in enumerate(names):  # at random, or after the next robot
                pose, target = fleet.worlds[name].pose, fleet.worlds[names[i - 1]].pose
                bearing = math.atan2(target.y - pose.y, target.x - pose.x) - pose.theta
                turn = math.remainder(bearing, math.tau) if pursue else rng.uniform(-1.5, 1.5)
                speed = 1.0 if pursue else rng.uniform(-0.3, 1.0)
                commands[name] = (speed, turn, fleet.time_s)
            fleet.step(commands)
            history.append(_snapshot(fleet))
        return history


@pytest.mark.parametrize("where", ["warehouse", "room"])
def test_the_shortcuts_give_the_plain_sweeps_results_bit_for_bit(
    where: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    if where == "warehouse":
        scenario = random_fleet("warehouse-64x64", 12, 3, time_limit_s=30.0)
    else:
        scenario = parse_scenario(ROOM)
    fast = _drive(scenario, where == "room", False, monkeypatch)
    plain = _drive(scenario, where == "room", True, monkeypatch)
    assert fast == plain
    last = fast[-1]
    assert any(row[4] is not None for row in last)  # random driving met something
    if where == "room":
        assert any(row[5] is not None for row in last)  # and robots met each other


def test_near_robots_holds_every_robot_within_reach() -> None:
    fleet = build_fleet(parse_scenario(ROOM))
    rng = random.Random(3)
    asked = 0
    for _ in range(40):
        fleet.step({name: (0.8, rng.uniform(-1.0, 1.0), fleet.time_s) for name in fleet.worlds})
        for time_s in list(fleet._time_column):
            x_m, y_m, reach_m = rng.uniform(0, 8), rng.uniform(0, 5), rng.uniform(0.0, 3.0)
            near = set(fleet.near_robots(time_s, (x_m, y_m, reach_m)))
            for name, world in fleet.worlds.items():
                cx, cy = fleet.position_at(name, time_s)
                if math.hypot(cx - x_m, cy - y_m) - world.radius_m <= reach_m:
                    assert name in near
                    asked += 1
    assert asked > 100


def test_the_sensor_reports_the_appeared_cells_the_full_disc_search_finds() -> None:
    world = build_world(load_named_scenario("paper-20x20-dynamic"))
    for _ in range(300):  # 30 s: its grey cells have appeared
        world.step_without_command()
    appeared = set(world.appeared_cells)
    assert appeared
    rng = random.Random(5)
    seen = 0
    for _ in range(400):
        world.pose = Pose(rng.uniform(0.0, 20.0), rng.uniform(0.0, 20.0), 0.0, 0.0, 0.0)
        expected = sorted(
            cell
            for cell in cells_meeting_disc(world.grid, world.pose.x, world.pose.y,
                                           world.detection_radius_m)
            if cell in appeared
        )  # fmt: skip
        assert world.sense().cells == expected
        seen += bool(expected)
    assert seen > 20  # many of the poses see some
