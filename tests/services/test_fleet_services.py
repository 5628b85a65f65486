"""A fleet over the bus (issue 11): one simulator, one local planner process per robot.

Each robot's local planner is its own process (``--robot NAME``, liveliness
``local_planner.NAME``); the simulator serves every robot of the scenario in one world
and one lockstep clock.  The outcomes equal the in-process fleet loop's; a robot whose
local planner dies brakes to rest and stays an obstacle while the others go on.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path

import pytest

from antnav.fleet_mission import run_fleet_in_process
from common.bus import LocalHub, open_local_hub, unique_namespace, wait_for_services
from common.messages import MissionOutcome, Odometry
from common.recording import inspect_recording
from common.topics import Topics, local_planner_service
from sim.scenario import SCENARIO_DIR, load_scenario
from tests.services.helpers import REPO, Collector, collect, run_service

CROSSING = SCENARIO_DIR / "fleet" / "fleet-open-crossing.toml"
NAMES = ["north", "south", "west", "east"]
WAIT_S = 240.0
"""Generous: tests wait for events, never measure speed."""


@pytest.fixture
def fleet() -> Iterator[tuple[LocalHub, dict[str, Collector[MissionOutcome]], ExitStack]]:
    """Map server, global planner and one local planner per robot, all ready."""
    with ExitStack() as stack:
        hub = stack.enter_context(open_local_hub(namespace=unique_namespace("fleet")))
        namespace = hub.bus.topics.namespace
        outcomes = {
            name: stack.enter_context(
                collect(hub.session, Topics(namespace, name).outcome, MissionOutcome)
            )
            for name in NAMES
        }
        stack.enter_context(run_service("services.map_server", ["--scenario", str(CROSSING)], hub))
        stack.enter_context(run_service("services.global_planner", [], hub))
        stack.planners = {  # type: ignore[attr-defined]
            name: stack.enter_context(
                run_service(
                    "services.local_planner", ["--scenario", str(CROSSING), "--robot", name], hub
                )
            )
            for name in NAMES
        }
        services = ["map_server", "global_planner", *map(local_planner_service, NAMES)]
        wait_for_services(hub.session, hub.bus.topics, services, WAIT_S)
        yield hub, outcomes, stack


def test_every_robot_has_its_own_process_and_the_outcomes_are_the_in_process_loops(
    fleet: tuple[LocalHub, dict[str, Collector[MissionOutcome]], ExitStack],
) -> None:
    hub, outcomes, stack = fleet
    stack.enter_context(
        run_service("services.simulator", ["--scenario", str(CROSSING), "--until-done"], hub)
    )
    expected = {r.name: r.outcome for r in run_fleet_in_process(load_scenario(CROSSING)).robots}
    for name in NAMES:
        got = outcomes[name].wait_for(lambda m: len(m) >= 1, WAIT_S)[-1]
        assert got.reached, (name, got.reason)
        want = expected[name]
        assert (got.steps, got.collisions, got.replans) == (want.steps, 0, want.replans), name
        assert got.trajectory_length_m == pytest.approx(want.trajectory_length_m, abs=1e-9)


def test_a_robot_whose_planner_dies_brakes_and_stays_while_the_others_arrive(
    fleet: tuple[LocalHub, dict[str, Collector[MissionOutcome]], ExitStack],
) -> None:
    hub, outcomes, stack = fleet
    namespace = hub.bus.topics.namespace
    east_odom = stack.enter_context(collect(hub.session, Topics(namespace, "east").odom, Odometry))
    stack.enter_context(
        run_service("services.simulator", ["--scenario", str(CROSSING), "--until-done"], hub)
    )
    east_odom.wait_for(lambda m: any(o.tick >= 30 for o in m), WAIT_S)
    stack.planners["east"].kill()  # type: ignore[attr-defined]
    for name in ("north", "south", "west"):
        got = outcomes[name].wait_for(lambda m: len(m) >= 1, WAIT_S)[-1]
        assert got.reached and got.collisions == 0, (name, got.reason)
    east = outcomes["east"].wait_for(lambda m: len(m) >= 1, WAIT_S)[-1]
    assert not east.reached and east.collisions == 0 and east.reason == "time limit", east
    at_rest = [o for o in east_odom.messages if o.tick >= 60]
    assert at_rest and all(o.v == 0.0 for o in at_rest[-20:])  # braked and stayed
    assert len({(round(o.x, 6), round(o.y, 6)) for o in at_rest[-20:]}) == 1


def test_antnav_up_starts_one_local_planner_per_robot_and_reports_the_fleet(
    tmp_path: Path,
) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "up", "--scenario", str(CROSSING), "--json",
         "--record", str(tmp_path / "fleet.mcap"), "--log-dir", str(tmp_path / "logs"),
         "--quiet"],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert [robot["name"] for robot in result["robots"]] == NAMES
    assert all(robot["reached"] for robot in result["robots"])
    assert result["fleet"]["reached"] == 4 and result["fleet"]["robot_collisions"] == 0
    assert {f"local_planner.{name}" for name in NAMES} <= set(result["exit_codes"])
    assert set(result["exit_codes"].values()) == {0}
    assert {p.name for p in (tmp_path / "logs").iterdir()} >= {
        f"local_planner.{name}.log" for name in NAMES
    }
    topics = inspect_recording(tmp_path / "fleet.mcap").counts()
    for name in NAMES:  # every robot's topics are in the recording
        assert topics[f"antnav/{name}/cmd_vel"] > 100 and topics[f"antnav/{name}/outcome"] == 1
