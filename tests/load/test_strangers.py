"""Single well-formed messages from a stranger: none may end, steer or freeze a mission.

A second session (holding no service's liveliness token) sends, in the middle of a
running mission, messages that decode perfectly:

- odometry of tick 10^12 (it used to pin the local planner's last tick: no tick was
  ever answered again) and a velocity command of tick 10^12 (in realtime the
  simulator then ignored every real command);
- a command at full speed for the current tick, and a ``reached`` navigation status
  (it used to end the mission with ``reached: true``);
- a map with a higher revision that blocks the start and walls in the goal (it used to
  outrank the map server's, so the next mission retried its first plan forever).

Each is dropped at the edge (``foreign:<key>`` in the receiver's status counters):
every mission is the one :func:`antnav.navigation.navigate` runs in process, tick
for tick, and a second mission in the same deployment starts and ends normally.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from antnav.navigate_command import load
from antnav.navigation import navigate
from common.bus import LocalBus, free_tcp_port, open_session, unique_namespace
from common.grid import OccupancyGrid
from common.messages import (
    MapMsg,
    MissionOutcome,
    NavigationStatus,
    Odometry,
    Time,
    VelocityCommand,
    encode,
    map_to_msg,
)
from sim.scenario import scenario_grid
from tests.faults.harness import FaultRun

SCENARIO = "paper-20x20-dynamic"
FAR_FUTURE_TICK = 10**12
MISSIONS = 2


def hostile_map(scenario_name: str) -> MapMsg:
    """The scenario's map with its start blocked and its goal walled in, revision 1000."""
    scenario = load(scenario_name)
    blocked = np.array(scenario_grid(scenario).blocked, dtype=np.bool_, copy=True)
    start, goal = scenario.start.cell, scenario.goal.cell
    blocked[start[0], start[1]] = True
    rows, cols = blocked.shape
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            r, c = goal[0] + dr, goal[1] + dc
            if (dr or dc) and 0 <= r < rows and 0 <= c < cols:
                blocked[r, c] = True
    return map_to_msg(OccupancyGrid(blocked), revision=1000)


def send_strangers_messages(run: FaultRun, tick: int) -> None:
    """Everything in the module docstring, from a session of its own, once each."""
    topics = run.topics
    stamp = Time.from_seconds(0.1 * tick)
    with open_session(run.hub.bus.client_options()) as stranger:
        stranger.put(
            topics.odom,
            encode(Odometry(stamp=stamp, tick=FAR_FUTURE_TICK, x=1.0, y=1.0, theta=0.0, v=0, w=0)),
        )
        for command_tick in (FAR_FUTURE_TICK, tick):
            command = VelocityCommand(stamp=stamp, tick=command_tick, v_mps=1.5, w_rps=1.0)
            stranger.put(topics.cmd_vel, encode(command))
        reached = NavigationStatus(
            stamp=stamp, tick=tick, status="reached", reason="", replans=0, distance_to_goal_m=0.0
        )
        stranger.put(topics.nav_status, encode(reached))
        stranger.put(topics.map, encode(hostile_map(run.scenario)))


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_no_message_from_a_stranger_ends_steers_or_freezes_a_mission(
    tmp_path: Path, mode: str
) -> None:
    missions = MISSIONS if mode == "lockstep" else 1
    run = FaultRun(SCENARIO, tmp_path, mode=mode, simulator_args=["--missions", str(missions)])
    with run.running():
        run.start()
        odom = run.wait_tick(30)
        send_strangers_messages(run, odom.tick)
        run.wait_until(lambda: len(run.outcomes.items) >= missions, 300.0, "every outcome")
        outcomes = run.outcomes.messages()
        run.finish()  # the services' last statuses carry their final counters
        counters = {name: run.counters(name) for name in ("local_planner", "simulator")}
    topics = run.topics
    for outcome in outcomes:
        assert outcome.reached and outcome.reason == "goal reached", (outcome, run.state())
        assert outcome.collisions == 0
    if mode == "lockstep":  # deterministic: exactly the in-process mission, both times
        expected = navigate(load(SCENARIO), "improved")
        for outcome in outcomes:
            assert outcome.steps == expected.steps
            assert outcome.trajectory_length_m == pytest.approx(expected.trajectory_length_m)
    else:
        assert outcomes[0].steps > odom.tick + 100  # "reached" at tick 30 did not end it
    assert counters["local_planner"].get(f"foreign:{topics.odom}", 0) >= 1, counters
    assert counters["local_planner"].get(f"foreign:{topics.map}", 0) >= 1, counters
    assert counters["simulator"].get(f"foreign:{topics.cmd_vel}", 0) >= 2, counters
    assert counters["simulator"].get(f"foreign:{topics.nav_status}", 0) >= 1, counters


def test_antnav_up_waits_for_the_simulators_outcome_not_a_strangers(tmp_path: Path) -> None:
    """A MissionOutcome from another session used to end ``antnav up`` with its values."""
    port, namespace = free_tcp_port(), unique_namespace("antnav-stranger")
    bus = LocalBus(port, namespace)
    command = [
        sys.executable, "-m", "antnav.cli", "up", "--scenario", SCENARIO, "--missions", "3",
        "--port", str(port), "--namespace", namespace, "--no-record", "--json", "--quiet",
        "--log-dir", str(tmp_path / "logs"),
    ]  # fmt: skip
    up = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(0.5)
        with open_session(bus.client_options()) as stranger:
            odometry = stranger.declare_subscriber(bus.topics.odom)
            assert odometry.recv() is not None  # the first mission runs
            fake = MissionOutcome(
                stamp=Time.from_seconds(1.0), reached=True, collisions=0, min_clearance_m=9.0,
                trajectory_length_m=1.0, time_to_goal_s=1.0, steps=10, replans=0,
                compute_ms_per_step=0.0, samples_per_step=0.0, reason="goal reached",
                scenario=SCENARIO, planner="improved", seed=0,
            )  # fmt: skip
            for _ in range(3):
                stranger.put(bus.topics.outcome, encode(fake))
            odometry.undeclare()
        out, err = up.communicate(timeout=600)
    finally:
        if up.poll() is None:
            up.kill()
            up.communicate()
    assert up.returncode == 0, err[-3000:]
    result = json.loads(out)
    expected = navigate(load(SCENARIO), "improved")
    assert [m["steps"] for m in result["missions"]] == [expected.steps] * 3, result
