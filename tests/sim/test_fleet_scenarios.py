"""Scenarios with several robots (``[[robots]]``, issue 11 item 1)."""

from __future__ import annotations

import pytest

from sim.scenario import ScenarioError, parse_scenario

MAP = """
name = "fleet"
time_limit_s = 60
[map]
inline = '''
......
......
..##..
......
'''
"""

TWO = (
    MAP
    + """
[[robots]]
name = "r1"
start = { cell = [0, 0], theta_rad = 0.0 }
goal = { cell = [3, 5] }
[[robots]]
name = "r2"
start = { x = 5.5, y = 0.5 }
radius_m = 0.3
"""
)


def test_a_fleet_has_named_robots_each_with_its_own_view() -> None:
    scenario = parse_scenario(TWO)
    assert scenario.is_fleet and [r.name for r in scenario.fleet()] == ["r1", "r2"]
    r1, r2 = scenario.for_robot("r1"), scenario.for_robot("r2")
    assert r1.goal_spec().cell == (3, 5) and r1.start_spec().cell == (0, 0)
    assert r2.goal is None and r2.robot.radius_m == 0.3 and r1.robot.radius_m == 0.0
    assert not r1.is_fleet
    with pytest.raises(ScenarioError, match="no \\[goal\\]"):
        r2.goal_spec()
    with pytest.raises(KeyError, match="r3"):
        scenario.for_robot("r3")
    with pytest.raises(ScenarioError, match="fleet"):
        scenario.start_spec()


def test_a_single_robot_file_without_a_goal_takes_its_goals_at_runtime() -> None:
    scenario = parse_scenario(MAP + "[start]\ncell = [0, 0]\n")
    assert scenario.goal is None and scenario.fleet()[0].goal is None
    with pytest.raises(ScenarioError, match="at runtime"):
        scenario.goal_spec()


def test_the_single_robot_form_is_a_fleet_of_one_named_robot() -> None:
    scenario = parse_scenario(MAP + "[start]\ncell = [0, 0]\n[goal]\ncell = [3, 5]\n")
    assert not scenario.is_fleet
    (only,) = scenario.fleet()
    assert only.name == "robot" and only.goal is not None and only.goal.cell == (3, 5)
    assert scenario.for_robot("robot") is scenario


@pytest.mark.parametrize(
    ("tables", "field", "words"),
    [
        ("", "start", "[[robots]]"),
        (
            '[start]\ncell = [0, 0]\n[[robots]]\nname = "a"\nstart = { cell = [1, 1] }\n',
            "start",
            "remove [start]",
        ),
        ('[[robots]]\nname = "a/b"\nstart = { cell = [1, 1] }\n', "robots[0].name", "'/'"),
        ('[[robots]]\nname = "map"\nstart = { cell = [1, 1] }\n', "robots[0].name", "reserved"),
        ('[[robots]]\nname = ""\nstart = { cell = [1, 1] }\n', "robots[0].name", "empty"),
        (
            '[[robots]]\nname = "a"\nstart = { cell = [0, 0] }\n'
            '[[robots]]\nname = "a"\nstart = { cell = [3, 5] }\n',
            "robots[1].name",
            "already",
        ),
        ('[[robots]]\nname = "a"\nstart = { cell = [2, 2] }\n', "robots[0].start.cell", "blocked"),
        (
            '[[robots]]\nname = "a"\nstart = { cell = [0, 0] }\ngoal = { cell = [2, 3] }\n',
            "robots[0].goal.cell",
            "blocked",
        ),
        (
            '[[robots]]\nname = "a"\nstart = { cell = [0, 0] }\ngoal = { cell = [9, 9] }\n',
            "robots[0].goal.cell",
            "off the map",
        ),
        (
            '[[robots]]\nname = "a"\nstart = { x = 0.5, y = 0.5 }\nradius_m = 0.3\n'
            '[[robots]]\nname = "b"\nstart = { x = 1.0, y = 0.5 }\nradius_m = 0.3\n',
            "robots[1].start",
            "overlaps the start of robot 'a'",
        ),
        (  # both cannot stand at their goals (found from outside: one reached, one timed out)
            '[[robots]]\nname = "a"\nstart = { cell = [0, 0] }\ngoal = { cell = [3, 5] }\n'
            '[[robots]]\nname = "b"\nstart = { cell = [3, 0] }\ngoal = { cell = [3, 5] }\n',
            "robots[1].goal.cell",
            "overlaps the goal of robot 'a' (centres 0 m apart",
        ),
        (
            '[[robots]]\nname = "a"\nstart = { cell = [0, 0] }\nradius_m = 0.001\n',
            "robots[0].radius_m",
            "point robot",
        ),
        (
            '[[robots]]\nname = "a"\nstart = { cell = [0, 0] }\nspeed = 3\n',
            "robots[0].speed",
            "unknown",
        ),
    ],
)
def test_bad_robots_name_the_table_and_field(tables: str, field: str, words: str) -> None:
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(MAP + tables, source="fleet.toml")
    assert caught.value.field == field, str(caught.value)
    assert words in str(caught.value) and str(caught.value).startswith("fleet.toml: ")
