"""The committed sample recording: small, finished, inspectable and replayable on a fresh clone.

``recordings/sample-small.mcap`` is ``antnav up --scenario sample-small --record
recordings/sample-small.mcap`` (one lockstep mission of ``sim/scenarios/sample-small.toml``
with the improved DWA).  Re-record it the same way when a message schema changes.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import msgspec

from common.bus import open_local_hub, unique_namespace
from common.messages import MissionOutcome
from common.recording import iter_recorded

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "recordings" / "sample-small.mcap"
NAMESPACE = "antnav"
MAX_BYTES = 1_000_000

BUS_CHANNELS = {
    f"{NAMESPACE}/map": "antnav.Map",
    f"{NAMESPACE}/clock": "antnav.ClockTick",
    f"{NAMESPACE}/robot/global_path": "antnav.GlobalPath",
    f"{NAMESPACE}/robot/odom": "antnav.Odometry",
    f"{NAMESPACE}/robot/sensed": "antnav.SensedObstacles",
    f"{NAMESPACE}/robot/cmd_vel": "antnav.VelocityCommand",
    f"{NAMESPACE}/robot/local_plan": "antnav.LocalPlan",
    f"{NAMESPACE}/robot/nav_status": "antnav.NavigationStatus",
    f"{NAMESPACE}/robot/ground_truth": "antnav.GroundTruth",
    f"{NAMESPACE}/robot/outcome": "antnav.MissionOutcome",
    **{
        f"{NAMESPACE}/status/{service}": "antnav.ServiceStatus"
        for service in ("map_server", "global_planner", "local_planner", "simulator", "recorder")
    },
}
VIZ_CHANNELS = {
    "/viz/map": "foxglove.Grid",
    "/viz/global_path": "foxglove.SceneUpdate",
    "/viz/pruned_path": "foxglove.SceneUpdate",
    "/viz/local_plan": "foxglove.SceneUpdate",
    "/viz/scene": "foxglove.SceneUpdate",
    "/viz/sensed": "foxglove.SceneUpdate",
    "/viz/tf": "foxglove.FrameTransform",
}


def _antnav(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "antnav.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_the_sample_is_committed_and_under_1_mb() -> None:
    assert SAMPLE.is_file()
    assert 0 < SAMPLE.stat().st_size < MAX_BYTES


def test_inspect_lists_every_channel_of_a_finished_mission() -> None:
    done = _antnav("inspect", str(SAMPLE))
    assert done.returncode == 0, done.stderr
    for topic, schema in {**BUS_CHANNELS, **VIZ_CHANNELS}.items():
        assert any(line.split()[:2] == [topic, schema] for line in done.stdout.splitlines()), (
            f"{topic} ({schema}) missing from:\n{done.stdout}"
        )
    assert "recovered" not in done.stdout  # the recorder finished the file

    report = json.loads(_antnav("inspect", str(SAMPLE), "--json").stdout)
    assert report["has_summary"] is True
    counts = {c["topic"]: c["message_count"] for c in report["channels"]}
    assert counts[f"{NAMESPACE}/robot/outcome"] == 1
    ticks = counts[f"{NAMESPACE}/robot/cmd_vel"]
    assert 100 <= ticks <= 400  # a short mission
    assert counts[f"{NAMESPACE}/robot/odom"] >= ticks and counts["/viz/tf"] >= ticks


def test_the_recorded_mission_reached_the_goal_of_sample_small() -> None:
    (record,) = iter_recorded(SAMPLE, topics=[f"{NAMESPACE}/robot/outcome"])
    outcome = msgspec.json.decode(record.payload, type=MissionOutcome)
    assert outcome.scenario == "sample-small"
    assert outcome.reached and outcome.collisions == 0


def test_replay_fast_with_no_service_running_exits_0() -> None:
    """Nothing but a hub: the replay publishes every bus message and ends."""
    with open_local_hub(namespace=unique_namespace("sample-replay")) as hub:
        done = _antnav(
            "replay", str(SAMPLE), "--fast",
            "--connect", hub.bus.endpoint, "--namespace", hub.bus.namespace,
        )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "replayed" in done.stdout and f"into namespace {hub.bus.namespace}" in done.stdout


def test_a_reader_that_goes_away_is_no_error() -> None:
    """`antnav inspect FILE | head -1`: the pipe closes before the output is written."""
    process = subprocess.Popen(
        [sys.executable, "-m", "antnav.cli", "inspect", str(SAMPLE)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    assert process.stdout is not None and process.stderr is not None
    process.stdout.close()  # nobody reads: every write meets a closed pipe
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=120) == 0, stderr
    assert "Traceback" not in stderr
