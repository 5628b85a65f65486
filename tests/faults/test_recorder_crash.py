"""A recorder SIGKILLed mid-run loses at most its last half second: ``antnav inspect`` of
the file it leaves recovers every message a second subscriber (this test, on the hub)
received up to 0.5 s before the kill, byte for byte; a restarted recorder records to a
new file and leaves that one as it was.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import zenoh

from common.recording import LOSS_BOUND_S, inspect_recording, iter_recorded
from tests.faults.harness import FaultRun

RUN_BEFORE_KILL_S = 3.3
"""Wall time the recorder records before the kill (several flush periods, any phase)."""


def test_a_sigkilled_recorder_loses_at_most_its_last_half_second(tmp_path: Path) -> None:
    run = FaultRun("paper-20x20-dynamic", tmp_path, mode="realtime", speed=1.0)
    received: list[tuple[float, str, bytes]] = []
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            with lock:
                received.append((time.monotonic(), str(sample.key_expr), sample.payload.to_bytes()))

    with run.running():
        everything = run.hub.session.declare_subscriber(run.topics.everything, on_sample)
        try:
            run.start()
            recording_from = run.token_change("recorder", True, since=0.0, timeout_s=1.0)
            run.wait_tick(10)
            time.sleep(RUN_BEFORE_KILL_S)
            killed = run.send("recorder", signal.SIGKILL)
            size = run.recording.stat().st_size
            run.restart("recorder")
            # The mission goes on; 2 ticks of slack: this test's own odometry collector
            # may lag the hub, so a tick routed before the restarted recorder subscribed
            # can still count as "after" here (a fresh clone's suite once saw 9 of 10).
            run.wait_tick(run.odom.messages()[-1].tick + 12)
        finally:
            everything.undeclare()
    assert all(code == 0 for code in run.exit_codes.values()), f"{run.exit_codes}\n{run.tails()}"

    inspected = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "inspect", str(run.recording), "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert inspected.returncode == 0, inspected.stderr
    report = json.loads(inspected.stdout)
    assert not report["has_summary"] and report["recovered_messages"] > 0, report

    # The recorder's subscriber is declared before its token: from the token on, it got
    # every message the hub routed, as this test's subscriber did -- except its own
    # "starting" status, published before that subscriber (the token and that sample
    # reach this test on two Zenoh threads, so their order here may be either).
    own_start = run.topics.status("recorder"), b'"state":"starting"'
    with lock:
        expected = [
            (t, k, p)
            for t, k, p in received
            if recording_from <= t < killed and not (k == own_start[0] and own_start[1] in p)
        ]
    recorded = Counter(
        (m.key, m.payload) for m in iter_recorded(run.recording) if not m.key.startswith("/")
    )
    lost: list[float] = []
    lost_keys: list[tuple[float, str]] = []
    for wall_s, key, payload in expected:
        if recorded[(key, payload)] > 0:
            recorded[(key, payload)] -= 1
        else:
            lost.append(wall_s)
            lost_keys.append((round(killed - wall_s, 3), key))
    oldest_lost_s = killed - min(lost) if lost else 0.0
    recovered = len(expected) - len(lost)
    print(
        f"recovered {recovered} of {len(expected)} messages; lost {len(lost)}, the oldest "
        f"{oldest_lost_s:.3f} s before the kill"
    )
    assert recovered > 200  # 10 ticks a second of 7 messages each, and the statuses
    assert oldest_lost_s <= LOSS_BOUND_S, (
        f"lost a message {oldest_lost_s:.3f} s old; (age, key) of the lost: {lost_keys[:30]}"
    )
    counts = {c["topic"]: c["message_count"] for c in report["channels"]}
    assert sum(n for topic, n in counts.items() if not topic.startswith("/")) >= recovered

    # The restarted recorder kept that file and wrote its own, finished.
    assert run.recording.stat().st_size == size
    second = inspect_recording(run.recording.with_name(f"{run.recording.stem}.1.mcap"))
    assert second.has_summary and second.counts().get(run.topics.odom, 0) >= 10
