"""The simulator's core against ``antnav navigate``, its lockstep/realtime rules, and its CLI."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from contextlib import ExitStack
from pathlib import Path

import pytest

from antnav.navigate_command import load, warm_up
from antnav.navigation import GLOBAL_ALGORITHM, NavigationOutcome, navigate
from common.bus import open_local_hub, unique_namespace, wait_for_services
from common.messages import (
    ClockTick,
    MissionOutcome,
    NavigationStatus,
    Time,
    VelocityCommand,
    decode,
    encode,
)
from services.global_planner.planner import plan
from services.local_planner.config import DWAConfig
from services.local_planner.navigator import Navigator
from services.simulator.core import SimulatorCore
from sim.scenario import Scenario, parse_scenario, scenario_grid, start_cell
from tests.services.helpers import REPO, collect, run_service
from tests.services.navigation_helpers import global_planner, serve_map

TOLERANCE = 1e-9


@pytest.fixture(scope="module", autouse=True)
def _warm() -> None:
    warm_up()


def _command(tick: int, v: float, w: float) -> VelocityCommand:
    return VelocityCommand(stamp=Time.from_seconds(0.1 * tick), tick=tick, v_mps=v, w_rps=w)


def _status(tick: int, state: str = "following", **fields: object) -> NavigationStatus:
    values: dict[str, object] = {"reason": "", "replans": 0, "distance_to_goal_m": 1.0}
    values.update(fields)
    return NavigationStatus(
        stamp=Time.from_seconds(0.1 * tick),
        tick=tick,
        status=state,  # type: ignore[arg-type]
        **values,  # type: ignore[arg-type]
    )


def _run_core_with_navigator(scenario: Scenario, variant: str) -> SimulatorCore:
    """navigate()'s loop with the SimulatorCore in the world's place, every message through
    the wire encoding (odometry and sensed readings in, commands and statuses out)."""
    seed = scenario.seed
    grid = scenario_grid(scenario)
    goal = scenario.goal.cell
    config = DWAConfig.improved() if variant == "improved" else DWAConfig.traditional()
    navigator = Navigator(grid, goal, scenario.robot, config, scenario.detection_radius_m)
    navigator.set_global_path(plan(grid, start_cell(scenario, grid), goal, seed=seed).path, 0.0)
    sim = SimulatorCore(scenario)
    probe = sim.tick_messages()
    assert probe is not None
    odom = probe.odometry
    heading = navigator.initial_heading_rad((odom.x, odom.y)) if variant == "improved" else None
    sim.set_initial_heading(heading)
    from common.messages import Odometry, SensedObstaclesMsg, msg_to_sensed
    from common.robot import Pose

    while (msgs := sim.tick_messages()) is not None:
        odom = decode(encode(msgs.odometry), Odometry)
        sensed = msg_to_sensed(decode(encode(msgs.sensed), SensedObstaclesMsg))
        pose = Pose(odom.x, odom.y, odom.theta, odom.v, odom.w)
        time_s = odom.tick * scenario.control_period_s
        step = navigator.step(pose, time_s, sensed)
        state, reason = step.status, step.replan_reason or ""
        if step.replan_reason is not None and step.status not in ("reached", "stuck"):
            replanned = plan(
                navigator.known_grid, navigator.replan_start(pose), goal, GLOBAL_ALGORITHM,
                seed=seed + navigator.replans,
            )  # fmt: skip
            navigator.set_global_path(replanned.path, time_s, pose)
        samples = step.dwa.samples_evaluated if step.dwa is not None else 0
        status = _status(
            odom.tick, state, reason=reason, replans=navigator.replans, compute_ms=0.5,
            samples=samples,
        )  # fmt: skip
        command = _command(odom.tick, step.v_mps, step.w_rps)
        sim.apply(
            decode(encode(command), VelocityCommand), decode(encode(status), NavigationStatus)
        )
    return sim


def _assert_same_run(sim: SimulatorCore, expected: NavigationOutcome) -> None:
    outcome = sim.outcome()
    assert outcome.reached == expected.reached
    assert outcome.reason == expected.reason
    assert outcome.steps == expected.steps
    assert outcome.replans == expected.replans
    assert outcome.collisions == expected.collisions
    assert outcome.samples_per_step == pytest.approx(expected.samples_per_step, abs=TOLERANCE)
    assert outcome.trajectory_length_m == pytest.approx(expected.trajectory_length_m, abs=TOLERANCE)
    if expected.min_clearance_m is None:
        assert outcome.min_clearance_m is None
    else:
        assert outcome.min_clearance_m == pytest.approx(expected.min_clearance_m, abs=TOLERANCE)
    if expected.time_to_goal_s is None:
        assert outcome.time_to_goal_s is None
    else:
        assert outcome.time_to_goal_s == pytest.approx(expected.time_to_goal_s, abs=TOLERANCE)
    trajectory = sim.trajectory
    assert len(trajectory) == len(expected.trajectory)
    worst = max(
        abs(a - b)
        for got, want in zip(trajectory, expected.trajectory, strict=True)
        for a, b in zip(got, want, strict=True)
    )
    assert worst <= TOLERANCE


@pytest.mark.parametrize(
    ("name", "variant"),
    [
        ("paper-20x20-dynamic", "improved"),  # Eq 4.4 heading, a moving obstacle
        ("wall-blocks-path", "traditional"),  # replans on sensed cells
    ],
)
def test_core_fed_a_navigators_commands_reproduces_navigate(name: str, variant: str) -> None:
    scenario = load(name)
    expected = navigate(scenario, variant)  # type: ignore[arg-type]
    _assert_same_run(_run_core_with_navigator(scenario, variant), expected)


_CORRIDOR = """
name = "tiny"
time_limit_s = {limit}
[map]
inline = '''
......
......
'''
[start]
cell = [1, 0]
[goal]
cell = [1, 5]
"""


def _tiny(limit: float = 3.0) -> Scenario:
    return parse_scenario(_CORRIDOR.format(limit=limit), source="<tiny>")


def test_tick_messages_carry_the_tick_in_publication_order_and_resend_identically() -> None:
    sim = SimulatorCore(_tiny())
    first = sim.tick_messages()
    again = sim.tick_messages()
    assert first is not None and first == again
    assert {first.sensed.tick, first.ground_truth.tick, first.clock.tick, first.odometry.tick} == {
        0
    }
    assert first.clock.mode == "lockstep"
    assert len(sim._trajectory) == 1  # the trajectory point is recorded once
    sim.apply(_command(0, 0.2, 0.0), None)
    nxt = sim.tick_messages()
    assert nxt is not None and nxt.odometry.tick == 1
    assert nxt.odometry.stamp == Time.from_seconds(0.1)
    assert nxt.odometry.v == pytest.approx(0.02)  # accel 0.2 m/s² for 0.1 s


def test_a_missing_or_foreign_command_is_a_missed_tick_and_the_base_brakes() -> None:
    sim = SimulatorCore(_tiny())
    for k in range(5):
        assert sim.tick_messages() is not None
        sim.apply(_command(k, 0.5, 0.0), _status(k))
    speed = sim.world.pose.v
    assert speed > 0
    sim.tick_messages()
    sim.apply(_command(99, 1.0, 0.0), None)  # another tick's command: ignored
    assert sim.missed_ticks == 1
    for _ in range(10):
        sim.tick_messages()
        sim.apply(None, None)
    assert sim.missed_ticks == 11
    assert sim.world.pose.v < speed  # the command timed out: braking
    assert not sim.done


def test_final_statuses_end_the_mission_without_a_step() -> None:
    sim = SimulatorCore(_tiny())
    sim.tick_messages()
    assert sim.apply(_command(0, 0.0, 0.0), _status(0, "stuck", reason="no way", replans=3))
    outcome = sim.outcome()
    assert (outcome.reached, outcome.reason, outcome.steps, outcome.replans) == (
        False,
        "no way",
        0,
        3,
    )
    assert sim.tick_messages() is None
    sim = SimulatorCore(_tiny())
    sim.tick_messages()
    sim.apply(_command(0, 0.3, 0.0), _status(0, compute_ms=2.0, samples=10))
    sim.tick_messages()
    assert sim.apply(None, _status(1, "reached", compute_ms=4.0, samples=30))
    outcome = sim.outcome()
    assert outcome.reached and outcome.reason == "goal reached"
    assert outcome.time_to_goal_s == pytest.approx(0.1)
    assert outcome.compute_ms_per_step == pytest.approx(3.0)  # (2 + 4) / (1 step + 1)
    assert outcome.samples_per_step == pytest.approx(20.0)


def test_time_limit_and_collision_end_the_mission() -> None:
    sim = SimulatorCore(_tiny(limit=0.5))
    while (msgs := sim.tick_messages()) is not None:
        sim.apply(_command(msgs.odometry.tick, 0.0, 0.0), None)
    assert (sim.steps, sim.reason, sim.reached) == (5, "time limit", False)
    assert sim.outcome().time_to_goal_s is None
    sim = SimulatorCore(_tiny(limit=60.0))
    sim.set_initial_heading(math.pi / 2)  # facing the map's top edge, 0.5 m away
    while (msgs := sim.tick_messages()) is not None:
        sim.apply(_command(msgs.odometry.tick, 1.5, 0.0), None)
    assert sim.reason == "collision" and sim.outcome().collisions == 1
    with pytest.raises(RuntimeError):
        sim.set_initial_heading(0.0)


def test_realtime_applies_the_newest_command_once_with_its_own_stamp() -> None:
    sim = SimulatorCore(_tiny(limit=10.0), mode="realtime")
    assert sim.tick_messages() is not None and sim.tick_messages().clock.mode == "realtime"  # type: ignore[union-attr]
    sim.apply_latest(_command(0, 0.5, 0.0), None)
    assert sim.world.last_command is not None and sim.world.last_command.stamp_s == 0.0
    sim.tick_messages()
    sim.apply_latest(_command(0, 0.5, 0.0), None)  # the same command: not applied again
    assert sim.missed_ticks == 1
    sim.tick_messages()
    sim.apply_latest(_command(5, 0.5, 0.0), None)  # from the future: not yet
    assert sim.missed_ticks == 2 and sim.late_commands == 0
    sim.tick_messages()
    sim.apply_latest(_command(2, 0.4, 0.0), None)  # the answer to tick 2, at tick 3: late
    assert sim.late_commands == 1 and sim.missed_ticks == 2
    for _ in range(10):  # the last command (tick 0) times out after 0.5 s
        sim.tick_messages()
        sim.apply_latest(_command(0, 0.5, 0.0), None)
    assert sim.world.command_is_stale()
    sim.tick_messages()
    assert sim.apply_latest(None, _status(3, "reached"))
    assert sim.reached


def test_cli_help_and_bad_scenario() -> None:
    help_run = subprocess.run(
        [sys.executable, "-m", "services.simulator", "--help"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert help_run.returncode == 0
    for option in ("--scenario", "--lockstep", "--realtime", "--deadline-s", "--until-done"):
        assert option in help_run.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "services.simulator", "--scenario", "no-such-scenario"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2
    assert bad.stderr.strip().count("\n") == 0 and "no-such-scenario" in bad.stderr


_SPRINT = """
name = "realtime-sprint"
time_limit_s = 10.0
[map]
inline = '''
....
....
....
'''
[start]
cell = [1, 0]
[goal]
cell = [1, 3]
[robot]
accel_mps2 = 1.0
"""


def test_realtime_over_the_bus_follows_the_wall_clock_and_reaches_the_goal(
    tmp_path: Path,
) -> None:
    path = tmp_path / "sprint.toml"
    path.write_text(_SPRINT, encoding="utf-8")
    scenario = load(str(path))
    expected = navigate(scenario, "improved")  # 73 steps: 7.3 s of wall time
    grid = scenario_grid(scenario)
    with open_local_hub(namespace=unique_namespace("sim-test")) as hub, ExitStack() as stack:
        topics = hub.bus.topics
        stack.enter_context(serve_map(hub, grid))
        stack.enter_context(global_planner(hub, grid))
        stack.enter_context(run_service("services.local_planner", ["--scenario", str(path)], hub))
        outcomes = stack.enter_context(collect(hub.session, topics.outcome, MissionOutcome))
        clock = stack.enter_context(collect(hub.session, topics.clock, ClockTick))
        wait_for_services(hub.session, topics, ["global_planner", "local_planner"], 60.0)
        began = time.perf_counter()
        done = subprocess.run(
            [
                sys.executable, "-m", "services.simulator", "--scenario", str(path),
                "--realtime", "--until-done", *hub.bus.cli_args(),
            ],
            cwd=REPO, capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        wall_s = time.perf_counter() - began
        assert done.returncode == 0, done.stderr
        outcome = outcomes.wait_for(lambda m: len(m) >= 1, 5.0)[0]
    assert outcome.reached, outcome
    assert abs(outcome.steps - expected.steps) <= 3  # a late command may shift a tick
    assert wall_s >= 0.1 * outcome.steps  # one control period of wall time per tick
    ticks = clock.messages
    assert {t.mode for t in ticks} == {"realtime"}
    assert [t.tick for t in ticks[1:]] == list(range(len(ticks) - 1))  # probe, then 0, 1, ...
