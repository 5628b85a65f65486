"""`antnav up` and its recording: a file of its own for every deployment, and a failed
recording reported (``recording_error``, a warning line, exit 4) without stopping the mission."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

from antnav import up_command, up_recording
from antnav.launcher import ServiceProcess
from common.recording import inspect_recording
from tests.tmpfs import tiny_tmpfs

REPO = Path(__file__).resolve().parents[2]
ANTNAV = Path(sys.executable).with_name("antnav")
UP_TIMEOUT_S = 600.0


def test_default_recording_names_are_unique_and_created_exclusively(tmp_path: Path) -> None:
    paths = [up_command.default_recording_path("sample-small", tmp_path) for _ in range(50)]
    assert len(set(paths)) == 50
    for path in paths:
        assert re.fullmatch(r"sample-small-\d{8}-\d{6}-[0-9a-f]{6}\.mcap", path.name), path
        assert path.exists() and path.stat().st_size == 0  # reserved: nobody else gets it


def test_a_recorder_that_failed_to_write_is_a_failed_recording_with_its_reason(
    tmp_path: Path,
) -> None:
    line = "cannot write x.mcap: No space left on device (ENOSPC); kept at least 3 messages"
    recorder = ServiceProcess(
        "recorder",
        [
            sys.executable,
            "-c",
            f"import sys; print('recorder: recording'); print({'recorder: error: ' + line!r});"
            " sys.exit(4)",
        ],
        tmp_path / "recorder.log",
    )
    recorder.start()
    assert recorder.process is not None
    recorder.process.wait(timeout=60)
    assert up_recording.recording_failed(recorder)
    state = up_command.RecordingState()
    state.note_failure(recorder, quiet=True)
    state.note_failure(recorder, quiet=True)  # once
    assert state.error == line
    other = ServiceProcess("map_server", recorder.argv, tmp_path / "map_server.log")
    other.start()
    assert other.process is not None
    other.process.wait(timeout=60)
    assert not up_recording.recording_failed(other)


def _up(cwd: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [str(ANTNAV), "up", "--scenario", "sample-small", "--json", "--quiet", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _finish(process: subprocess.Popen[str]) -> tuple[int, dict, str]:
    try:
        stdout, stderr = process.communicate(timeout=UP_TIMEOUT_S)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    lines = stdout.strip().splitlines()
    return process.returncode, json.loads(lines[-1]) if lines else {}, stderr


def test_two_deployments_started_together_record_to_two_whole_files(tmp_path: Path) -> None:
    first, second = _up(tmp_path), _up(tmp_path)
    results = [_finish(first), _finish(second)]
    for status, outcome, stderr in results:
        assert status == 0, stderr
        assert "Traceback" not in stderr
        assert outcome["reached"] and outcome["recording_error"] is None
    recordings = {outcome["recording"] for _, outcome, _ in results}
    assert len(recordings) == 2
    for recording in recordings:
        summary = inspect_recording(tmp_path / recording)
        assert summary.has_summary and not summary.damaged and not summary.truncated
        assert summary.counts()["antnav/robot/odom"] > 100


def test_a_recording_on_a_full_disk_is_reported_and_the_mission_completes(
    tmp_path: Path,
) -> None:
    with tiny_tmpfs("256k") as folder:
        record = folder / "x.mcap"  # sample-small records about 550 kB: it cannot fit
        status, outcome, stderr = _finish(
            _up(tmp_path, "--record", str(record), "--log-dir", str(tmp_path / "logs"))
        )
        assert "Traceback" not in stderr, stderr
        assert outcome["reached"], outcome  # the mission went on without its recorder
        assert status == up_command.EXIT_RECORDING_FAILED, stderr
        error = outcome["recording_error"]
        assert error.startswith(f"cannot write {record}: No space left on device (ENOSPC)")
        assert f"antnav up: warning: recording failed: {error}" in stderr.splitlines()
        assert outcome["exit_codes"]["recorder"] == 4

        inspected = subprocess.run(
            [str(ANTNAV), "inspect", str(record), "--json"],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert inspected.returncode == 0, inspected.stderr
        assert "Traceback" not in inspected.stderr
        report = json.loads(inspected.stdout)
        assert report["recovered_messages"] > 0 and not report["damage"]["damaged"]
