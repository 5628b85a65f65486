"""Slow readers and floods beside a running mission: control goes on, no token drops.

Each test runs the five services as real processes (:class:`tests.faults.harness.
FaultRun`) and, during the mission, one disturbance from outside the project:

- a read-only client on ``{ns}/**`` that takes 20 ms per sample (a slow viewer);
- the recorder stopped 0.6 s, resumed 0.05 s, in a loop (alive within its lease);
- 20,000 puts per second on a key no service uses, with congestion control BLOCK.

Before issue 9 each of these stalled the lockstep clock or closed transports
(the hub could not push a BLOCK message to the slow link, and after 5 s closed
it, dropping every liveliness token behind it).  The tests wait for events —
the outcome, the tokens — never for speed; the timing is in
``benchmarks/control_under_load.py``.
"""

from __future__ import annotations

import contextlib
import math
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from benchmarks.disturbers import Throttle
from common.messages import MissionOutcome
from tests.faults.harness import FaultRun

LOCKSTEP_SCENARIO = "paper-30x30-dynamic"
"""The longest shipped mission (about 1100 ticks, 3-4 s of wall time in lockstep): long
enough for a slow reader's buffers to fill many times over."""
REALTIME_SCENARIO = "paper-20x20-dynamic"
"""About 60 s simulated, 30 s of wall time at the harness's realtime speed 2."""


LOCKSTEP_MISSIONS = 8
"""Lockstep missions back to back under the disturbance (about 25 s): with congestion
control BLOCK the hub closed the slow reader's transport within that (tokens lost)."""


def make_run(mode: str, root: Path) -> FaultRun:
    if mode == "lockstep":
        missions = ["--missions", str(LOCKSTEP_MISSIONS)]
        return FaultRun(LOCKSTEP_SCENARIO, root, mode=mode, simulator_args=missions)
    return FaultRun(REALTIME_SCENARIO, root, mode=mode)


def wait_all_outcomes(run: FaultRun) -> list[MissionOutcome]:
    """Every mission's outcome (one in realtime, :data:`LOCKSTEP_MISSIONS` in lockstep)."""
    expected = LOCKSTEP_MISSIONS if run.mode == "lockstep" else 1
    run.wait_until(lambda: len(run.outcomes.items) >= expected, 300.0, f"{expected} outcomes")
    return run.outcomes.messages()


REPO = Path(__file__).resolve().parents[2]


@contextlib.contextmanager
def disturber(run: FaultRun, *args: str) -> Iterator[None]:
    """``python -m benchmarks.disturbers ARGS --connect <hub>`` for the block."""
    process = subprocess.Popen(
        [sys.executable, "-m", "benchmarks.disturbers", *args, "--connect", run.hub.bus.endpoint],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert process.stdout is not None
        first = process.stdout.readline()
        assert '"ready"' in first, first + process.stdout.read()
        yield
    finally:
        process.terminate()
        out, _ = process.communicate(timeout=30.0)
        assert process.returncode == 0, out


def tokens_lost(run: FaultRun, since: float) -> list[str]:
    """Services whose token went after ``since`` (none may, with every process alive),
    but the simulator's once the last outcome is in, or its last going when it exited 0
    (``--until-done``: it exits after the outcome; under a flood the outcome may reach this
    test after the token's going does).  A going before that still counts."""
    exited_0 = run.service("simulator").exit_code() == 0
    with run.changed:
        done_s = run.outcomes.items[-1].wall_s if run.outcomes.items else math.inf
        simulator = [e for e in run.tokens if e.service == "simulator"]
        exit_event = simulator[-1] if exited_0 and simulator and not simulator[-1].alive else None
        return [
            e.service
            for e in run.tokens
            if e.wall_s >= since
            and not e.alive
            and not (e.service == "simulator" and (e is exit_event or e.wall_s >= done_s))
        ]


def recorder_alive(run: FaultRun) -> bool:
    events = [e for e in run.tokens if e.service == "recorder"]
    return bool(events) and events[-1].alive


def assert_unharmed(run: FaultRun, since: float, mode: str) -> None:
    for outcome in wait_all_outcomes(run):
        assert outcome.reached and outcome.collisions == 0, f"{outcome}\n{run.state()}"
    assert not tokens_lost(run, since), f"{tokens_lost(run, since)}\n{run.state()}"
    if mode == "lockstep":  # no tick went unanswered: no message of the loop was lost
        run.wait_until(lambda: "missed_ticks" in run.counters("simulator"), 10.0, "counters")
        assert run.counters("simulator")["missed_ticks"] == 0, run.counters("simulator")
    run.finish()


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_subscriber_taking_20_ms_per_sample_does_not_hold_back_the_mission(
    tmp_path: Path, mode: str
) -> None:
    run = make_run(mode, tmp_path)
    with run.running():
        run.start()
        since = time.monotonic()
        with disturber(run, "observer", "--key", run.topics.everything, "--delay-ms", "20"):
            assert_unharmed(run, since, mode)


def test_a_recorder_paused_and_resumed_in_a_loop_does_not_hold_back_the_mission(
    tmp_path: Path,
) -> None:
    run = make_run("lockstep", tmp_path)
    with run.running():
        run.start()
        since = time.monotonic()
        pid = run.service("recorder").pid
        assert pid is not None
        with Throttle(pid, stop_s=0.6, run_s=0.05) as throttle:
            outcomes = wait_all_outcomes(run)
        assert throttle.cycles >= 1
        for outcome in outcomes:
            assert outcome.reached and outcome.collisions == 0, f"{outcome}\n{run.state()}"
        # The control services' tokens stay.  The recorder's own may go: stopped 0.6 s and
        # given 0.05 s on a busy machine, it can miss its 1 s lease, and the hub closes its
        # transport; it then connects again by itself.
        lost = [name for name in tokens_lost(run, since) if name != "recorder"]
        assert not lost, run.state()
        assert run.counters("simulator").get("missed_ticks", 0) == 0
        run.wait_until(lambda: recorder_alive(run), 30.0, "the recorder's token back")
        run.finish()


def test_a_blocking_flood_on_a_foreign_key_does_not_disturb_control(tmp_path: Path) -> None:
    run = FaultRun(REALTIME_SCENARIO, tmp_path, mode="realtime")
    with run.running():
        run.start()
        since = time.monotonic()
        key = f"{run.topics.namespace}/{run.topics.robot}/zzz"
        with disturber(run, "flood", "--key", key, "--rate", "20000", "--block"):
            assert_unharmed(run, since, "realtime")
