"""``antnav up --restart``: a service SIGKILLed in the middle of the mission is started
again by the launcher itself, and the mission completes (``--json`` counts the restart).

The test joins ``antnav up``'s hub as one more client to watch the odometry, and
kills the service (a child of the ``antnav up`` process, found in /proc) at a tick.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from common.bus import BusOptions, free_tcp_port, open_session, unique_namespace
from common.messages import Odometry
from common.recording import inspect_recording
from common.topics import Topics
from tests.services.helpers import collect

KILL_TICK = 30
"""Early in the mission, so a restarted service is up long before the mission ends."""
UP_TIMEOUT_S = 240.0


def _child_pid(parent: int, service: str) -> int | None:
    """The pid of ``python -m services.<service>`` whose parent is ``parent``."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError):
            continue
        if int(fields[1]) == parent and f"services.{service}".encode() in cmdline:
            return int(stat.parent.name)
    return None


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("service", ["local_planner", "simulator", "recorder"])
def test_up_restart_brings_a_killed_service_back_and_the_mission_completes(
    tmp_path: Path, service: str
) -> None:
    port = free_tcp_port()
    namespace = unique_namespace("antnav-up-restart")
    record = tmp_path / "run.mcap"
    up = subprocess.Popen(
        [
            *(sys.executable, "-m", "antnav.cli", "up", "--restart", "--json", "--quiet"),
            *("--scenario", "paper-20x20-dynamic", "--record", str(record)),
            *("--port", str(port), "--namespace", namespace, "--log-dir", str(tmp_path)),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        options = BusOptions(namespace, connect=(f"tcp/127.0.0.1:{port}",), connect_timeout_s=60.0)
        with (
            open_session(options) as session,
            collect(session, Topics(namespace).odom, Odometry) as odom,
        ):
            odom.wait_for(lambda m: bool(m) and m[-1].tick >= KILL_TICK, UP_TIMEOUT_S)
            pid = _child_pid(up.pid, service)
            assert pid is not None, f"no {service} under antnav up"
            killed_at = time.monotonic()
            os.kill(pid, signal.SIGKILL)
        stdout, stderr = up.communicate(timeout=UP_TIMEOUT_S)
    finally:
        if up.poll() is None:
            up.kill()
            up.communicate()
    assert up.returncode == 0, f"exit {up.returncode}\n{stderr[-3000:]}"
    result = json.loads(stdout.strip().splitlines()[-1])
    print(f"{service}: mission done {time.monotonic() - killed_at:.1f} s after the kill")
    assert result["reached"] and result["reason"] == "goal reached", result
    assert result["collisions"] == 0, result
    assert result["restarts"] == {service: 1}, result
    assert all(code == 0 for code in result["exit_codes"].values()), result
    if service == "recorder":  # the crashed recorder's file is kept, the new one finished
        assert not inspect_recording(record).has_summary
        assert inspect_recording(record.with_name("run.1.mcap")).has_summary
    else:
        assert inspect_recording(record).has_summary
