"""A fleet over the bus beyond lockstep (issue 11): realtime, goals at runtime, several
robots in one local planner process, ``antnav up --secure``.

Real processes on a private hub (the fixture of :mod:`tests.services.test_fleet_services`:
map server, global planner and one local planner per robot of the open crossing).  In
realtime every robot is stepped each period with the newest command of its planner; a
robot whose planner is killed brakes as its base's timeout says and stays, while the
others arrive.  With ``--no-scenario-goal`` every robot stands until ``antnav goal
--robot NAME`` sends it a goal; one robot drives while another stands.  One local planner
process may host several robots (``--robots``), each with its own token, status and
keys, and the lockstep outcomes are those of a process per robot.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from contextlib import ExitStack
from pathlib import Path

import pytest

from antnav.fleet_mission import run_fleet_in_process
from common.bus import LocalHub, open_local_hub, unique_namespace, wait_for_services
from common.messages import MissionOutcome, Odometry, ServiceStatus
from common.topics import Topics, local_planner_service
from services.local_planner.config.files import load_planner_config
from sim.scenario import load_scenario
from tests.services.helpers import REPO, Collector, collect, run_service
from tests.services.test_fleet_services import CROSSING, NAMES, WAIT_S, fleet  # noqa: F401

Fleet = tuple[LocalHub, dict[str, Collector[MissionOutcome]], ExitStack]


def _reached(outcomes: dict[str, Collector[MissionOutcome]], names: list[str]) -> None:
    for name in names:
        got = outcomes[name].wait_for(lambda m: len(m) >= 1, WAIT_S)[-1]
        assert got.reached and got.collisions == 0, (name, got.reason)


def _odometry(hub: LocalHub, stack: ExitStack, name: str) -> Collector[Odometry]:
    return stack.enter_context(
        collect(hub.session, Topics(hub.bus.topics.namespace, name).odom, Odometry)
    )


def _antnav_goal(hub: LocalHub, robot: str, x_m: float, y_m: float) -> dict[str, object]:
    done = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "goal", *hub.bus.cli_args(), "--robot", robot,
         "--x", str(x_m), "--y", str(y_m), "--wait", "--json", "--timeout-s", str(WAIT_S)],
        cwd=REPO, capture_output=True, text=True, timeout=WAIT_S + 60,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    result: dict[str, object] = json.loads(done.stdout)
    return result


def test_in_realtime_every_robot_is_stepped_on_the_wall_clock_and_reaches(
    fleet: Fleet,  # noqa: F811
) -> None:
    hub, outcomes, stack = fleet
    west_odom = _odometry(hub, stack, "west")
    statuses = stack.enter_context(
        collect(hub.session, hub.bus.topics.status("simulator"), ServiceStatus)
    )
    west_planner = stack.enter_context(
        collect(hub.session, hub.bus.topics.status(local_planner_service("west")), ServiceStatus)
    )
    stack.enter_context(
        run_service(
            "services.simulator", ["--scenario", str(CROSSING), "--realtime", "--until-done"], hub
        )
    )
    _reached(outcomes, NAMES)
    # In realtime a robot hears the fleet's plans from the nine map tiles around it.
    seen = west_planner.wait_for(
        lambda m: any(
            s.counters.get("peer_plan_tiles") == 9 and s.counters.get("peer_plans_received", 0)
            for s in m
        ),
        WAIT_S,
    )
    refused = [k for k in seen[-1].counters if k.startswith("foreign:")]
    assert not refused, refused  # its own plan on its tile is no stranger's
    paced = statuses.wait_for(lambda m: "cmd_interval_p99_ms:west" in m[-1].counters, WAIT_S)
    assert all(f"cmd_interval_p50_ms:{name}" in paced[-1].counters for name in NAMES)
    assert all(f"missed_ticks:{name}" in paced[-1].counters for name in NAMES)
    assert all(f"late_commands:{name}" in paced[-1].counters for name in NAMES)
    stamps = [o.stamp.sec + o.stamp.nsec * 1e-9 for o in west_odom.messages]
    ticks = [o.tick for o in west_odom.messages]
    assert ticks == sorted(ticks) and len(set(ticks)) > 100  # one odometry per period
    assert stamps[-1] > 10.0  # simulated seconds: the mission took its time


def test_in_realtime_a_robot_whose_planner_is_killed_brakes_and_stays_while_the_others_arrive(
    fleet: Fleet,  # noqa: F811
) -> None:
    hub, outcomes, stack = fleet
    east_odom = _odometry(hub, stack, "east")
    stack.enter_context(
        run_service("services.simulator", ["--scenario", str(CROSSING), "--realtime"], hub)
    )
    east_odom.wait_for(lambda m: any(o.tick >= 30 and o.v > 0.3 for o in m), WAIT_S)
    stack.planners["east"].kill()  # type: ignore[attr-defined]
    killed_at = east_odom.messages[-1].tick
    _reached(outcomes, ["north", "south", "west"])
    east_odom.wait_for(lambda m: m[-1].tick >= killed_at + 60, WAIT_S)
    at_rest = [o for o in east_odom.messages if o.tick >= killed_at + 40]
    assert at_rest and all(o.v == 0.0 and o.w == 0.0 for o in at_rest)  # braked (<= 3.6 s)
    assert len({(round(o.x, 6), round(o.y, 6)) for o in at_rest}) == 1
    assert not outcomes["east"].messages  # its mission runs on to its time limit


def test_without_scenario_goals_each_robot_stands_until_a_goal_comes_for_it(
    fleet: Fleet,  # noqa: F811
) -> None:
    hub, outcomes, stack = fleet
    north_odom = _odometry(hub, stack, "north")
    stack.enter_context(
        run_service(
            "services.simulator",
            ["--scenario", str(CROSSING), "--realtime", "--no-scenario-goal"],
            hub,
        )
    )
    north_odom.wait_for(lambda m: len(m) >= 1, WAIT_S)
    west = _antnav_goal(hub, "west", 10.5, 9.5)  # across the hall, below north
    assert west["status"] == "reached", west
    [outcome] = outcomes["west"].wait_for(lambda m: len(m) >= 1, WAIT_S)
    assert outcome.reached and outcome.goal_id == west["goal_id"] and outcome.steps > 50
    standing = north_odom.messages
    assert {(o.x, o.y, o.v) for o in standing} == {(standing[0].x, standing[0].y, 0.0)}
    assert {o.tick for o in standing} == {0}  # its tick stands while it has no mission
    assert not any(outcomes[name].messages for name in ("north", "south", "east"))
    north = _antnav_goal(hub, "north", 7.5, 9.5)
    assert north["status"] == "reached", north
    [later] = outcomes["north"].wait_for(lambda m: len(m) >= 1, WAIT_S)
    assert later.reached and later.goal_id == north["goal_id"]


def counted_commands(name: str, namespace: str, statuses: list[ServiceStatus]) -> bool:
    """Whether robot ``name``'s planner has reported over 100 commands published."""
    service, key = local_planner_service(name), f"published:{namespace}/{name}/cmd_vel"
    return any(s.service == service and s.counters.get(key, 0) > 100 for s in statuses)


def test_one_local_planner_process_hosts_several_robots_as_separate_processes_would(
    tmp_path: Path,
) -> None:
    # Anonymous robots (no announced trajectories): a peer's LocalPlan travels as telemetry,
    # so over the bus it may come after the next tick; without it lockstep is exact.
    tuning = tmp_path / "anonymous.toml"
    tuning.write_text("[navigator.cooperation]\nenabled = false\n")
    with ExitStack() as stack:
        hub = stack.enter_context(open_local_hub(namespace=unique_namespace("fleet-hosted")))
        namespace = hub.bus.topics.namespace
        outcomes = {
            name: stack.enter_context(
                collect(hub.session, Topics(namespace, name).outcome, MissionOutcome)
            )
            for name in NAMES
        }
        statuses = stack.enter_context(
            collect(hub.session, hub.bus.topics.all_status, ServiceStatus)
        )
        stack.enter_context(run_service("services.map_server", ["--scenario", str(CROSSING)], hub))
        stack.enter_context(run_service("services.global_planner", [], hub))
        hosted = stack.enter_context(
            run_service(
                "services.local_planner",
                [
                    "--scenario",
                    str(CROSSING),
                    "--robots",
                    ",".join(NAMES),
                    "--planner-config",
                    str(tuning),
                ],
                hub,
            )
        )
        planners = [local_planner_service(name) for name in NAMES]
        wait_for_services(hub.session, hub.bus.topics, ["map_server", *planners], WAIT_S)
        stack.enter_context(
            run_service("services.simulator", ["--scenario", str(CROSSING), "--until-done"], hub)
        )
        fleet_run = run_fleet_in_process(
            load_scenario(CROSSING), config=load_planner_config(tuning)
        )
        expected = {r.name: r.outcome for r in fleet_run.robots}
        for name in NAMES:
            got = outcomes[name].wait_for(lambda m: len(m) >= 1, WAIT_S)[-1]
            want = expected[name]
            assert got.reached, (name, got.reason)
            assert (got.steps, got.replans) == (want.steps, want.replans), name
            assert got.trajectory_length_m == pytest.approx(want.trajectory_length_m, abs=1e-9)
        reporting = {s.service for s in statuses.messages}
        assert set(planners) <= reporting  # each robot's own status
        for name in NAMES:  # its status (twice a second) comes to count the whole mission
            statuses.wait_for(functools.partial(counted_commands, name, namespace), WAIT_S)
    assert hosted.stderr().count("DWA kernels ready") == 1  # one warm-up for the process


def test_antnav_up_runs_a_secure_realtime_fleet_with_two_robots_per_process(
    tmp_path: Path,
) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "up", "--scenario", str(CROSSING), "--secure",
         "--realtime", "--robots-per-process", "2", "--json", "--no-record", "--quiet",
         "--log-dir", str(tmp_path / "logs")],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    # the simulator's last status comes while it holds its token: no stranger's to refuse
    assert "ignored a message" not in done.stderr, done.stderr
    result = json.loads(done.stdout)
    assert [robot["name"] for robot in result["robots"]] == NAMES
    assert all(robot["reached"] for robot in result["robots"])
    assert result["fleet"] == {"robots": 4, "reached": 4, "robot_collisions": 0,
                               "obstacle_collisions": 0,
                               "makespan_s": result["fleet"]["makespan_s"]}  # fmt: skip
    assert set(result["exit_codes"]) >= {"local_planners.1", "local_planners.2", "simulator"}
    assert set(result["exit_codes"].values()) == {0}
    cost = result["cost"]  # as the simulator saw the commands come; the planners' CPU
    assert sorted(cost["robots"]) == sorted(NAMES)
    for name in NAMES:
        robot = cost["robots"][name]
        assert 50 <= robot["cmd_interval_p50_ms"] <= robot["cmd_interval_p99_ms"]
        assert 0 < robot["planner_cpu_percent"] < 100
    assert cost["cmd_interval_p99_ms_max"] == max(
        cost["robots"][name]["cmd_interval_p99_ms"] for name in NAMES
    )
    shared = cost["services_cpu_percent"]  # two robots share a process, and its CPU
    assert cost["robots"][NAMES[0]]["planner_cpu_percent"] == pytest.approx(
        shared["local_planners.1"] / 2
    )
    assert set(shared) >= {"map_server", "global_planner", "local_planners.2"}


@pytest.mark.parametrize(
    ("option", "value", "scenario"),
    [("--robots-per-process", "2", "sample-small"), ("--port", "76416", str(CROSSING))],
)
def test_antnav_up_refuses_an_option_it_cannot_use_in_one_line(
    option: str, value: str, scenario: str
) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "up", "--scenario", scenario, option, value,
         "--no-record"],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2 and option.lstrip("-").split("-")[0] in done.stderr, done.stderr
    assert "Traceback" not in done.stderr
