"""Every mission ends (issue 9, item 4): a plan that keeps failing ends it with a reason.

Core level (no network): a first plan failing with a permanent error ends the
mission after three attempts, a first odometry off the map at once, replans
the same way; the simulator core ends a mission on a final status for its
probe; the global planner answers an ACO request on a 2000×2000 map with an A*
path and says why, and a mission on such a map ends with an outcome whether a
path exists or not.  Real processes on a private hub (the map served by the
test): a walled-in goal ends every mission of ``--missions 2`` with an outcome
(lockstep and realtime), a map that comes to block the start ends the next
mission with the cell and the revision in its reason, a first plan no global
planner answers and replans no global planner answers end after the local
planner's patience, and ``antnav up`` prints both outcomes and exits 3.
"""

from __future__ import annotations

import json
import logging
import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import numpy as np
import pytest
import zenoh

from antnav.mission import InProcessGlobalPlanner
from antnav.navigate_command import load, warm_up
from common.bus import (
    BusCounters,
    LocalHub,
    declare_alive,
    open_local_hub,
    open_session,
    unique_namespace,
    wait_for_services,
)
from common.grid import OccupancyGrid
from common.messages import (
    MissionOutcome,
    NavigationStatus,
    Odometry,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    SensedObstaclesMsg,
    ServiceStatus,
    Time,
    decode,
    encode,
    map_to_msg,
)
from common.topics import Topics
from services.global_planner.planner import ACO_WORK_BUDGET, MAX_PLAN_CELLS
from services.global_planner.server import MapHolder, PlannerServer
from services.local_planner.core import (
    PERMANENT_ATTEMPTS,
    LocalPlannerCore,
    LocalPlannerSettings,
    PlanReply,
)
from services.local_planner.service import LocalPlannerService
from services.simulator.core import SimulatorCore
from sim.scenario import Scenario, parse_scenario, scenario_grid
from tests.services.helpers import REPO, Collector, collect, run_service
from tests.services.navigation_helpers import global_planner, serve_map

OUTCOME_WAIT_S = 240.0
"""Generous: every wait is for an event, never a measure of speed (a probe the local planner
drops because it has not seen the simulator's token yet costs the 60 s probe deadline)."""
MAX_ATTEMPTS_IN_PROCESS = 20
"""The in-process mission asks a first plan at most this often (a core that never gives up
fails the test instead of hanging it)."""

_OPEN = """
name = "open"
time_limit_s = 20.0
[map]
inline = '''
......
......
......
'''
[start]
cell = [1, 0]
[goal]
cell = [1, 5]
"""

_WALLED = """
name = "walled"
time_limit_s = 20.0
[map]
inline = '''
......
....##
....#.
'''
[start]
cell = [1, 0]
[goal]
cell = [2, 5]
"""
"""The goal (2, 5) is free, but all three of its neighbours are blocked: no path."""


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warm_up()


def _scenario(text: str) -> Scenario:
    return parse_scenario(text, source="<test>")


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / f"{_scenario(text).name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _odom(tick: int, x: float = 0.5, y: float = 1.5) -> Odometry:
    return Odometry(stamp=Time.from_seconds(0.1 * tick), tick=tick, x=x, y=y, theta=0, v=0, w=0)


def _core(text: str = _OPEN) -> LocalPlannerCore:
    scenario = _scenario(text)
    core = LocalPlannerCore(LocalPlannerSettings.from_scenario(scenario, "improved"))
    core.on_map(map_to_msg(scenario_grid(scenario), revision=0))
    return core


def _error(request: PlanRequest, code: str, message: str = "the map says no") -> PlanError:
    return PlanError(request_id=request.request_id, code=code, message=message)  # type: ignore[arg-type]


def _path(request: PlanRequest, path: list[tuple[int, int]]) -> PlanResultMsg:
    return PlanResultMsg(
        request_id=request.request_id,
        algorithm="improved-aco",
        path=path,
        length=float(len(path) - 1),
        pruned_path=[path[0], path[-1]],
        pruned_length=float(len(path) - 1),
        turning_points=0,
        convergence_iteration=1,
        runtime_s=0.0,
    )


# --- the local planner's core --------------------------------------------------------------


@pytest.mark.parametrize("code", ["bad_cell", "no_path", "too_large"])
def test_a_first_plan_failing_with_a_permanent_error_ends_the_mission_after_three_attempts(
    code: str,
) -> None:
    core = _core()
    request = core.on_odometry(_odom(0)).plan_request
    for attempt in range(1, PERMANENT_ATTEMPTS + 1):
        assert request is not None
        assert not core.on_plan(_error(request, code))
        status = core.outputs().status
        assert status is not None
        if attempt < PERMANENT_ATTEMPTS:  # asked again: a map update may be on its way
            assert core.phase == "planning" and status.status == "replanning"
            assert status.reason == f"first plan failed ({code}: the map says no)"
            request = core.retry_first_plan()
    outputs = core.outputs()
    assert outputs.command is None and outputs.status is not None  # the probe: not a tick
    assert (outputs.status.status, outputs.status.tick) == ("stuck", 0)
    assert outputs.status.reason == f"first plan failed: {code}: the map says no (3 attempts)"
    assert core.phase == "done" and core.retry_first_plan() is None
    command, request = core.on_odometry(_odom(1))  # the simulator went on anyway
    assert request is None and command is not None and command.v_mps == 0.0
    assert core.outputs().status.status == "stuck"  # type: ignore[union-attr]
    assert core.on_odometry(_odom(0)).plan_request is not None  # a new mission
    assert core.phase == "planning" and core.mission == 1


def test_transient_first_plan_failures_are_the_services_to_bound() -> None:
    """No answer and ``no_map`` do not count toward the permanent attempts; the service
    ends the mission with its own reason (its patience is wall time)."""
    core = _core()
    request = core.on_odometry(_odom(0)).plan_request
    replies: list[str | None] = [None, "bad_cell", None, "no_map", "bad_cell"] + [None] * 20
    for code in replies:
        assert request is not None
        reply: PlanReply = None if code is None else _error(request, code)
        assert not core.on_plan(reply)
        assert core.phase == "planning"
        request = core.retry_first_plan()
    assert core.last_plan_error == "no answer from the global planner"
    core.end_mission("first plan failed: no global planner answered for 30 s (26 attempts)")
    status = core.outputs().status
    assert status is not None and status.status == "stuck"
    assert status.reason == "first plan failed: no global planner answered for 30 s (26 attempts)"


def test_replans_failing_with_a_permanent_error_end_the_mission_counted_from_the_last_plan() -> (
    None
):
    core = _core()
    request = core.on_odometry(_odom(0)).plan_request
    for _ in range(PERMANENT_ATTEMPTS - 1):  # two permanent failures, then a plan
        assert request is not None and not core.on_plan(_error(request, "bad_cell"))
        request = core.retry_first_plan()
    assert request is not None and core.on_plan(_path(request, [(1, c) for c in range(6)]))
    assert core.outputs().status.status == "ready"  # type: ignore[union-attr]
    wall = [(0, 2), (1, 2), (2, 2)]
    core.on_sensed(SensedObstaclesMsg(stamp=Time(sec=0, nsec=0), tick=0, cells=wall, moving=[]))
    reasons = []
    for tick in range(PERMANENT_ATTEMPTS):
        command, request = core.on_odometry(_odom(tick))
        assert command is not None and request is not None and request.extra_blocked == wall
        assert not core.on_plan(_error(request, "bad_cell", "start cell (1, 0) is blocked"))
        status = core.outputs().status
        assert status is not None
        reasons.append((status.status, status.reason))
    assert reasons[0][0] == reasons[1][0] == "replanning"  # the plan adopted reset the count
    assert reasons[-1] == (
        "stuck",
        "replan failed: bad_cell: start cell (1, 0) is blocked (3 attempts)",
    )
    assert core.phase == "done"


def test_a_first_odometry_off_the_map_ends_the_mission_at_once() -> None:
    core = _core()
    assert core.on_odometry(_odom(0, x=100.0)) == (None, None)
    outputs = core.outputs()
    assert outputs.command is None and outputs.status is not None
    assert outputs.status.status == "stuck" and core.phase == "done"
    assert outputs.status.reason == (
        "first plan failed: the robot at (100.00, 1.50) m is off the map "
        "(3×6 cells, map revision 0)"
    )


def test_the_simulator_core_ends_a_mission_on_a_final_status_for_its_probe() -> None:
    sim = SimulatorCore(_scenario(_WALLED))
    probe = sim.tick_messages()
    assert probe is not None and probe.odometry.tick == 0

    def status(state: str, tick: int = 0) -> NavigationStatus:
        return NavigationStatus(
            stamp=Time.from_seconds(0.0), tick=tick, status=state,  # type: ignore[arg-type]
            reason="first plan failed: no_path: walled in (3 attempts)", replans=0,
            distance_to_goal_m=1.0,
        )  # fmt: skip

    assert not sim.end_before_start(status("replanning"))
    assert not sim.end_before_start(status("stuck", tick=1))  # not the probe's
    assert not sim.done
    assert sim.end_before_start(status("stuck"))
    outcome = sim.outcome()
    assert sim.done and not outcome.reached and outcome.steps == 0
    assert outcome.reason == "first plan failed: no_path: walled in (3 attempts)"
    assert outcome.trajectory_length_m == 0.0 and outcome.time_to_goal_s is None


# --- large maps ------------------------------------------------------------------------------


def _server(grid: OccupancyGrid) -> PlannerServer:
    maps = MapHolder()
    maps.on_map(map_to_msg(grid, revision=0))
    return PlannerServer(maps, Topics("large-map-test"))


def _request(start: tuple[int, int], goal: tuple[int, int], **fields: object) -> PlanRequest:
    values: dict[str, object] = {"request_id": "r", "algorithm": "improved-aco"}
    values.update(fields)
    return PlanRequest(start=start, goal=goal, **values)  # type: ignore[arg-type]


def test_an_aco_request_on_the_largest_map_gets_an_astar_path_and_says_why(
    caplog: pytest.LogCaptureFixture,
) -> None:
    side = int(np.sqrt(MAX_PLAN_CELLS))  # 2000
    server = _server(OccupancyGrid(np.zeros((side, side), dtype=bool)))
    caplog.set_level(logging.WARNING, logger="antnav.global_planner")
    answer = server.answer(encode(_request((0, 0), (side - 1, side - 1))))
    assert isinstance(answer, PlanResultMsg), answer
    assert answer.algorithm == "astar" and answer.convergence_iteration is None
    assert answer.path[0] == (0, 0) and answer.path[-1] == (side - 1, side - 1)
    assert len(answer.path) == side  # the diagonal
    assert server.status_counters()["fallbacks:astar"] == 1
    assert "aco budget exceeded on 4,000,000 cells" in caplog.text and "A* path" in caplog.text
    # The colony's own parameters are still limits, whatever the map.
    huge = server.answer(encode(_request((0, 0), (1, 1), iterations=1_000_000)))
    assert isinstance(huge, PlanError) and huge.code == "too_large"


def test_a_colony_over_the_work_budget_falls_back_on_a_small_map_too() -> None:
    grid = OccupancyGrid(np.zeros((20, 20), dtype=bool))
    server = _server(grid)
    iterations = ACO_WORK_BUDGET // (50 * grid.rows * grid.cols) + 1  # 50 ants by default
    over = server.answer(encode(_request((0, 0), (19, 19), iterations=iterations)))
    assert isinstance(over, PlanResultMsg) and over.algorithm == "astar"
    within = server.answer(encode(_request((0, 0), (19, 19), iterations=2)))
    assert isinstance(within, PlanResultMsg) and within.algorithm == "improved-aco"
    assert server.status_counters()["fallbacks:astar"] == 1


class _ServerPlanner(InProcessGlobalPlanner):
    """Plan requests answered by a :class:`PlannerServer` (the service's core), through
    the wire encoding."""

    def __init__(self, server: PlannerServer) -> None:
        super().__init__(OccupancyGrid(np.zeros((1, 1), dtype=bool)))
        self.server = server
        self.algorithms: list[str] = []

    def answer(self, request: PlanRequest) -> tuple[PlanResultMsg | PlanError | None, None]:
        reply = self.server.answer(encode(request))
        if isinstance(reply, PlanResultMsg):
            self.algorithms.append(reply.algorithm)
            return decode(encode(reply), PlanResultMsg), None
        return decode(encode(reply), PlanError), None


def _mission(scenario: Scenario, planner: _ServerPlanner) -> MissionOutcome:
    """One lockstep mission of the simulator and local planner cores, as the services run
    it: the probe (the first plan asked until adopted or the mission ends), the start
    heading, then tick after tick until the simulator's mission is over."""
    sim = SimulatorCore(scenario)
    core = LocalPlannerCore(LocalPlannerSettings.from_scenario(scenario, "improved"))
    core.on_map(map_to_msg(scenario_grid(scenario), revision=0))

    def answer(odom: Odometry) -> NavigationStatus | None:
        request = core.on_odometry(odom).plan_request
        for _ in range(MAX_ATTEMPTS_IN_PROCESS):  # the service's loop, bounded for the test
            if request is None:
                break
            reply, _ = planner.answer(request)
            if core.on_plan(reply) or core.phase != "planning":
                break
            request = core.retry_first_plan()
        outputs = core.outputs()
        if outputs.command is not None:
            sim.apply(outputs.command, outputs.status)
        return outputs.status

    probe = sim.tick_messages()
    assert probe is not None
    core.on_sensed(probe.sensed)
    first = answer(probe.odometry)
    assert first is not None
    if sim.end_before_start(first):
        return sim.outcome()
    assert first.status == "ready", first
    sim.set_initial_heading(first.initial_heading_rad)
    while (msgs := sim.tick_messages()) is not None:
        core.on_sensed(msgs.sensed)
        answer(msgs.odometry)
    return sim.outcome()


def _large_scenario(tmp_path: Path, blocked: list[tuple[int, int]]) -> Scenario:
    side = int(np.sqrt(MAX_PLAN_CELLS))
    rows = np.full((side, side), ".", dtype="<U1")
    for r, c in blocked:
        rows[r, c] = "#"
    (tmp_path / "large.txt").write_text("\n".join("".join(row) for row in rows) + "\n")
    text = """
name = "large"
time_limit_s = 30.0
[map]
file = "large.txt"
[start]
cell = [1000, 1000]
[goal]
cell = [1000, 1006]
"""
    path = tmp_path / "large.toml"
    path.write_text(text, encoding="utf-8")
    return load(str(path))


@pytest.mark.parametrize("walled", [False, True], ids=["open", "goal-walled-in"])
def test_a_mission_on_the_largest_map_ends_with_an_outcome(tmp_path: Path, walled: bool) -> None:
    wall = [(999, 1005), (999, 1006), (999, 1007), (1000, 1005), (1000, 1007),
            (1001, 1005), (1001, 1006), (1001, 1007)] if walled else []  # fmt: skip
    scenario = _large_scenario(tmp_path, wall)
    server = _server(scenario_grid(scenario))
    planner = _ServerPlanner(server)
    outcome = _mission(scenario, planner)
    if walled:
        assert not outcome.reached and outcome.steps == 0
        assert outcome.reason.startswith("first plan failed: no_path: no path from start")
        assert outcome.reason.endswith("(map revision 0) (3 attempts)")
    else:
        assert outcome.reached and outcome.reason == "goal reached", outcome
        assert planner.algorithms == ["astar"]  # the colony's budget was exceeded
        assert server.status_counters()["fallbacks:astar"] == 1


# --- real processes ----------------------------------------------------------------------


def _simulator(
    hub: LocalHub, scenario: Path, *extra: str, timeout_s: float = OUTCOME_WAIT_S
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [
            sys.executable, "-m", "services.simulator", "--scenario", str(scenario),
            "--until-done", *extra, *hub.bus.cli_args(),
        ],
        cwd=REPO, capture_output=True, text=True, timeout=timeout_s,
    )  # fmt: skip


@pytest.mark.parametrize("mode", ["--lockstep", "--realtime"])
def test_a_walled_in_goal_ends_every_mission_with_an_outcome_and_the_reason(
    tmp_path: Path, mode: str
) -> None:
    path = _write(tmp_path, _WALLED)
    grid = scenario_grid(_scenario(_WALLED))
    with open_local_hub(namespace=unique_namespace("ends-test")) as hub, ExitStack() as stack:
        topics = hub.bus.topics
        stack.enter_context(serve_map(hub, grid))
        stack.enter_context(global_planner(hub, grid))
        planner = stack.enter_context(
            run_service("services.local_planner", ["--scenario", str(path)], hub)
        )
        outcomes = stack.enter_context(collect(hub.session, topics.outcome, MissionOutcome))
        wait_for_services(hub.session, topics, ["global_planner", "local_planner"], 60.0)
        done = _simulator(hub, path, mode, "--missions", "2")
        assert done.returncode == 0, done.stderr
        got = outcomes.wait_for(lambda m: len(m) >= 2, 10.0)
        assert planner.alive()
    for outcome in got:
        assert not outcome.reached and outcome.steps == 0, outcome
        assert outcome.reason == (
            "first plan failed: no_path: no path from start (1, 0) to goal (2, 5) "
            "(map revision 0) (3 attempts)"
        )
    assert "mission ended before its first step" in done.stderr


def test_a_map_that_comes_to_block_the_start_ends_the_next_mission_with_its_reason(
    tmp_path: Path,
) -> None:
    path = _write(tmp_path, _OPEN)
    grid = scenario_grid(_scenario(_OPEN))
    blocked = grid.with_blocked([(1, 0)])
    with open_local_hub(namespace=unique_namespace("ends-test")) as hub, ExitStack() as stack:
        topics = hub.bus.topics
        maps = stack.enter_context(serve_map(hub, grid))
        stack.enter_context(global_planner(hub, grid))
        stack.enter_context(run_service("services.local_planner", ["--scenario", str(path)], hub))
        outcomes = stack.enter_context(collect(hub.session, topics.outcome, MissionOutcome))
        statuses = stack.enter_context(
            collect(hub.session, topics.status("global_planner"), ServiceStatus)
        )
        wait_for_services(hub.session, topics, ["global_planner", "local_planner"], 60.0)
        done = _simulator(hub, path)
        assert done.returncode == 0, done.stderr
        assert outcomes.wait_for(lambda m: len(m) >= 1, 10.0)[0].reached
        maps.publish(blocked, revision=1)  # the robot's start cell is blocked now
        statuses.wait_for(lambda m: m[-1].counters.get("map_revision") == 1, 30.0)
        done = _simulator(hub, path)
        assert done.returncode == 0, done.stderr
        second = outcomes.wait_for(lambda m: len(m) >= 2, 10.0)[1]
    assert not second.reached and second.steps == 0
    assert second.reason == (
        "first plan failed: bad_cell: start cell (1, 0) is blocked (map revision 1) (3 attempts)"
    )


@contextmanager
def _local_planner_in_process(
    hub: LocalHub, scenario: Path, **patience_s: float
) -> Iterator[LocalPlannerService]:
    """The local planner service on its own session in this process (so the test can set
    its patience), alive once it has the map; stopped at the end of the block."""
    settings = LocalPlannerSettings.from_scenario(load(str(scenario)), "improved")
    shutdown = threading.Event()
    with open_session(hub.bus.client_options()) as session:
        service = LocalPlannerService(
            session, hub.bus.topics, settings, plan_timeout_s=5.0, shutdown=shutdown,
            counters=BusCounters(), **patience_s,
        )  # fmt: skip
        failure: list[BaseException] = []

        def serve() -> None:
            try:
                if service.wait_for_map():
                    with declare_alive(session, hub.bus.topics, "local_planner"):
                        service.run()
            except BaseException as err:  # reported by the test
                failure.append(err)

        thread = threading.Thread(target=serve, name="local-planner", daemon=True)
        thread.start()
        try:
            wait_for_services(hub.session, hub.bus.topics, ["local_planner"], 60.0)
            yield service
        finally:
            shutdown.set()
            thread.join(timeout=30.0)
            service.close()
    assert not thread.is_alive() and not failure, failure


def test_a_first_plan_no_global_planner_answers_ends_after_the_patience(
    tmp_path: Path,
) -> None:
    path = _write(tmp_path, _OPEN)
    grid = scenario_grid(_scenario(_OPEN))
    with open_local_hub(namespace=unique_namespace("ends-test")) as hub, ExitStack() as stack:
        topics = hub.bus.topics
        stack.enter_context(serve_map(hub, grid))  # and no global planner at all
        service = stack.enter_context(
            _local_planner_in_process(hub, path, first_plan_patience_s=2.0)
        )
        outcomes = stack.enter_context(collect(hub.session, topics.outcome, MissionOutcome))
        done = _simulator(hub, path)
        assert done.returncode == 0, done.stderr
        outcome = outcomes.wait_for(lambda m: len(m) >= 1, 10.0)[0]
        assert service.stats["missions_stuck"] == 1
    assert not outcome.reached and outcome.steps == 0
    assert re.fullmatch(
        r"first plan failed: no global planner answered for \d+ s \(\d+ attempts\)", outcome.reason
    ), outcome.reason


@contextmanager
def _first_plan_only(hub: LocalHub, grid: OccupancyGrid) -> Iterator[Collector[str]]:
    """A global planner (token and queryable on the hub's session) that answers the first
    request of each mission and leaves every other one unanswered."""
    topics = hub.bus.topics
    planner = InProcessGlobalPlanner(grid)
    asked: Collector[str] = Collector()

    def on_query(query: zenoh.Query) -> None:
        request = decode(query.payload.to_bytes() if query.payload else b"", PlanRequest)
        asked.add(request.request_id)
        if request.request_id.endswith(":p0"):
            reply, _ = planner.answer(request)
            assert isinstance(reply, PlanResultMsg)
            query.reply(topics.plan, encode(reply))

    queryable = hub.session.declare_queryable(topics.plan, on_query)
    token = declare_alive(hub.session, topics, "global_planner")
    try:
        yield asked
    finally:
        token.undeclare()
        queryable.undeclare()


def test_replans_no_global_planner_answers_end_the_mission_after_the_patience() -> None:
    path = REPO / "sim" / "scenarios" / "wall-blocks-path.toml"  # a wall across the plan at 3 s
    grid = scenario_grid(load(str(path)))
    with open_local_hub(namespace=unique_namespace("ends-test")) as hub, ExitStack() as stack:
        topics = hub.bus.topics
        stack.enter_context(serve_map(hub, grid))
        asked = stack.enter_context(_first_plan_only(hub, grid))
        stack.enter_context(_local_planner_in_process(hub, path, replan_patience_s=2.0))
        outcomes = stack.enter_context(collect(hub.session, topics.outcome, MissionOutcome))
        done = _simulator(hub, path)
        assert done.returncode == 0, done.stderr
        outcome = outcomes.wait_for(lambda m: len(m) >= 1, 10.0)[0]
    assert len(asked.messages) >= 3  # the first plan, then replans left unanswered
    assert not outcome.reached and outcome.steps > 0, outcome
    assert re.fullmatch(
        r"replan failed: no global planner answered for \d+ s \(\d+ attempts\)", outcome.reason
    ), outcome.reason


def test_antnav_up_prints_every_failed_missions_outcome_and_exits_3(tmp_path: Path) -> None:
    path = _write(tmp_path, _WALLED)
    done = subprocess.run(
        [
            sys.executable, "-m", "antnav.cli", "up", "--scenario", str(path), "--missions", "2",
            "--json", "--no-record", "--quiet", "--log-dir", str(tmp_path / "logs"),
            "--timeout-s", "300",
        ],
        cwd=REPO, capture_output=True, text=True, timeout=420,
    )  # fmt: skip
    assert done.returncode == 3, done.stderr
    result = json.loads(done.stdout)
    assert result["reached"] is False and len(result["missions"]) == 2
    for mission in result["missions"]:
        assert mission["reason"].startswith("first plan failed: no_path: no path from start")
        assert mission["steps"] == 0
