"""A robot parked at its goal on another's way: passed round, or the mission says why not.

The fleets' stall (warehouse 64×64, 32 robots: 1-2 stalled for good): a robot ends its
mission at its goal and stands there; another one, whose way runs through that spot,
brakes at its margin beside it.  It then turned in place toward its sub-goal behind the
parked robot (into it) and back, its detour aimed across the parked robot's front, and
every replan started in the parked robot's own cell and led through it, until it gave
up as stuck.  These run the fleet in one process as ``antnav navigate`` does
(:func:`antnav.navigation.navigate_fleet`); a robot that cannot pass at all ends its
mission not reached, saying what stands in its way, never in a collision.
"""

from __future__ import annotations

import pytest

from antnav.navigation import navigate_fleet
from sim.scenario.decoding import parse_scenario

# The 2-robot repro: ``antnav random-fleet --robots 2 --seed 0`` on this 14×7 room.
ROOM = """
name = "parked-at-goal-room"
time_limit_s = 300.0
detection_radius_m = 4.0
control_period_s = 0.1
seed = 0

[map]
inline = '''
..............
..............
..............
.....####.....
..............
..............
..............
'''

[[robots]]
name = "r00"
start = { cell = [2, 11], theta_rad = 0.5411271754406379 }
goal = { cell = [5, 4] }

[[robots]]
name = "r01"
start = { cell = [6, 1], theta_rad = 0.33986064851304176 }
goal = { cell = [5, 6] }

[robot]
max_speed_mps = 1.5
min_speed_mps = 0.0
max_yaw_rate_rps = 0.35
accel_mps2 = 0.2
decel_mps2 = 0.5
yaw_accel_rps2 = 0.9
radius_m = 0.25
"""


def aisle(lanes: int, parked: tuple[int, int], goal_col: int) -> str:
    """An aisle ``lanes`` cells wide between walls, 12 cells long; the mover drives along
    row 1 from column 0 to ``goal_col``, and a robot without a goal stands in cell
    ``parked`` (row, column) - the random fleets' 0.25 m robots."""
    rows = "\n".join(["#" * 12] + ["." * 12] * lanes + ["#" * 12])
    return f"""
name = "parked-in-an-aisle"
time_limit_s = 120.0
detection_radius_m = 4.0

[map]
inline = '''
{rows}
'''

[robot]
radius_m = 0.25

[[robots]]
name = "mover"
start = {{ cell = [1, 0], theta_rad = 0.0 }}
goal = {{ cell = [1, {goal_col}] }}

[[robots]]
name = "parked"
start = {{ cell = [{parked[0]}, {parked[1]}], theta_rad = 0.0 }}
"""


def test_a_robot_parked_at_its_goal_in_a_room_is_passed_round() -> None:
    outcome = navigate_fleet(parse_scenario(ROOM), "improved", 0)
    reasons = {name: run.reason for name, run in outcome.robots}
    assert outcome.reached == 2, reasons
    assert outcome.robot_collisions == 0 and outcome.obstacle_collisions == 0


@pytest.mark.parametrize(
    ("parked", "goal_col"),
    [((1, 7), 9), ((2, 7), 9), ((1, 10), 11)],
    ids=["on-its-lane", "on-the-other-lane", "in-front-of-its-goal-at-the-end"],
)
def test_a_robot_parked_in_a_two_cell_aisle_is_passed_on_its_free_side(
    parked: tuple[int, int], goal_col: int
) -> None:
    outcome = navigate_fleet(parse_scenario(aisle(2, parked, goal_col)), "improved", 0)
    mover = dict(outcome.robots)["mover"]
    assert mover.reached, mover.reason
    assert outcome.robot_collisions == 0 and outcome.obstacle_collisions == 0


def test_a_robot_parked_in_a_one_cell_aisle_stops_the_mission_with_its_reason() -> None:
    outcome = navigate_fleet(parse_scenario(aisle(1, (1, 7), 9)), "improved", 0)
    mover = dict(outcome.robots)["mover"]
    assert not mover.reached
    assert "blocked by an obstacle at rest at (7.50, 1.50) m" in mover.reason
    assert outcome.robot_collisions == 0 and outcome.obstacle_collisions == 0
