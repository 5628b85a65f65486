"""Goals at runtime (issue 10, item 1), the way Nav2's NavigateToPose works.

Core level (no network): a local planner without a standing goal idles until a
``NavigationGoal``; a goal plans to the cell under its metres; a new goal preempts
(a final ``canceled`` status with reason code ``preempted``); a repeated id changes
nothing; a goal in a wall ends at once with ``no_path``; a cancel with nothing to
cancel is answered; a goal's own time limit ends it ``timeout``.  Real processes on a
private hub, started by hand as a user would (the local planner with no scenario, the
simulator with ``--no-scenario-goal``): two successive goals sent with ``antnav goal
--wait`` are reached (exit 0), each with its MissionOutcome; a preempting goal is
followed; a goal inside a wall fails with ``no_path`` and exit 3; ``antnav goal
--cancel`` ends a running goal.  ``antnav up --keep-running`` takes goals after its
scenario mission.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path

import pytest

from common.bus import (
    LocalHub,
    Publisher,
    open_local_hub,
    unique_namespace,
    wait_for_services,
)
from common.messages import (
    GoalCancel,
    GroundTruth,
    MissionOutcome,
    NavigationGoal,
    NavigationStatus,
    Odometry,
    PlanResultMsg,
    ServiceStatus,
    Time,
    map_to_msg,
)
from services.local_planner.core import LocalPlannerCore, LocalPlannerSettings
from services.simulator.core import FINAL_STATUSES
from sim.scenario import scenario_grid
from sim.shipped import load_named_scenario
from tests.services.helpers import REPO, Collector, collect, run_service

SCENARIO = "sample-small"
WAIT_S = 240.0
"""Generous: tests wait for events, never measure speed."""


def _goal(goal_id: str, x: float, y: float, **fields: object) -> NavigationGoal:
    return NavigationGoal(stamp=Time.now(), goal_id=goal_id, x=x, y=y, **fields)  # type: ignore[arg-type]


def _odom(tick: int, x: float = 1.5, y: float = 1.5) -> Odometry:
    return Odometry(stamp=Time.from_seconds(0.1 * tick), tick=tick, x=x, y=y, theta=0, v=0, w=0)


def _core() -> LocalPlannerCore:
    scenario = load_named_scenario(SCENARIO)
    settings = LocalPlannerSettings.from_scenario(scenario, standing_goal=False)
    core = LocalPlannerCore(settings)
    core.on_map(map_to_msg(scenario_grid(scenario), revision=0))
    return core


def _answer(core: LocalPlannerCore) -> None:
    request = core.pending_request
    assert request is not None
    path = [request.start, request.goal]
    core.on_plan(
        PlanResultMsg(
            request_id=request.request_id,
            algorithm="improved-aco",
            path=path,
            length=1.0,
            pruned_path=path,
            pruned_length=1.0,
            turning_points=0,
            convergence_iteration=1,
            runtime_s=0.0,
        )
    )


# --- the core ---------------------------------------------------------------------------


def test_without_a_goal_the_core_idles_and_answers_no_tick() -> None:
    core = _core()
    decision = core.on_odometry(_odom(0))
    assert decision.command is None and decision.plan_request is None
    status = core.outputs().status
    assert status is not None and status.status == "idle" and status.goal_id == ""


def test_a_goal_plans_to_the_cell_under_its_metres_and_names_itself_in_every_status() -> None:
    core = _core()
    core.on_odometry(_odom(0))
    assert core.on_goal(_goal("dock", 8.5, 8.5)) == []
    request = core.on_odometry(core.latest_odometry).plan_request  # type: ignore[arg-type]
    assert request is not None and request.goal == (1, 8) and request.start == (8, 1)
    _answer(core)
    ready = core.outputs().status
    assert ready is not None and ready.status == "ready" and ready.goal_id == "dock"
    command = core.on_odometry(_odom(0)).command
    assert command is not None
    status = core.outputs().status
    assert status is not None and status.goal_id == "dock" and status.reason_code == ""


def test_a_new_goal_preempts_the_current_one_and_a_repeated_id_changes_nothing() -> None:
    core = _core()
    core.on_goal(_goal("a", 8.5, 8.5))
    core.on_odometry(_odom(0))
    _answer(core)
    core.outputs()
    core.on_odometry(_odom(0))
    assert core.on_goal(_goal("a", 8.5, 8.5)) == []  # a repeat
    ended = core.on_goal(_goal("b", 8.5, 1.5))
    assert [(s.goal_id, s.status, s.reason_code) for s in ended] == [("a", "canceled", "preempted")]
    request = core.on_odometry(_odom(1)).plan_request
    assert request is not None and request.goal == (8, 8)
    assert core.on_goal(_goal("a", 8.5, 8.5)) == [] and core.goals_repeated == 2  # ended


def test_a_goal_in_a_wall_or_off_the_map_ends_at_once_with_no_path() -> None:
    for goal_id, x, y in (("wall", 3.5, 7.5), ("away", 50.0, 3.0)):
        core = _core()
        core.on_goal(_goal(goal_id, x, y))
        decision = core.on_odometry(_odom(0))
        assert decision.plan_request is None
        status = core.outputs().status
        assert status is not None and status.status == "stuck", status
        assert status.reason_code == "no_path" and status.goal_id == goal_id, status


def test_a_cancel_ends_the_goal_and_a_cancel_with_nothing_to_cancel_is_answered() -> None:
    core = _core()
    [idle] = core.on_cancel(GoalCancel(stamp=Time.now()))
    assert idle.status == "idle" and idle.reason.startswith("nothing to cancel")
    core.on_goal(_goal("a", 8.5, 8.5))
    core.on_odometry(_odom(0))
    _answer(core)
    [ended] = core.on_cancel(GoalCancel(stamp=Time.now(), goal_id="a"))
    assert (ended.goal_id, ended.status, ended.reason_code) == ("a", "canceled", "canceled")
    assert core.phase == "idle" and not core.has_goal


def test_a_goal_with_a_time_limit_ends_with_timeout() -> None:
    core = _core()
    core.on_goal(_goal("slow", 8.5, 8.5, time_limit_s=0.5))
    core.on_odometry(_odom(0))
    _answer(core)
    core.outputs()
    for tick in range(8):
        core.on_odometry(_odom(tick))
        status = core.outputs().status
        if status is not None and status.status == "stuck":
            break
    assert status is not None and status.reason_code == "timeout" and tick == 5, (tick, status)


# --- real processes -----------------------------------------------------------------------


@pytest.fixture
def deployment() -> Iterator[tuple[LocalHub, Collector[MissionOutcome]]]:
    """Four services started by hand: the local planner with no scenario at all."""
    yield from _deployment("--lockstep")


@pytest.fixture
def realtime_deployment() -> Iterator[tuple[LocalHub, Collector[MissionOutcome]]]:
    """The same in realtime: a goal lasts long enough for a second command to reach it."""
    yield from _deployment("--realtime")


def _deployment(clock: str) -> Iterator[tuple[LocalHub, Collector[MissionOutcome]]]:
    with ExitStack() as stack:
        hub = stack.enter_context(open_local_hub(namespace=unique_namespace("goals")))
        topics = hub.bus.topics
        outcomes = stack.enter_context(collect(hub.session, topics.outcome, MissionOutcome))
        for module, args in (
            ("services.map_server", ["--scenario", SCENARIO]),
            ("services.global_planner", []),
            ("services.local_planner", []),
            ("services.simulator", ["--scenario", SCENARIO, "--no-scenario-goal", clock]),
        ):
            stack.enter_context(run_service(module, args, hub))
        wait_for_services(
            hub.session,
            topics,
            ["map_server", "global_planner", "local_planner", "simulator"],
            WAIT_S,
        )
        yield hub, outcomes


def _antnav_goal(hub: LocalHub, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "antnav.cli", "goal", *args, "--timeout-s", "120",
         *hub.bus.cli_args()],
        cwd=REPO, capture_output=True, text=True, timeout=WAIT_S,
    )  # fmt: skip


def test_two_goals_in_a_row_are_reached_and_each_has_its_outcome(
    deployment: tuple[LocalHub, Collector[MissionOutcome]],
) -> None:
    hub, outcomes = deployment
    first = _antnav_goal(hub, "--x", "8.5", "--y", "8.5", "--goal-id", "one", "--wait", "--json")
    assert first.returncode == 0, first.stderr
    assert json.loads(first.stdout)["reason_code"] == "reached"
    with collect(hub.session, hub.bus.topics.ground_truth, GroundTruth) as truth:
        second = _antnav_goal(
            hub, "--x", "8.2", "--y", "1.8", "--theta", "1.5708", "--tolerance-m", "0.15",
            "--goal-id", "two", "--wait",
        )  # fmt: skip
        assert second.returncode == 0, second.stderr
        assert second.stdout.startswith("goal two: reached"), second.stdout
        final = truth.wait_for(lambda m: len(m) >= 1, WAIT_S)[-1].robot
    # the exact point within its tolerance (not the cell's centre), then the heading
    assert math.hypot(final.x - 8.2, final.y - 1.8) <= 0.15 + 1e-6, final
    assert abs(math.remainder(final.theta - 1.5708, math.tau)) <= math.radians(10.0), final
    seen = outcomes.wait_for(lambda m: {o.goal_id for o in m} >= {"one", "two"}, WAIT_S)
    by_goal = {o.goal_id: o for o in seen}
    assert by_goal["one"].reached and by_goal["two"].reached
    assert by_goal["two"].steps > 0 and by_goal["two"].collisions == 0
    # each goal was one mission: the paused world's repeated tick 0 did not restart it
    with collect(hub.session, hub.bus.topics.status("local_planner"), ServiceStatus) as status:
        counters = status.wait_for(lambda m: len(m) >= 1, WAIT_S)[-1].counters
    assert counters["missions"] == 2, counters


def test_a_preempting_goal_is_followed_and_a_goal_in_a_wall_exits_3_with_no_path(
    deployment: tuple[LocalHub, Collector[MissionOutcome]],
) -> None:
    hub, outcomes = deployment
    topics = hub.bus.topics
    # From the test's own session: a lockstep robot is too fast for a second CLI start.
    goals = Publisher(hub.session, topics.goal, NavigationGoal)
    with collect(hub.session, topics.nav_status, NavigationStatus) as statuses:
        goals.publish(_goal("far", 8.5, 8.5))
        statuses.wait_for(
            lambda m: any(s.goal_id == "far" and s.status == "following" for s in m), WAIT_S
        )
        goals.publish(_goal("near", 1.5, 5.5))
        seen = outcomes.wait_for(lambda m: {o.goal_id for o in m} >= {"far", "near"}, WAIT_S)
    goals.undeclare()
    by_goal = {o.goal_id: o for o in seen}
    assert by_goal["far"].reason_code == "preempted" and not by_goal["far"].reached
    assert by_goal["far"].reason == "preempted by goal near"
    assert by_goal["near"].reached and by_goal["near"].collisions == 0
    walled = _antnav_goal(hub, "--x", "3.5", "--y", "7.5", "--wait", "--json")
    assert walled.returncode == 3, walled
    result = json.loads(walled.stdout)
    assert result["reason_code"] == "no_path" and "blocked cell (2, 3)" in result["reason"]


def test_antnav_goal_cancel_ends_the_running_goal(
    realtime_deployment: tuple[LocalHub, Collector[MissionOutcome]],
) -> None:
    hub, outcomes = realtime_deployment
    nothing = _antnav_goal(hub, "--cancel")
    assert nothing.returncode == 0 and nothing.stdout.strip() == "no goal to cancel", nothing
    with collect(hub.session, hub.bus.topics.nav_status, NavigationStatus) as statuses:
        sent = _antnav_goal(hub, "--x", "8.5", "--y", "8.5", "--goal-id", "long")
        assert sent.returncode == 0, sent
        # Running, not only acknowledged (once, in a fresh clone's suite on a VM four times
        # slower than usual, the cancel found the robot idle: this says what came before).
        running_or_over = {"following", *FINAL_STATUSES}
        seen = statuses.wait_for(
            lambda m: any(s.goal_id == "long" and s.status in running_or_over for s in m),
            WAIT_S,
        )
        assert not [s for s in seen if s.goal_id == "long" and s.status in FINAL_STATUSES], seen
    canceled = _antnav_goal(hub, "--cancel", "--json")
    assert canceled.returncode == 0, canceled
    result = json.loads(canceled.stdout)
    assert (result["goal_id"], result["status"]) == ("long", "canceled"), result
    [outcome] = outcomes.wait_for(lambda m: any(o.goal_id == "long" for o in m), WAIT_S)
    assert outcome.reason_code == "canceled" and not outcome.reached


def test_antnav_up_keep_running_takes_goals_after_its_mission(tmp_path: Path) -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "antnav.cli", "up", "--scenario", SCENARIO, "--keep-running",
         "--json", "--no-record", "--quiet", "--log-dir", str(tmp_path / "logs")],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert process.stdout is not None and process.stderr is not None
        first = json.loads(process.stdout.readline())
        assert first["reached"] is True, first
        hint = process.stderr.readline()
        while "waiting for goals" not in hint:
            assert hint, "antnav up ended before waiting for goals"
            hint = process.stderr.readline()
        bus_args = hint.split("antnav goal ", 1)[1].split(" --x ", 1)[0].split()
        done = subprocess.run(
            [sys.executable, "-m", "antnav.cli", "goal", *bus_args, "--x", "1.5", "--y", "1.5",
             "--wait", "--timeout-s", "120"],
            cwd=REPO, capture_output=True, text=True, timeout=WAIT_S,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0, out
    final = json.loads(out.strip().splitlines()[-1])
    assert [m["reached"] for m in final["missions"]] == [True, True], final


def test_a_goal_flood_keeps_one_goal_waiting_and_the_order_around_a_cancel() -> None:
    from services.local_planner.inbox import Inbox

    inbox = Inbox()
    for n in range(10_000):  # a stranger's flood: the queue does not grow
        inbox.put_goal(_goal(f"g{n}", 1.5, 1.5))
    inbox.put("cancel", GoalCancel(stamp=Time.now()))
    inbox.put_goal(_goal("after", 2.5, 2.5))
    events = [inbox.get(0.0) for _ in range(3)]
    assert inbox.get(0.0) is None
    assert [(e.kind, getattr(e.item, "goal_id", "")) for e in events if e is not None] == [
        ("goal", "g9999"), ("cancel", ""), ("goal", "after"),
    ]  # fmt: skip
    assert inbox.goals_replaced == 9_999


def test_antnav_goal_wait_exits_3_when_the_local_planner_goes_away() -> None:
    with ExitStack() as stack:
        hub = stack.enter_context(open_local_hub(namespace=unique_namespace("goals-gone")))
        topics = hub.bus.topics
        planner = None
        for module, args in (
            ("services.map_server", ["--scenario", SCENARIO]),
            ("services.global_planner", []),
            ("services.local_planner", []),
            ("services.simulator", ["--scenario", SCENARIO, "--no-scenario-goal", "--realtime"]),
        ):
            service = stack.enter_context(run_service(module, args, hub))
            planner = service if module == "services.local_planner" else planner
        wait_for_services(hub.session, topics, ["local_planner", "simulator"], WAIT_S)
        assert planner is not None
        waiting = subprocess.Popen(
            [sys.executable, "-m", "antnav.cli", "goal", "--x", "8.5", "--y", "8.5", "--wait",
             "--timeout-s", "120", *hub.bus.cli_args()],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        with collect(hub.session, topics.nav_status, NavigationStatus) as statuses:
            statuses.wait_for(lambda m: any(s.status == "following" for s in m), WAIT_S)
        planner.process.send_signal(signal.SIGTERM)  # a clean stop: its token goes
        _, err = waiting.communicate(timeout=WAIT_S)
        planner.process.wait(timeout=WAIT_S)  # stopped before the teardown signals it again
    assert waiting.returncode == 3, err
    assert "the local planner went away before goal" in err, err
