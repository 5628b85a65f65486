"""Several robots in one world (:mod:`sim.fleet`, issue 11 item 2)."""

from __future__ import annotations

import math

import pytest

from sim.fleet import ROBOT_ID_BASE, Fleet
from sim.scenario import build_fleet, build_world, parse_scenario

CORRIDOR = """
name = "two"
time_limit_s = 60
[map]
inline = '''
..........
..........
..........
'''
[robot]
radius_m = 0.3
[[robots]]
name = "west"
start = { cell = [1, 1], theta_rad = 0.0 }
goal = { cell = [1, 8] }
[[robots]]
name = "east"
start = { cell = [1, 8], theta_rad = 3.141592653589793 }
goal = { cell = [1, 1] }
radius_m = 0.2
"""


def _fleet(text: str = CORRIDOR) -> Fleet:
    return build_fleet(parse_scenario(text))


def _drive(fleet: Fleet, commands: dict[str, tuple[float, float] | None], periods: int) -> None:
    for _ in range(periods):
        fleet.step(
            {
                name: None if c is None else (c[0], c[1], fleet.time_s)
                for name, c in commands.items()
            }
        )


def test_each_robot_senses_the_others_as_moving_discs_with_their_velocity() -> None:
    fleet = _fleet()
    assert fleet.worlds["west"].sense().moving == []  # 7 m apart, sensors reach 2.5 m
    west, east_world = fleet.worlds["west"], fleet.worlds["east"]
    while east_world.pose.x - west.pose.x - 0.2 > 2.5:  # until east's disc meets the sensor
        _drive(fleet, {"west": (0.5, 0.0), "east": (0.5, 0.0)}, 1)
    assert west.pose.v == pytest.approx(0.5)
    seen = fleet.worlds["west"].sense().moving
    (east,) = seen
    assert east.id == ROBOT_ID_BASE + 1 and east.shape == "disc" and east.size_m == 0.2
    assert east.vx == pytest.approx(-0.5, abs=1e-6) and abs(east.vy) < 1e-6
    assert fleet.worlds["east"].sense().moving[0].id == ROBOT_ID_BASE


def test_two_robots_head_on_collide_together_at_the_same_instant_naming_each_other() -> None:
    fleet = _fleet()
    _drive(fleet, {"west": (0.5, 0.0), "east": (0.5, 0.0)}, 200)
    west, east = fleet.worlds["west"], fleet.worlds["east"]
    assert west.collision is not None and east.collision is not None
    assert west.collision.time_s == pytest.approx(east.collision.time_s)
    assert fleet.collided_with("west") == "east" and fleet.collided_with("east") == "west"
    gap_m = math.hypot(west.pose.x - east.pose.x, west.pose.y - east.pose.y)
    assert gap_m == pytest.approx(0.3 + 0.2, abs=0.06)  # touching, within one sweep sample
    assert gap_m >= 0.3 + 0.2 - 0.06


def test_a_robot_without_commands_brakes_and_stays_an_obstacle() -> None:
    fleet = _fleet()
    _drive(fleet, {"west": None, "east": (0.5, 0.0)}, 200)
    west, east = fleet.worlds["west"], fleet.worlds["east"]
    assert west.pose.v == 0.0 and west.pose.x == pytest.approx(1.5)
    assert east.collided and west.collided
    assert fleet.collided_with("east") == "west"


def test_robots_passing_side_by_side_do_not_touch() -> None:
    text = CORRIDOR.replace("cell = [1, 8], theta_rad", "cell = [2, 8], theta_rad").replace(
        "cell = [1, 1], theta_rad", "cell = [0, 1], theta_rad"
    )
    fleet = _fleet(text)
    _drive(fleet, {"west": (0.5, 0.0), "east": (0.5, 0.0)}, 120)
    assert not fleet.worlds["west"].collided and not fleet.worlds["east"].collided
    assert fleet.worlds["west"].pose.x > fleet.worlds["east"].pose.x  # they passed
    assert fleet.worlds["west"].min_clearance_m == pytest.approx(0.2)  # the map edge, not east


def test_a_fleet_of_one_steps_exactly_as_its_world_alone() -> None:
    scenario = parse_scenario(
        CORRIDOR.split("[[robots]]")[0] + "[start]\ncell = [1, 1]\n[goal]\ncell = [1, 8]\n"
    )
    alone, fleet = build_world(scenario), build_fleet(scenario)
    for k in range(40):
        v, w = 0.8, 0.3 * math.sin(0.2 * k)
        alone.step(v, w, alone.time_s)
        fleet.step({"robot": (v, w, fleet.time_s)})
        assert fleet.worlds["robot"].pose == alone.pose
    assert fleet.worlds["robot"].min_clearance_m == alone.min_clearance_m
    assert fleet.time_s == pytest.approx(alone.time_s)
