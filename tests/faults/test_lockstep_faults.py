"""Process faults in lockstep: each service SIGKILLed (then started again) or SIGSTOPped
(then SIGCONTed) in the middle of a mission, which still ends at the goal without a
collision, and no other service dies.

Lockstep runs a mission in a few seconds of wall time; a fault is injected at a
tick (the test watches the odometry), so where it lands is the same on a fast
or a loaded machine.  Times the robot takes to stop are simulated seconds,
from the simulator's own odometry stamps; only "noticed within about the
lease" is a wall-clock bound.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from common.bus import LEASE_MS
from common.messages import MissionOutcome, decode
from common.recording import inspect_recording, iter_recorded
from common.robot import (
    BRAKING_DECEL_MPS2,
    COMMAND_TIMEOUT_S,
    CONTROL_PERIOD_S,
    PAPER_MAX_SPEED_MPS,
)
from tests.faults.harness import FaultRun, braking

LEASE_S = LEASE_MS / 1000.0
KILL_NOTICED_S = LEASE_S
"""A SIGKILLed process's connection closes at once: seen in milliseconds (bound: a lease)."""
FREEZE_NOTICED_S = 2.5
"""A SIGSTOPped one is seen gone when its lease runs out: about 1 s (bound: 2.5 s)."""
STOP_BOUND_S = COMMAND_TIMEOUT_S + PAPER_MAX_SPEED_MPS / BRAKING_DECEL_MPS2 + CONTROL_PERIOD_S
"""The last command holds for the command timeout, then the base brakes from at most top
speed; one period for the tick the stop lands in."""
FAULT_TICK = 100
"""Ten simulated seconds in: the robot is at cruising speed on paper-20x20-dynamic."""
CRUISING_MPS = 0.6
"""The local planner is killed or frozen only once the robot is this fast."""
SIGNALS = (signal.SIGKILL, signal.SIGSTOP)


def _ids(sig: signal.Signals) -> str:
    return sig.name


def _recover(run: FaultRun, name: str, sig: signal.Signals) -> float:
    """Start the service again (after SIGKILL) or let it go on (after SIGSTOP); the wall
    time its token is back."""
    if sig == signal.SIGKILL:
        return run.restart(name)
    since = time.monotonic()
    run.send(name, signal.SIGCONT)
    return run.token_change(name, True, since=since, timeout_s=30.0)


def _noticed_within(sig: signal.Signals) -> float:
    return KILL_NOTICED_S if sig == signal.SIGKILL else FREEZE_NOTICED_S


def _assert_completed(run: FaultRun) -> None:
    outcome = run.finish()
    assert outcome.reached and outcome.reason == "goal reached", f"{outcome}\n{run.tails()}"
    assert outcome.collisions == 0 and not run.collided(), outcome


@pytest.mark.parametrize("sig", SIGNALS, ids=_ids)
def test_without_its_local_planner_the_robot_brakes_to_rest_then_the_clock_waits(
    tmp_path: Path, sig: signal.Signals
) -> None:
    run = FaultRun("paper-20x20-dynamic", tmp_path)
    with run.running():
        run.start()
        run.wait_cruising(min_tick=30, min_speed_mps=CRUISING_MPS)
        sent = run.send("local_planner", sig)
        gone = run.token_change("local_planner", False, since=sent, timeout_s=10.0)
        assert gone - sent <= _noticed_within(sig), f"noticed after {gone - sent:.2f} s"

        stop = braking(run, sent)
        assert stop.speed_then_mps > CRUISING_MPS - 0.2, stop  # it was moving
        assert stop.stop_after_s <= STOP_BOUND_S, stop
        print(
            f"{sig.name}: token gone after {gone - sent:.3f} s; at rest {stop.stop_after_s:.1f}"
            f" s (simulated) after the last command, from {stop.speed_then_mps:.2f} m/s"
        )
        time.sleep(1.0)  # lockstep time stands still while the robot waits at rest
        assert max(o.tick for o in run.odom.since(gone)) == stop.rest_tick

        back = _recover(run, "local_planner", sig)
        assert max(o.tick for o in run.odom.before(back)) == stop.rest_tick
        _assert_completed(run)
    counters = run.counters("simulator")
    assert counters.get("ticks_without_planner", 0) > 0, counters


@pytest.mark.parametrize("sig", SIGNALS, ids=_ids)
def test_without_the_global_planner_the_robot_follows_its_plan_and_replans_wait_and_retry(
    tmp_path: Path, sig: signal.Signals
) -> None:
    """wall-blocks-path: a wall appears across the plan at 3 s; the replan it forces comes
    while the global planner is away."""
    run = FaultRun("wall-blocks-path", tmp_path)
    with run.running():
        run.start()
        run.wait_tick(20)
        sent = run.send("global_planner", sig)
        run.token_change("global_planner", False, since=sent, timeout_s=10.0)

        def failed() -> list[int]:
            return [s.tick for s in run.nav.since(sent) if "replan failed" in s.reason]

        run.wait_until(lambda: len(failed()) >= 3, 60.0, "three failed replan attempts")
        following = [s.tick for s in run.nav.since(sent) if s.status == "following"]
        assert following and min(following) < min(failed()), "it followed its plan meanwhile"
        back = _recover(run, "global_planner", sig)
        first_plan = run.nav.before(sent)[-1].plan_request_id

        def adopted() -> list[int]:
            return [
                s.tick for s in run.nav.since(back) if s.plan_request_id not in ("", first_plan)
            ]

        run.wait_until(lambda: bool(adopted()), 120.0, "a replan adopted")
        # Each attempt held its tick (back-off in wall time, up to 1 s): simulated time did
        # not race to the time limit while the global planner was away.  At most one tick
        # per attempt, so about one per wall second however long the restart took on this
        # machine (racing, it would be hundreds per second).
        waited_ticks = min(adopted()) - min(failed())
        wall = {item.msg.tick: item.wall_s for item in run.nav.items}
        waited_s = wall[min(adopted())] - wall[min(failed())]
        print(f"{sig.name}: replan adopted {waited_ticks} ticks, {waited_s:.1f} s after "
              "the first failure")  # fmt: skip
        assert waited_ticks <= 10 + 2 * waited_s, f"{waited_ticks} ticks in {waited_s:.1f} s"
        _assert_completed(run)
    counters = run.counters("local_planner")
    assert counters["plan_failures"] >= 3, counters


@pytest.mark.parametrize("sig", SIGNALS, ids=_ids)
def test_without_the_map_server_every_service_keeps_the_map_it_has(
    tmp_path: Path, sig: signal.Signals
) -> None:
    """The whole mission, its replans included, runs with the map server gone; it comes
    back in the middle and nothing changes."""
    run = FaultRun("wall-blocks-path", tmp_path)
    with run.running():
        run.start(without=("simulator",))
        sent = run.send("map_server", sig)
        run.token_change("map_server", False, since=sent, timeout_s=10.0)
        run.service("simulator").start()
        run.wait_until(
            lambda: any(s.replans >= 1 and s.status == "following" for s in run.nav.messages()),
            60.0,
            "a replan adopted",
        )
        _recover(run, "map_server", sig)
        _assert_completed(run)
    counters = run.counters("local_planner")
    replans = run.nav.messages()[-1].replans
    print(f"{sig.name}: {replans} replans, {counters['plan_failures']} plan failures")
    assert counters["plan_failures"] == 0, counters
    assert counters["plan_requests"] >= 2, counters


@pytest.mark.parametrize("sig", SIGNALS, ids=_ids)
def test_without_the_simulator_the_local_planner_stops_commanding_and_resumes(
    tmp_path: Path, sig: signal.Signals
) -> None:
    run = FaultRun("paper-20x20-dynamic", tmp_path)
    with run.running():
        run.start()
        run.wait_tick(FAULT_TICK)
        sent = run.send("simulator", sig)
        gone = run.token_change("simulator", False, since=sent, timeout_s=10.0)
        assert gone - sent <= _noticed_within(sig), f"noticed after {gone - sent:.2f} s"
        time.sleep(1.0)
        last_tick = run.odom.messages()[-1].tick
        back = _recover(run, "simulator", sig)
        # Nothing commanded while the simulator was gone but the answer to its last tick,
        # in flight when it went (on a busy machine that may land any time later).
        late = [c.tick for c in run.cmd.between(gone, back)]
        assert late in ([], [last_tick]), f"the local planner commanded a lost robot: {late}"
        if sig == signal.SIGKILL:  # a restarted simulator starts the scenario again
            run.wait_until(lambda: bool(run.odom.since(gone)), 60.0, "the new simulator")
            assert run.odom.since(gone)[0].tick == 0, "a new mission starts at tick 0"
        else:  # a frozen one goes on where it was
            assert run.wait_tick(last_tick + 1).tick > last_tick
        _assert_completed(run)
    counters = run.counters("local_planner")
    assert counters["missions"] == 2, counters  # the old one forgotten, a new one planned


@pytest.mark.parametrize("sig", SIGNALS, ids=_ids)
def test_the_mission_does_not_need_the_recorder_and_a_restart_keeps_its_file(
    tmp_path: Path, sig: signal.Signals
) -> None:
    # Two missions: on an idle machine the first may end while the recorder is still
    # down (lockstep runs a tick in ~2 ms); the second runs wholly after it is back.
    run = FaultRun("paper-20x20-dynamic", tmp_path, simulator_args=["--missions", "2"])
    with run.running():
        run.start()
        run.wait_tick(FAULT_TICK)
        sent = run.send("recorder", sig)
        run.token_change("recorder", False, since=sent, timeout_s=10.0)
        run.wait_tick(FAULT_TICK + 100)  # the mission goes on without it
        size_then = run.recording.stat().st_size
        back = _recover(run, "recorder", sig)
        run.wait_until(lambda: len(run.outcomes.items) >= 2, 300.0, "both outcomes")
        assert run.outcomes.items[-1].wall_s > back, "the last mission ended before it was back"
        _assert_completed(run)
    last_goal = run.outcomes.messages()[-1].goal_id
    first = inspect_recording(run.recording)
    if sig == signal.SIGKILL:
        assert run.recording.stat().st_size == size_then, "the restart truncated the file"
        assert not first.has_summary and first.recovered_messages
        second = run.recording.with_name(f"{run.recording.stem}.1.mcap")
        assert inspect_recording(second).has_summary
        assert _recorded_goals(second, run.topics.outcome)[-1] == last_goal
    else:
        assert first.has_summary
        assert _recorded_goals(run.recording, run.topics.outcome)[-1] == last_goal


def _recorded_goals(path: Path, key: str) -> list[str]:
    """The goal ids of the outcomes recorded on ``key``, in order."""
    return [decode(m.payload, MissionOutcome).goal_id for m in iter_recorded(path, [key])]
