"""A fleet in one process (issue 11): `antnav navigate` on a fleet scenario, one loop for all."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import msgspec
import pytest

from antnav.fleet_mission import run_fleet_in_process
from antnav.mission import run_in_process
from antnav.navigation import navigate_fleet
from sim.scenario import SCENARIO_DIR, load_scenario
from sim.shipped import load_named_scenario

REPO = Path(__file__).resolve().parents[2]
FLEET_DIR = SCENARIO_DIR / "fleet"


@pytest.mark.parametrize("name", ["corridor-oncoming", "sample-small"])
def test_a_single_robot_scenario_runs_the_same_as_a_fleet_of_one(name: str) -> None:
    scenario = load_named_scenario(name)
    alone = run_in_process(scenario, "improved", 0, wire=False)
    (robot,) = run_fleet_in_process(scenario, "improved", 0, wire=False).robots
    wall_clock = {"compute_ms_per_step": 0.0}
    assert msgspec.structs.replace(robot.outcome, **wall_clock) == msgspec.structs.replace(
        alone.outcome, **wall_clock
    )
    assert robot.trajectory == alone.trajectory and robot.plans == alone.plans


def test_four_robots_crossing_an_open_hall_all_arrive_without_touching() -> None:
    outcome = navigate_fleet(load_scenario(FLEET_DIR / "fleet-open-crossing.toml"), "improved", 0)
    assert outcome.reached == 4 and outcome.robot_collisions == outcome.obstacle_collisions == 0
    assert [name for name, _ in outcome.robots] == ["north", "south", "west", "east"]
    times = [run.time_to_goal_s for _, run in outcome.robots]
    assert outcome.makespan_s == pytest.approx(max(t for t in times if t is not None))


@pytest.mark.parametrize(
    "name",
    [
        "fleet-circle-swap-4",
        "fleet-circle-swap-8",
        "fleet-corridor-head-on",
        "fleet-doorway-both-ways",
        "fleet-swap-corridor",
    ],
)
def test_classic_multi_robot_cases_end_with_every_robot_home_and_nobody_touched(
    name: str,
) -> None:
    outcome = navigate_fleet(load_scenario(FLEET_DIR / f"{name}.toml"), "improved", 0)
    failed = {n: run.reason for n, run in outcome.robots if not run.reached}
    assert outcome.reached == len(outcome.robots), failed
    assert outcome.robot_collisions == outcome.obstacle_collisions == 0


def test_the_cooperative_fleet_is_deterministic_and_announces_its_trajectories() -> None:
    scenario = load_scenario(FLEET_DIR / "fleet-circle-swap-4.toml")
    first = run_fleet_in_process(scenario, "improved", 0, wire=False)
    again = run_fleet_in_process(scenario, "improved", 0, wire=False)
    assert [r.trajectory for r in first.robots] == [r.trajectory for r in again.robots]
    plans = [m for key, m in first.messages if key.endswith("/r0/local_plan")]
    assert plans and all(p.step_s == 0.1 and p.radius_m == 0.2 for p in plans if p.poses)


def test_a_robot_without_a_goal_ends_at_once_and_stays_an_obstacle() -> None:
    outcome = navigate_fleet(load_scenario(FLEET_DIR / "fleet-parked-robot.toml"), "improved", 0)
    runs = dict(outcome.robots)
    assert runs["parked"].reason == "no goal given" and not runs["parked"].reached
    assert runs["parked"].trajectory_length_m == 0.0
    mover = runs["mover"]
    assert mover.reached and mover.collisions == 0, mover.reason
    # the replan after no progress routed round the parked robot (resting_obstacles)
    assert max(abs(y - 1.5) for _, _, y, *_ in mover.trajectory) >= 0.3 + 0.3 - 1e-9
    assert any((0, 5) in plan or (2, 5) in plan for plan in mover.plans[1:])


def test_navigate_json_for_a_fleet_has_every_robot_and_the_fleet() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "navigate", "--scenario",
         str(FLEET_DIR / "fleet-open-crossing.toml"), "--json"],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    payload = json.loads(done.stdout)
    assert payload["fleet"] == {
        "robots": 4, "reached": 4, "robot_collisions": 0, "obstacle_collisions": 0,
        "makespan_s": pytest.approx(payload["fleet"]["makespan_s"]),
    }  # fmt: skip
    single = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "navigate", "--scenario", "sample-small", "--json"],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    single_keys = set(json.loads(single.stdout))
    for robot in payload["robots"]:
        assert set(robot) == single_keys | {"name"}
        assert robot["reached"] and robot["goal_xy_m"] is not None


def test_animate_is_refused_for_a_fleet_with_a_clear_error(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "navigate", "--scenario",
         str(FLEET_DIR / "fleet-swap-corridor.toml"), "--animate", str(tmp_path / "a.gif")],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 2 and "--plot" in done.stderr and "Traceback" not in done.stderr


def test_on_a_base_that_latches_commands_a_period_late_only_a_compensated_planner_is_safe() -> None:
    """The CPU-saturated realtime machine, emulated: every answer comes after the next
    odometry, so the base drives each period on the command before.  Planning from the
    odometry, the robot meeting the corridor's oncoming obstacle brakes at half the
    deceleration and is hit; planning from where it will be (latency compensation, as the
    realtime service does) it passes as on time."""
    scenario = load_named_scenario("corridor-oncoming")
    (late,) = run_fleet_in_process(scenario, "improved", 0, wire=False, late_base=True).robots
    (compensated,) = run_fleet_in_process(
        scenario, "improved", 0, wire=False, late_base=True, compensate=True
    ).robots
    assert late.outcome.collisions > 0
    assert compensated.outcome.reached and compensated.outcome.collisions == 0
    (on_time,) = run_fleet_in_process(scenario, "improved", 0, wire=False, compensate=True).robots
    (plain,) = run_fleet_in_process(scenario, "improved", 0, wire=False).robots
    assert on_time.trajectory == plain.trajectory  # nothing in flight: nothing changes


def test_the_fleet_acceptance_runner_passes_a_parked_robot_beyond_a_door() -> None:
    """``benchmarks/acceptance/fleet/run.py`` (the outside fleet cases): two robots park
    just beyond a 2-cell door, one each side, while two others cross it; exit 0 when all
    reach without contact, and the row says so."""
    done = subprocess.run(
        [sys.executable, str(REPO / "benchmarks/acceptance/fleet/run.py"),
         "fleet-door-parked-beyond", "fleet-corridor-goal-midway"],
        capture_output=True, text=True, timeout=600, cwd=REPO,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    rows = [line for line in done.stdout.splitlines() if line.startswith("| `")]
    assert [row.split("|")[3].strip() for row in rows] == ["4/4", "2/2"]
    assert all(row.split("|")[4].strip() == "0 / 0" for row in rows)
