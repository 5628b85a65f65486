"""Process faults in realtime: one mission (``--realtime --speed 2``) survives, in turn, a
SIGKILLed simulator, a SIGKILLed and a SIGSTOPped local planner and a SIGSTOPped
simulator, and still ends at the goal without a collision.

:func:`run_faults` injects the faults and keeps what it saw (:class:`Observations`);
the test then checks each fault's observations.  Braking times are
simulated seconds from the simulator's odometry stamps; only "noticed within
about the lease" and "no burst of ticks" look at the wall clock, each with a
bound a loaded machine only makes easier (slower) to meet, or generous.
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

from common.robot import (
    BRAKING_DECEL_MPS2,
    COMMAND_TIMEOUT_S,
    CONTROL_PERIOD_S,
    PAPER_MAX_SPEED_MPS,
)
from tests.faults.harness import REALTIME_SPEED, FaultRun, braking

SCENARIO = "paper-20x20-dynamic"
FREEZE_S = 2.0
"""How long a SIGSTOPped process stays frozen (twice the lease)."""
FREEZE_NOTICED_S = 2.5
KILL_NOTICED_S = 1.0
CRUISING_MPS = 0.6
"""The local planner is stopped or killed only once the robot is this fast."""
MOVING_MPS = CRUISING_MPS - 0.2
"""Its speed at the last command may be a little lower (the fault lands a tick later)."""
STOP_BOUND_S = COMMAND_TIMEOUT_S + PAPER_MAX_SPEED_MPS / BRAKING_DECEL_MPS2 + CONTROL_PERIOD_S
"""Command timeout, then braking from at most top speed, plus the tick it lands in."""


@dataclass
class Observations:
    """What the realtime run saw, fault by fault (wall seconds unless named ``sim``)."""

    simulator_kill_noticed_s: float = 0.0
    commands_without_simulator: int = -1
    restarted_mission_first_tick: int = -1
    planner_kill_noticed_s: float = 0.0
    planner_kill_stop_sim_s: float = 0.0
    planner_kill_speed_mps: float = 0.0
    planner_kill_resumed: bool = False
    planner_freeze_noticed_s: float = 0.0
    planner_freeze_stop_sim_s: float = 0.0
    planner_freeze_speed_mps: float = 0.0
    planner_freeze_resumed: bool = False
    simulator_freeze_noticed_s: float = 0.0
    commands_while_simulator_frozen: int = -1
    ticks_after_thaw_wall_s: float = 0.0
    """Wall time the first ten ticks after SIGCONT took (a burst would take ~0)."""
    late_restarts: int = 0
    outcome: dict[str, object] = field(default_factory=dict)
    collided: bool = True
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    wall_s: float = 0.0


def _resumed(run: FaultRun, since: float) -> bool:
    """Whether commands come again after ``since`` (a moving robot: some nonzero)."""
    run.wait_until(
        lambda: any(c.v_mps > 0.05 for c in run.cmd.since(since)), 60.0, "commands again"
    )
    return True


def run_faults(root: Path) -> Observations:
    seen = Observations()
    began = time.monotonic()
    run = FaultRun(SCENARIO, root, mode="realtime", speed=REALTIME_SPEED)
    with run.running():
        run.start()

        # 1. The simulator dies early on: the local planner forgets the mission, commands
        # nothing, and plans the restarted simulator's new mission from the start.
        run.wait_tick(20)
        sent = run.send("simulator", signal.SIGKILL)
        gone = run.token_change("simulator", False, since=sent, timeout_s=10.0)
        seen.simulator_kill_noticed_s = gone - sent
        back = run.restart("simulator")
        seen.commands_without_simulator = len(run.cmd.between(gone + 0.1, back))
        run.wait_until(lambda: bool(run.odom.since(gone)), 60.0, "the new mission")
        seen.restarted_mission_first_tick = run.odom.since(gone)[0].tick

        # 2. The local planner dies at speed: the base brakes after the command timeout.
        run.wait_cruising(min_speed_mps=CRUISING_MPS)
        sent = run.send("local_planner", signal.SIGKILL)
        gone = run.token_change("local_planner", False, since=sent, timeout_s=10.0)
        seen.planner_kill_noticed_s = gone - sent
        stop = braking(run, sent)
        seen.planner_kill_stop_sim_s, seen.planner_kill_speed_mps = (
            stop.stop_after_s,
            stop.speed_then_mps,
        )
        back = run.restart("local_planner")
        seen.planner_kill_resumed = _resumed(run, back)

        # 3. The local planner freezes at speed: the same stop, before its lease even ends.
        run.wait_cruising(min_speed_mps=CRUISING_MPS)
        sent = run.send("local_planner", signal.SIGSTOP)
        gone = run.token_change("local_planner", False, since=sent, timeout_s=10.0)
        seen.planner_freeze_noticed_s = gone - sent
        stop = braking(run, sent)
        seen.planner_freeze_stop_sim_s, seen.planner_freeze_speed_mps = (
            stop.stop_after_s,
            stop.speed_then_mps,
        )
        thawed = run.send("local_planner", signal.SIGCONT)
        run.token_change("local_planner", True, since=thawed, timeout_s=30.0)
        seen.planner_freeze_resumed = _resumed(run, thawed)

        # 4. The simulator freezes: the local planner lets the mission go; after SIGCONT
        # the simulator ticks on at its pace (no burst to catch up) and the mission resumes.
        run.wait_tick(run.odom.messages()[-1].tick + 20)
        sent = run.send("simulator", signal.SIGSTOP)
        gone = run.token_change("simulator", False, since=sent, timeout_s=10.0)
        seen.simulator_freeze_noticed_s = gone - sent
        time.sleep(max(0.0, sent + FREEZE_S - time.monotonic()))
        thawed = run.send("simulator", signal.SIGCONT)
        back = run.token_change("simulator", True, since=thawed, timeout_s=30.0)
        seen.commands_while_simulator_frozen = len(run.cmd.between(gone + 0.1, thawed))
        run.wait_until(lambda: len(run.odom.since(thawed)) >= 11, 60.0, "ticks after SIGCONT")
        arrivals = [r.wall_s for r in run.odom.items if r.wall_s >= thawed][:11]
        seen.ticks_after_thaw_wall_s = arrivals[-1] - arrivals[0]
        del back

        outcome = run.finish()
        seen.outcome = {
            k: getattr(outcome, k) for k in ("reached", "reason", "collisions", "time_to_goal_s")
        }
        seen.collided = run.collided()
        seen.late_restarts = run.counters("simulator").get("late_restarts", 0)
    seen.exit_codes = run.exit_codes
    seen.wall_s = time.monotonic() - began
    return seen


def test_a_realtime_mission_survives_each_process_fault_in_turn(tmp_path: Path) -> None:
    """One test, not one per fault: the faults share one mission, and under ``pytest -n 2``
    a second test waiting for that mission would hold a worker idle."""
    seen = run_faults(tmp_path)
    print(seen)
    ten_ticks_s = 10 * CONTROL_PERIOD_S / REALTIME_SPEED
    checks = {
        # 1. simulator SIGKILL
        "a dead simulator is noticed at once": seen.simulator_kill_noticed_s <= KILL_NOTICED_S,
        "nothing is commanded without a simulator": seen.commands_without_simulator == 0,
        "a restarted simulator starts the mission again": seen.restarted_mission_first_tick == 0,
        # 2. local planner SIGKILL
        "a dead local planner is noticed at once": seen.planner_kill_noticed_s <= KILL_NOTICED_S,
        "the robot was moving when its planner died": seen.planner_kill_speed_mps > MOVING_MPS,
        "it brakes to rest within the command timeout": (
            seen.planner_kill_stop_sim_s <= STOP_BOUND_S
        ),
        "it moves again after the restart": seen.planner_kill_resumed,
        # 3. local planner SIGSTOP
        "a frozen local planner is noticed within about the lease": (
            seen.planner_freeze_noticed_s <= FREEZE_NOTICED_S
        ),
        "the robot was moving when its planner froze": seen.planner_freeze_speed_mps > MOVING_MPS,
        "it brakes to rest within the command timeout too": (
            seen.planner_freeze_stop_sim_s <= STOP_BOUND_S
        ),
        "it moves again after SIGCONT": seen.planner_freeze_resumed,
        # 4. simulator SIGSTOP
        "a frozen simulator is noticed within about the lease": (
            seen.simulator_freeze_noticed_s <= FREEZE_NOTICED_S
        ),
        "nothing is commanded while it is frozen": seen.commands_while_simulator_frozen == 0,
        "after SIGCONT it starts its schedule again": seen.late_restarts >= 1,
        "with no burst of catch-up ticks": seen.ticks_after_thaw_wall_s >= 0.5 * ten_ticks_s,
        # the mission
        "the mission reaches the goal": (
            seen.outcome.get("reached") is True and seen.outcome.get("reason") == "goal reached"
        ),
        "without a collision": seen.outcome.get("collisions") == 0 and not seen.collided,
        "and every service exits 0": all(code == 0 for code in seen.exit_codes.values()),
    }
    failed = [name for name, ok in checks.items() if not ok]
    assert not failed, f"{failed}\n{seen}"


def test_in_realtime_a_replan_waits_for_a_dead_global_planner_while_the_robot_brakes(
    tmp_path: Path,
) -> None:
    """wall-blocks-path: the wall across the plan forces a replan while the global planner
    is dead; ticks go on (realtime does not wait), answered braking, with the replan
    asked again after a back-off, until the restarted global planner answers."""
    run = FaultRun("wall-blocks-path", tmp_path, mode="realtime", speed=REALTIME_SPEED)
    with run.running():
        run.start()
        run.wait_tick(20)
        sent = run.send("global_planner", signal.SIGKILL)

        def failures() -> list[int]:
            return [s.tick for s in run.nav.since(sent) if "replan failed" in s.reason]

        run.wait_until(lambda: len(failures()) >= 10, 60.0, "ten ticks waiting for a replan")
        waiting = [o for o in run.odom.since(sent) if o.tick >= min(failures())]
        back = run.restart("global_planner")
        adopted = run.nav.before(sent)[-1].plan_request_id

        def replanned() -> bool:
            return any(s.plan_request_id not in ("", adopted) for s in run.nav.since(back))

        run.wait_until(replanned, 60.0, "the replan adopted")
        _resumed(run, back)
        assert not run.collided()
    counters = run.counters("local_planner")
    print(f"while waiting: {counters}")
    assert counters.get("replans_deferred", 0) > 0, "ticks answered during the back-off"
    assert counters["plan_failures"] < len(failures()), "not asked on every tick"
    assert waiting[-1].v <= waiting[0].v, "the robot braked while it waited"
