"""The recorder service as a real process on an isolated loopback bus."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import jsonschema
import numpy as np
import zenoh
from mcap.reader import make_reader

from common.bus import (
    Publisher,
    TypedSubscriber,
    open_local_hub,
    unique_namespace,
    wait_for_services,
)
from common.grid import OccupancyGrid
from common.messages import (
    GlobalPath,
    GroundTruth,
    LocalPlan,
    Odometry,
    RobotState,
    ServiceStatus,
    Time,
    encode,
    map_to_msg,
)
from common.recording import inspect_recording, iter_recorded, recorder_counts
from common.topics import Topics

REPO = Path(__file__).resolve().parents[2]
N = 40
STARTUP_TIMEOUT_S = 8.0


def _odom(i: int) -> Odometry:
    return Odometry(
        stamp=Time(sec=1, nsec=i), tick=i, x=0.1 * i, y=0.5, theta=0.01 * i, v=0.3, w=0.0
    )


def _local_plan(i: int) -> LocalPlan:
    poses = [(0.1 * i + 0.05 * k, 0.5, 0.0) for k in range(5)]
    return LocalPlan(stamp=Time(sec=2, nsec=i), tick=i, poses=poses, admissible=4, samples=9)


def _ground_truth(i: int) -> GroundTruth:
    robot = RobotState(x=0.1 * i, y=0.5, theta=0.0, v=0.3, w=0.0)
    return GroundTruth(
        stamp=Time(sec=3, nsec=i), tick=i, robot=robot, moving=[], collided=False, appeared=[]
    )


COUNT_TIMEOUT_S = 60.0
"""How long the recorder may take to report what it recorded (a loaded machine)."""


def _wait_for_counts(
    status: list[ServiceStatus], expected: dict[str, int], changed: threading.Condition
) -> dict[str, int]:
    def done() -> bool:
        return bool(status) and all(
            status[-1].counters.get(f"recorded:{key}", 0) >= n for key, n in expected.items()
        )

    with changed:
        changed.wait_for(done, timeout=COUNT_TIMEOUT_S)
    return dict(status[-1].counters) if status else {}


def test_recorder_writes_exactly_what_was_published_and_finishes_on_sigterm(
    tmp_path: Path,
) -> None:
    output = tmp_path / "run.mcap"
    grid_map = OccupancyGrid(np.eye(6, dtype=bool), cell_size_m=0.5)
    map_payload = encode(map_to_msg(grid_map, revision=0))
    with open_local_hub(namespace=unique_namespace("recorder-test")) as hub:
        topics: Topics = hub.bus.topics
        session = hub.session
        # The map is latched: served by a queryable, never published here, so the
        # recorder only has it if it asks for it at start.
        map_queryable = session.declare_queryable(
            topics.map, lambda query: query.reply(topics.map, map_payload)
        )
        recorder = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "services.recorder",
                "--output",
                str(output),
                "--viz-rate",  # N messages in a few ms: every one drawn
                "0",
                *hub.bus.cli_args(),
            ],
            cwd=REPO,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            status: list[ServiceStatus] = []
            changed = threading.Condition()

            def on_status(msg: ServiceStatus) -> None:
                with changed:
                    status.append(msg)
                    changed.notify_all()

            status_sub = TypedSubscriber(
                session, topics.status("recorder"), ServiceStatus, on_status
            )
            wait_for_services(session, topics, ["recorder"], STARTUP_TIMEOUT_S)

            # The map (its start-up query's answer) first: a path is drawn on it.
            _wait_for_counts(status, {topics.map: 1}, changed)
            sent: dict[str, list[bytes]] = {}
            for key, cls, make in (
                (topics.odom, Odometry, _odom),
                (topics.local_plan, LocalPlan, _local_plan),
                (topics.ground_truth, GroundTruth, _ground_truth),
            ):
                with Publisher(session, key, cls) as publisher:
                    for i in range(N):
                        publisher.publish(make(i))
                sent[key] = [encode(make(i)) for i in range(N)]
            path = GlobalPath(
                stamp=Time(sec=4, nsec=0), revision=1, path=[(5, 0), (4, 1)], pruned_path=[(5, 0)]
            )
            with Publisher(session, topics.global_path, GlobalPath) as publisher:
                publisher.publish(path)
            unknown_key = f"{topics.namespace}/experiment/notes"
            session.put(unknown_key, b'{"note": "not in the layout"}')
            session.put(f"{topics.namespace}/experiment/raw", b"\x00\x01 not json")

            expected = {key: N for key in sent} | {topics.global_path: 1, topics.map: 1}
            counters = _wait_for_counts(status, expected, changed)
            status_sub.undeclare()
            recorder.send_signal(signal.SIGTERM)
            _, stderr = recorder.communicate(timeout=60.0)
        finally:
            if recorder.poll() is None:
                recorder.kill()
                recorder.wait()
        map_queryable.undeclare()

    assert recorder.returncode == 0, stderr
    for key in sent:
        assert counters[f"recorded:{key}"] == N
        assert counters[f"received:{key}"] == N  # idle: nothing dropped, nothing missed
        assert f"dropped:{key}" not in counters and f"missed:{key}" not in counters
    assert counters[f"skipped:{topics.namespace}/experiment/raw"] == 1

    summary = inspect_recording(output)
    assert summary.has_summary and not summary.truncated
    counts = summary.counts()
    for key in sent:
        assert counts[key] == N
    assert counts[topics.map] == 1
    assert counts[topics.global_path] == 1
    assert counts[unknown_key] == 1
    assert f"{topics.namespace}/experiment/raw" not in counts
    assert summary.channel(topics.odom).schema_name == "antnav.Odometry"
    assert summary.channel(unknown_key).schema_name == "antnav.Unknown"
    for channel in summary.channels:
        assert (channel.message_encoding, channel.schema_encoding) == ("json", "jsonschema")
    assert summary.metadata["antnav"]["namespace"] == topics.namespace
    gaps = recorder_counts(summary)
    assert gaps is not None
    for key in sent:
        assert gaps[key] == {"received": N, "recorded": N}

    # Byte-exact payloads in publish order; publish time = the wall-clock receive time
    # (no ClockTick was sent, so the log time is the receive time too).
    odom = list(iter_recorded(output, topics=[topics.odom]))
    assert [r.payload for r in odom] == sent[topics.odom]
    received = [r.publish_time_ns for r in odom]
    assert received == sorted(received) and abs(received[0] - time.time_ns()) < 600e9
    assert [r.log_time_ns for r in odom] == received
    (recorded_map,) = iter_recorded(output, topics=[topics.map])
    assert recorded_map.payload == map_payload

    # Foxglove channels beside them.
    assert summary.channel("/viz/map").schema_name == "foxglove.Grid"
    assert summary.channel("/viz/tf").schema_name == "foxglove.FrameTransform"
    assert counts["/viz/tf"] == N
    assert counts["/viz/local_plan"] == N
    assert counts["/viz/scene"] == N
    assert counts["/viz/global_path"] == 1 and counts["/viz/pruned_path"] == 1
    grid = json.loads(next(iter_recorded(output, topics=["/viz/map"])).payload)
    assert grid["column_count"] == 6

    # Every message validates against the schema its channel carries in the file.
    validators: dict[int, jsonschema.Draft202012Validator] = {}
    with open(output, "rb") as fh:
        for schema, _, message in make_reader(fh).iter_messages():
            assert schema is not None
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            validators[schema.id].validate(json.loads(message.data))


def test_recorder_rejects_a_bad_namespace_in_one_line(tmp_path: Path) -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.recorder",
            "--output",
            str(tmp_path / "x.mcap"),
            "--namespace",
            "bad*ns",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=20,
    )
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "namespace" in result.stderr
    assert not (tmp_path / "x.mcap").exists()


# --- one file, one recorder; a clean stop loses nothing; gaps; priority ----------------------


class _Statuses:
    """The recorder's ServiceStatus messages as they arrive."""

    def __init__(self, session: zenoh.Session, topics: Topics) -> None:
        self.changed = threading.Condition()
        self.seen: list[ServiceStatus] = []
        self._subscriber = TypedSubscriber(
            session, topics.status("recorder"), ServiceStatus, self._add
        )

    def _add(self, msg: ServiceStatus) -> None:
        with self.changed:
            self.seen.append(msg)
            self.changed.notify_all()

    def wait_for(self, predicate: Callable[[ServiceStatus], bool], timeout_s: float) -> bool:
        with self.changed:
            return self.changed.wait_for(
                lambda: bool(self.seen) and predicate(self.seen[-1]), timeout=timeout_s
            )

    @property
    def last(self) -> ServiceStatus:
        with self.changed:
            return self.seen[-1]

    def close(self) -> None:
        self._subscriber.undeclare()


def _start_recorder(output: Path, cli_args: list[str], *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "services.recorder", "--output", str(output), *extra, *cli_args],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _stop(process: subprocess.Popen[str]) -> str:
    """SIGTERM, wait; the process's stderr."""
    try:
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=60.0)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return stderr


def test_a_second_recorder_of_the_same_file_exits_2_and_leaves_it_alone(tmp_path: Path) -> None:
    output = tmp_path / "run.mcap"
    with open_local_hub(namespace=unique_namespace("recorder-lock")) as hub:
        first = _start_recorder(output, hub.bus.cli_args())
        try:
            wait_for_services(hub.session, hub.bus.topics, ["recorder"], STARTUP_TIMEOUT_S)
            size = output.stat().st_size
            second = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "services.recorder",
                    "--output",
                    str(output),
                    *hub.bus.cli_args(),
                ],
                cwd=REPO,
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert output.stat().st_size >= size  # not truncated by the second one
        finally:
            stderr = _stop(first)
    assert second.returncode == 2, second.stderr
    (line,) = second.stderr.strip().splitlines()
    assert str(output) in line and "another process is writing it" in line
    assert "Traceback" not in second.stderr
    assert first.returncode == 0, stderr
    assert inspect_recording(output).has_summary


def test_on_sigterm_everything_that_arrived_is_written_before_the_last_status(
    tmp_path: Path,
) -> None:
    output = tmp_path / "run.mcap"
    count = 1_500
    with open_local_hub(namespace=unique_namespace("recorder-drain")) as hub:
        topics: Topics = hub.bus.topics
        statuses = _Statuses(hub.session, topics)
        recorder = _start_recorder(output, hub.bus.cli_args(), "--viz-rate", "0")
        try:
            wait_for_services(hub.session, topics, ["recorder"], STARTUP_TIMEOUT_S)
            # Local plans are drawn, every one (decoded, converted, written twice): the
            # writer lags behind the burst, and SIGTERM comes at once, with samples still queued.
            with Publisher(hub.session, topics.local_plan, LocalPlan) as publisher:
                for i in range(count):
                    publisher.publish(_local_plan(i))
        finally:
            stderr = _stop(recorder)
        assert statuses.wait_for(lambda s: s.state == "stopping", 10.0), statuses.seen[-3:]
        final = statuses.last.counters
        statuses.close()
    assert recorder.returncode == 0, stderr
    assert "Traceback" not in stderr
    key = topics.local_plan
    received = final[f"received:{key}"]
    print(f"{received} of {count} arrived before the stop; queue peak {final['queue_peak']}")
    assert received > 0
    assert final[f"recorded:{key}"] == received  # every sample that arrived is in the file
    assert final.get(f"dropped:{key}", 0) == 0
    summary = inspect_recording(output)
    assert summary.counts()[key] == received
    assert summary.counts()["/viz/local_plan"] == received
    assert recorder_counts(summary)[key]["received"] == received  # type: ignore[index]


def test_gaps_in_a_publishers_sequence_numbers_are_counted_as_missed(tmp_path: Path) -> None:
    output = tmp_path / "run.mcap"
    numbers = [0, 1, 2, 5, 6, 10, 0, 1]  # 3, 4 and 7..9 lost; then the publisher restarts
    with open_local_hub(namespace=unique_namespace("recorder-gaps")) as hub:
        topics: Topics = hub.bus.topics
        statuses = _Statuses(hub.session, topics)
        recorder = _start_recorder(output, hub.bus.cli_args())
        try:
            wait_for_services(hub.session, topics, ["recorder"], STARTUP_TIMEOUT_S)
            publisher = hub.session.declare_publisher(
                topics.odom, encoding=zenoh.Encoding.APPLICATION_JSON.with_schema("antnav.Odometry")
            )
            for i, sn in enumerate(numbers):
                publisher.put(encode(_odom(i)), source_info=zenoh.SourceInfo(publisher.id, sn))
            hub.session.put(topics.odom, encode(_odom(99)))  # no source info: not checked
            publisher.undeclare()
            arrived = statuses.wait_for(
                lambda s: s.counters.get(f"received:{topics.odom}", 0) >= len(numbers) + 1, 20.0
            )
        finally:
            stderr = _stop(recorder)
        statuses.close()
    assert arrived, statuses.seen[-1:]
    assert recorder.returncode == 0, stderr
    summary = inspect_recording(output)
    assert recorder_counts(summary)[topics.odom] == {  # type: ignore[index]
        "received": len(numbers) + 1,
        "missed": 2 + 3,
        "recorded": len(numbers) + 1,
    }


def test_the_recorder_lowers_its_own_cpu_priority_when_asked(tmp_path: Path) -> None:
    own = os.getpriority(os.PRIO_PROCESS, 0)
    with open_local_hub(namespace=unique_namespace("recorder-nice")) as hub:
        recorder = _start_recorder(tmp_path / "run.mcap", [*hub.bus.cli_args(), "--nice", "10"])
        try:
            wait_for_services(hub.session, hub.bus.topics, ["recorder"], STARTUP_TIMEOUT_S)
            niceness = os.getpriority(os.PRIO_PROCESS, recorder.pid)
        finally:
            _stop(recorder)
    assert niceness == min(19, own + 10)
