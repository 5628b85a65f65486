"""The recorder service when its disk fills up: one line, no traceback, exit 4, a last
status saying so, and a file that ``antnav inspect`` reads up to the failed write.

Two ways to fill a disk: a file size limit (``RLIMIT_FSIZE``: writes past it fail
with EFBIG, as Python ignores SIGXFSZ), which runs anywhere, and a real 256 kB
tmpfs (ENOSPC), which needs root and is skipped with its reason otherwise.
"""

from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from common.bus import (
    Publisher,
    TypedSubscriber,
    open_local_hub,
    unique_namespace,
    wait_for_services,
)
from common.messages import GroundTruth, MovingObstacle, RobotState, ServiceStatus, Time
from services.recorder.core import EXIT_WRITE_FAILED
from tests.tmpfs import tiny_tmpfs

REPO = Path(__file__).resolve().parents[2]
STARTUP_TIMEOUT_S = 20.0
FILL_TIMEOUT_S = 120.0
"""How long the test publishes for the recorder to fill its disk (it takes about a second)."""


def _ground_truth(i: int) -> GroundTruth:
    moving = [
        MovingObstacle(id=k, x=0.1 * k, y=0.2 * i % 7, vx=0.4, vy=0.0, shape="disc", size_m=0.3)
        for k in range(20)
    ]
    robot = RobotState(x=0.01 * i, y=0.5, theta=0.0, v=0.3, w=0.0)
    return GroundTruth(
        stamp=Time(sec=i, nsec=0), tick=i, robot=robot, moving=moving, collided=False, appeared=[]
    )


def _record_until_the_disk_is_full(
    output: Path, preexec_fn: Callable[[], None] | None = None
) -> tuple[subprocess.CompletedProcess[str], ServiceStatus | None]:
    """Run the recorder on ``output``, publish until it gives up; its result, last status."""
    with open_local_hub(namespace=unique_namespace("recorder-full")) as hub:
        topics = hub.bus.topics
        last: list[ServiceStatus] = []
        stopping = threading.Event()

        def on_status(msg: ServiceStatus) -> None:
            last[:] = [msg]
            if msg.state == "stopping":
                stopping.set()

        statuses = TypedSubscriber(hub.session, topics.status("recorder"), ServiceStatus, on_status)
        argv = [sys.executable, "-m", "services.recorder", "--output", str(output)]
        recorder = subprocess.Popen(
            [*argv, *hub.bus.cli_args()],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=preexec_fn,
        )
        try:
            wait_for_services(hub.session, topics, ["recorder"], STARTUP_TIMEOUT_S)
            deadline = time.monotonic() + FILL_TIMEOUT_S
            with Publisher(hub.session, topics.ground_truth, GroundTruth) as publisher:
                i = 0
                while recorder.poll() is None and time.monotonic() < deadline:
                    publisher.publish(_ground_truth(i))
                    i += 1
                    time.sleep(0.002)  # a mission's pace: several flushes before it is full
            if recorder.poll() is None:
                recorder.send_signal(signal.SIGTERM)
            stdout, stderr = recorder.communicate(timeout=60)
            stopping.wait(5.0)
        finally:
            if recorder.poll() is None:
                recorder.kill()
                recorder.wait()
            statuses.undeclare()
    done = subprocess.CompletedProcess(recorder.args, recorder.returncode, stdout, stderr)
    return done, (last[0] if last else None)


def _check_the_failure(
    output: Path, done: subprocess.CompletedProcess[str], status: ServiceStatus | None, why: str
) -> None:
    assert done.returncode == EXIT_WRITE_FAILED, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("recorder: error:")]
    assert len(errors) == 1, done.stderr
    (line,) = errors
    assert f"cannot write {output}: {why}" in line, line
    assert "kept " in line and "the file up to there is readable" in line
    assert done.stderr.strip().splitlines()[-1] == line  # its last word
    assert status is not None and status.state == "stopping", status
    assert status.counters["write_failed"] == 1
    kept = status.counters["kept_messages"]

    inspected = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "inspect", str(output), "--json"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert inspected.returncode == 0, inspected.stderr
    assert "Traceback" not in inspected.stderr
    report = json.loads(inspected.stdout)
    assert not report["has_summary"] and not report["damage"]["damaged"]
    assert report["recovered_messages"] >= kept
    assert report["recovered_messages"] > 0


def _limit_file_size() -> None:
    resource.setrlimit(resource.RLIMIT_FSIZE, (256 * 1024, 256 * 1024))


def test_a_file_size_limit_is_one_line_exit_4_and_a_readable_file(tmp_path: Path) -> None:
    output = tmp_path / "limited.mcap"
    done, status = _record_until_the_disk_is_full(output, preexec_fn=_limit_file_size)
    _check_the_failure(output, done, status, "File too large (EFBIG)")


def test_a_full_tmpfs_is_one_line_exit_4_and_a_readable_file() -> None:
    with tiny_tmpfs("256k") as folder:
        output = folder / "full.mcap"
        done, status = _record_until_the_disk_is_full(output)
        _check_the_failure(output, done, status, "No space left on device (ENOSPC)")
