"""The local planner's core and service: same commands as ``antnav navigate``, replay, bus.

Core level (no network): :class:`LocalPlannerCore` driven by a
:class:`SimulatorCore` through the wire encoding gives navigate()'s command
sequence and outcome; a recording of such a run replays to the same commands,
also when plans failed or were answered too late.  Real processes: the
simulator, local planner, recorder and global planner services on an
in-test hub, with the map served by the test, reach the goal exactly as
navigate() does, twice in a row (the local planner starts a new mission when
the simulator comes back), and the recording replays to the recorded commands.
"""

from __future__ import annotations

import subprocess
import sys
import time
from contextlib import ExitStack
from pathlib import Path
from typing import ClassVar

import msgspec
import pytest

from antnav.mission import InProcessGlobalPlanner, InProcessRun, run_in_process
from antnav.navigate_command import load, warm_up
from antnav.navigation import NavigationOutcome, navigate
from antnav.replay_check import recorded_commands, replay_commands
from common.bus import LocalHub, open_local_hub, unique_namespace, wait_for_services
from common.messages import (
    GlobalPath,
    MissionOutcome,
    Odometry,
    PlanError,
    PlanRequest,
    PlanResultMsg,
    SensedObstaclesMsg,
    ServiceStatus,
    Time,
    encode,
    json_schema,
    map_to_msg,
)
from common.recording import McapRecorder
from common.topics import Topics
from services.local_planner.core import (
    NO_PATH_REASON,
    LocalPlannerCore,
    LocalPlannerSettings,
    parse_request_id,
)
from sim.scenario import parse_scenario, scenario_grid
from tests.services.helpers import REPO, collect, run_service
from tests.services.navigation_helpers import global_planner, serve_map

TOLERANCE = 1e-9


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warm_up()


def _assert_same_outcome(outcome: MissionOutcome, expected: NavigationOutcome) -> None:
    assert (outcome.reached, outcome.reason, outcome.steps, outcome.replans) == (
        expected.reached,
        expected.reason,
        expected.steps,
        expected.replans,
    )
    assert outcome.collisions == expected.collisions
    assert outcome.trajectory_length_m == pytest.approx(expected.trajectory_length_m, abs=TOLERANCE)
    assert outcome.samples_per_step == pytest.approx(expected.samples_per_step, abs=TOLERANCE)
    if expected.time_to_goal_s is None:
        assert outcome.time_to_goal_s is None
    else:
        assert outcome.time_to_goal_s == pytest.approx(expected.time_to_goal_s, abs=TOLERANCE)
    if expected.min_clearance_m is None:
        assert outcome.min_clearance_m is None
    else:
        assert outcome.min_clearance_m == pytest.approx(expected.min_clearance_m, abs=TOLERANCE)


# --- core level, no network --------------------------------------------------------------


@pytest.mark.parametrize("variant", ["improved", "traditional"])
def test_the_mission_loop_through_the_wire_encoding_gives_navigates_outcome(variant: str) -> None:
    """``navigate`` runs the cores with no encoding; every message encoded and decoded as
    on the bus (``wire``) changes nothing: same ticks answered, outcome and trajectory."""
    scenario = load("paper-20x20-dynamic")
    expected = navigate(scenario, variant)  # type: ignore[arg-type]
    run = run_in_process(scenario, variant)  # type: ignore[arg-type]
    assert [c.tick for c in run.commands] == list(range(expected.steps + 1 if expected.reached
                                                         else expected.steps))  # fmt: skip
    _assert_same_outcome(run.outcome, expected)
    assert run.trajectory == expected.trajectory
    assert run.plans[0] == expected.global_path


def _write_mcap(path: Path, run: InProcessRun, topics: Topics) -> None:
    recorder = McapRecorder(
        path,
        flush_interval_s=None,
        fsync=False,
        metadata={"namespace": topics.namespace, "robot": topics.robot},
    )
    with recorder:
        for i, (key, msg) in enumerate(run.messages):
            if not recorder.has_topic(key):
                cls = type(msg)
                recorder.add_topic(key, cls.SCHEMA, json_schema(cls))  # type: ignore[attr-defined]
            recorder.write(key, encode(msg), log_time_ns=1_000 + i)


def test_a_recording_replays_to_the_same_commands(tmp_path: Path) -> None:
    scenario = load("wall-blocks-path")  # 13 replans on cells sensed on the way
    topics = Topics("replay-test", "robot")
    run = run_in_process(scenario, "improved", topics=topics)
    assert run.outcome.replans > 5
    path = tmp_path / "run.mcap"
    _write_mcap(path, run, topics)
    settings = LocalPlannerSettings.from_scenario(scenario, "improved")
    replayed = replay_commands(path, settings)
    assert replayed == recorded_commands(path) == run.commands


class _FlakyPlanner(InProcessGlobalPlanner):
    """Drops the answers to some requests; for some of those the plan is still published
    (an answer that came after the local planner's timeout)."""

    dropped: ClassVar[set[str]] = {"robot:m0:p0", "robot:m0:p1", "robot:m0:p3"}
    late: ClassVar[set[str]] = {"robot:m0:p1", "robot:m0:p3"}

    def answer(
        self, request: PlanRequest
    ) -> tuple[PlanResultMsg | PlanError | None, GlobalPath | None]:
        reply, path = super().answer(request)
        if request.request_id in self.dropped:
            return None, path if request.request_id in self.late else None
        return reply, path


def test_failed_and_late_plans_are_retried_and_the_replay_follows_what_was_adopted(
    tmp_path: Path,
) -> None:
    scenario = load("wall-blocks-path")
    topics = Topics("flaky-test", "robot")
    planner = _FlakyPlanner(scenario_grid(scenario))
    run = run_in_process(scenario, "improved", topics=topics, planner=planner)
    assert run.outcome.reached
    statuses = [m for _, m in run.messages if type(m).__name__ == "NavigationStatus"]
    followed = [s.plan_request_id for s in statuses if s.plan_request_id]
    assert followed[0] == "robot:m0:p2"  # p0 no answer, p1 answered too late
    assert "robot:m0:p3" not in followed  # the first replan's answer came too late too
    assert any(s.reason.startswith("first plan failed") for s in statuses)
    assert any("replan failed (no answer" in s.reason for s in statuses)
    path = tmp_path / "flaky.mcap"
    _write_mcap(path, run, topics)
    settings = LocalPlannerSettings.from_scenario(scenario, "improved")
    assert replay_commands(path, settings) == run.commands


_TINY = """
name = "tiny"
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


def _odom(tick: int, x: float = 0.5, y: float = 1.5) -> Odometry:
    return Odometry(stamp=Time.from_seconds(0.1 * tick), tick=tick, x=x, y=y, theta=0, v=0, w=0)


def _result(request: PlanRequest, path: list[tuple[int, int]]) -> PlanResultMsg:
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


def _ready_core(variant: str = "improved") -> LocalPlannerCore:
    scenario = parse_scenario(_TINY, source="<tiny>")
    core = LocalPlannerCore(LocalPlannerSettings.from_scenario(scenario, variant))  # type: ignore[arg-type]
    core.on_map(map_to_msg(scenario_grid(scenario), revision=0))
    command, request = core.on_odometry(_odom(0))
    assert command is None and request is not None
    assert (request.start, request.goal, request.extra_blocked) == ((1, 0), (1, 5), [])
    assert core.on_plan(_result(request, [(1, c) for c in range(6)]))
    status = core.outputs().status
    assert status is not None and status.status == "ready"
    assert status.plan_request_id == request.request_id
    return core


def test_core_phases_ids_and_new_missions() -> None:
    scenario = parse_scenario(_TINY, source="<tiny>")
    core = LocalPlannerCore(LocalPlannerSettings.from_scenario(scenario, "traditional"))
    assert core.on_odometry(_odom(0)) == (None, None)  # no map yet
    assert core.outputs().status.reason == "waiting for the map"  # type: ignore[union-attr]
    core.on_map(map_to_msg(scenario_grid(scenario), revision=0))
    _, request = core.on_odometry(_odom(0))
    assert request is not None and parse_request_id(request.request_id) == (0, 0)
    assert not core.on_plan(_result(msgspec.structs.replace(request, request_id="other"), [(1, 0)]))
    assert core.pending_request == request  # a reply to another request is ignored
    assert not core.on_plan(None)
    assert core.phase == "planning"
    retry = core.retry_first_plan()
    assert retry is not None and parse_request_id(retry.request_id) == (0, 1)
    assert core.on_plan(_result(retry, [(1, c) for c in range(6)]))
    ready = core.outputs().status
    assert ready is not None and ready.initial_heading_rad is None  # traditional: scenario's
    core.on_sensed(SensedObstaclesMsg(stamp=Time(sec=0, nsec=0), tick=0, cells=[], moving=[]))
    command, request = core.on_odometry(_odom(0))
    assert command is not None and request is None and core.phase == "running"
    outputs = core.outputs()
    assert outputs.command == command and outputs.local_plan is not None
    assert outputs.status is not None and outputs.status.compute_ms is not None
    assert outputs.status.samples and outputs.status.plan_request_id == retry.request_id
    assert core.on_odometry(_odom(0)) == (None, None)  # the same tick 0 again: answered
    assert core.mission == 0 and core.phase == "running"
    assert core.on_odometry(_odom(1)).command is not None
    assert core.on_odometry(_odom(0)).plan_request is not None  # tick 0 after 1: new world
    assert core.mission == 1 and core.phase == "planning"
    assert core.on_odometry(_odom(0)).plan_request is not None  # asked again, same mission
    assert core.mission == 1 and core.phase == "planning"


def test_improved_core_reports_eq_4_4_heading_and_ignores_repeated_ticks() -> None:
    core = _ready_core("improved")
    assert core.outputs().status.initial_heading_rad == pytest.approx(0.0)  # type: ignore[union-attr]
    assert core.on_odometry(_odom(0)).command is not None
    assert core.on_odometry(_odom(1)).command is not None
    assert core.on_odometry(_odom(1)) == (None, None)  # a tick already answered
    assert core.outputs().command is None


def test_a_replan_with_no_path_ends_the_mission_stuck() -> None:
    core = _ready_core("improved")
    sensed = SensedObstaclesMsg(
        stamp=Time(sec=0, nsec=0), tick=0, cells=[(0, 2), (1, 2), (2, 2)], moving=[]
    )
    core.on_sensed(sensed)
    command, request = core.on_odometry(_odom(0))
    assert command is not None and request is not None  # the wall blocks the path
    assert request.extra_blocked == [(0, 2), (1, 2), (2, 2)]
    assert request.seed == core.settings.seed + 1
    core.on_plan(PlanError(request_id=request.request_id, code="no_path", message="walled"))
    status = core.outputs().status
    assert status is not None and (status.status, status.reason) == ("stuck", NO_PATH_REASON)
    assert core.phase == "done"
    command, request = core.on_odometry(_odom(1))
    assert request is None and command is not None and command.v_mps == 0.0
    assert core.outputs().status.status == "stuck"  # type: ignore[union-attr]


def test_a_failed_replan_is_asked_again_on_the_next_tick() -> None:
    core = _ready_core("improved")
    core.on_sensed(SensedObstaclesMsg(stamp=Time(sec=0, nsec=0), tick=0, cells=[(1, 2)], moving=[]))
    _, first = core.on_odometry(_odom(0))
    assert first is not None
    core.on_plan(PlanError(request_id=first.request_id, code="bad_request", message="x"))
    assert "replan failed (bad_request: x)" in core.outputs().status.reason  # type: ignore[union-attr]
    _, again = core.on_odometry(_odom(1))
    assert again is not None and again.request_id != first.request_id
    assert again.seed == first.seed  # the same replan, asked again
    assert core.on_plan(_result(again, [(1, 0), (2, 1), (2, 2), (2, 3), (1, 4), (1, 5)]))


# --- real processes ------------------------------------------------------------------------


def _run_simulator(hub: LocalHub, scenario: str) -> tuple[subprocess.CompletedProcess[str], float]:
    began = time.perf_counter()
    done = subprocess.run(
        [
            sys.executable, "-m", "services.simulator", "--scenario", scenario, "--lockstep",
            "--until-done", *hub.bus.cli_args(),
        ],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    return done, time.perf_counter() - began


def test_services_over_the_bus_reach_the_goal_as_navigate_and_replay(tmp_path: Path) -> None:
    name, variant = "u-trap", "improved"
    scenario = load(name)
    expected = navigate(scenario, variant)
    recording = tmp_path / "run.mcap"
    grid = scenario_grid(scenario)
    with open_local_hub(namespace=unique_namespace("lp-test")) as hub, ExitStack() as stack:
        topics = hub.bus.topics
        stack.enter_context(serve_map(hub, grid))
        stack.enter_context(global_planner(hub, grid))
        planner = stack.enter_context(
            run_service("services.local_planner", ["--scenario", name, "--planner", variant], hub)
        )
        outcomes = stack.enter_context(collect(hub.session, topics.outcome, MissionOutcome))
        with run_service(
            "services.recorder", ["--output", str(recording), "--no-viz"], hub
        ) as recorder:
            wait_for_services(
                hub.session, topics, ["global_planner", "local_planner", "recorder"], 60.0
            )
            for key in (topics.odom, topics.sensed, topics.map):
                hub.session.put(key, b"not a message")
            for mission in (1, 2):  # the second: a new simulator, a new mission
                done, wall_s = _run_simulator(hub, name)
                assert done.returncode == 0, done.stderr
                got = outcomes.wait_for(lambda m, n=mission: len(m) >= n, 10.0)[-1]
                _assert_same_outcome(got, expected)
                assert got.reached and got.scenario == name
                print(f"mission {mission}: {wall_s:.2f} s wall with the simulator's start")
            assert recorder.alive() and planner.alive()
            planner_status = stack.enter_context(
                collect(hub.session, topics.status("local_planner"), ServiceStatus)
            )
            counters = planner_status.wait_for(lambda m: len(m) >= 1, 5.0)[-1].counters
            for key in (topics.odom, topics.sensed, topics.map):
                assert counters[f"rejected:{key}"] == 1
            assert counters["missions"] == 2 and counters["errors"] == 0
        assert "mission 1 ready" in planner.stderr()  # missions 0 and 1
    settings = LocalPlannerSettings.from_scenario(scenario, variant)
    recorded = recorded_commands(recording)
    assert len(recorded) == 2 * (expected.steps + 1)  # + the tick that reached the goal
    assert replay_commands(recording, settings) == recorded


def test_local_planner_cli_help_and_bad_scenario() -> None:
    help_run = subprocess.run(
        [sys.executable, "-m", "services.local_planner", "--help"],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert help_run.returncode == 0
    for option in ("--scenario", "--planner", "--global-algorithm", "--seed", "--plan-timeout-s"):
        assert option in help_run.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "services.local_planner", "--scenario", "no-such-scenario"],
        cwd=REPO, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert bad.returncode == 2 and "no-such-scenario" in bad.stderr
