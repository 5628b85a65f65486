"""The hub killed and started again mid-mission: every service reconnects, the mission ends.

The hub is its own process here (``python -m common.router``); every service and
this test's session are its clients.  Killing it closes every transport at once
(what a slow reader's closed transport or a network blip does to one); Zenoh's
clients keep connecting and declare their subscribers, queryables and tokens
again, so nothing is restarted.  Each service logs the loss and the return once
(:class:`common.bus.ConnectionWatch`).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.faults.harness import FaultRun

SCENARIO = "paper-20x20-dynamic"
SERVICES = ("map_server", "global_planner", "local_planner", "simulator", "recorder")


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_mission_completes_when_the_hub_is_killed_and_started_again(
    tmp_path: Path, mode: str
) -> None:
    run = FaultRun(SCENARIO, tmp_path, mode=mode, external_hub=True)
    with run.running():
        run.start()
        run.wait_cruising(min_tick=20)
        killed = run.kill_hub()
        # Every token goes with the hub (this session's view of them too).
        run.token_change("local_planner", False, since=killed, timeout_s=30.0)
        run.start_hub()
        outcome = run.finish()
        assert outcome.reached, f"{outcome.reason}\n{run.state()}"
        assert not run.collided(), run.state()
        for name in SERVICES:
            log = run.service(name).log_path.read_text()
            assert "lost the connection to the hub" in log, f"{name}:\n{log[-2000:]}"
            assert log.count("lost the connection to the hub") == 1, f"{name}:\n{log[-2000:]}"
            assert "connected to the hub" in log and "again after" in log, f"{name}:\n{log}"
