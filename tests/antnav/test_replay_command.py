"""`antnav replay`: key selection, namespace remapping, timing, and a real replay over Zenoh."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import zenoh
from mcap.reader import make_reader

from antnav import replay_command
from antnav.errors import CliError
from common.bus import open_local_hub, unique_namespace
from common.recording import McapRecorder, RecordedMessage, inspect_recording, iter_recorded

SOURCE = "antnav-rec"
ANTNAV = Path(sys.executable).with_name("antnav")


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    replay_command.add_arguments(parser)
    return parser.parse_args(argv)


def _record(path: Path, namespace: str = SOURCE, metadata: bool = True) -> None:
    """odom ×5 at 100 ms, a map, a status message and a Foxglove channel."""
    with McapRecorder(path, metadata={"namespace": namespace} if metadata else None) as recorder:
        recorder.add_topic(f"{namespace}/robot/odom", "antnav.Odometry", {"type": "object"})
        recorder.add_topic(f"{namespace}/map", "antnav.Map", {"type": "object"})
        recorder.add_topic(f"{namespace}/status/sim", "antnav.ServiceStatus", {"type": "object"})
        recorder.add_topic("/viz/tf", "foxglove.FrameTransform", {"type": "object"})
        base = 1_000_000_000
        recorder.write(f"{namespace}/map", b'{"map": true}', base, base)
        recorder.write(f"{namespace}/status/sim", b'{"s": 1}', base, base)
        for i in range(5):
            t = base + i * 100_000_000
            recorder.write(f"{namespace}/robot/odom", b'{"i": %d}' % i, t, t)
            recorder.write("/viz/tf", b"{}", t, t)


def test_remap_key_swaps_only_the_namespace_prefix() -> None:
    assert replay_command.remap_key("a/b/robot/odom", "a/b", "c") == "c/robot/odom"
    assert replay_command.remap_key("a/b/robot/odom", "a/b", "a/b") == "a/b/robot/odom"
    assert replay_command.remap_key("ab/robot/odom", "a", "c") == "ab/robot/odom"


def test_default_selection_skips_viz_and_status(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _record(path)
    summary = inspect_recording(path)
    keys = replay_command.select_keys(summary, SOURCE, "other", None)
    assert keys == {f"{SOURCE}/robot/odom": "other/robot/odom", f"{SOURCE}/map": "other/map"}
    chosen = replay_command.select_keys(summary, SOURCE, "other", ["other/robot/odom"])
    assert chosen == {f"{SOURCE}/robot/odom": "other/robot/odom"}
    with pytest.raises(CliError, match="not in"):
        replay_command.select_keys(summary, SOURCE, SOURCE, [f"{SOURCE}/nothing"])


def test_the_namespace_is_inferred_when_the_file_does_not_say(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _record(path, namespace="lab/run7", metadata=False)
    assert replay_command.recording_namespace(inspect_recording(path)) == "lab/run7"


def _records(times_ns: list[int]) -> list[RecordedMessage]:
    return [RecordedMessage("ns/k", "S", b"{}", t, t) for t in times_ns]


class _FakeTime:
    def __init__(self) -> None:
        self.now = 0.0
        self.sleeps: list[float] = []

    def clock(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


def test_replay_keeps_the_recorded_gaps_divided_by_speed() -> None:
    fake = _FakeTime()
    sent: list[float] = []
    stats = replay_command.replay(
        _records([5_000_000_000, 5_200_000_000, 5_600_000_000]),
        {"ns/k": "ns/k"},
        lambda *_: sent.append(fake.now),
        2.0,
        clock=fake.clock,
        sleep=fake.sleep,
    )
    assert sent == pytest.approx([0.0, 0.1, 0.3])
    assert stats.messages == 3 and stats.per_key == {"ns/k": 3}


def test_fast_replay_never_waits() -> None:
    fake = _FakeTime()
    replay_command.replay(
        _records([0, 10**9, 2 * 10**9]),
        {"ns/k": "ns/k"},
        lambda *_: None,
        None,
        clock=fake.clock,
        sleep=fake.sleep,
    )
    assert fake.sleeps == []


def test_bad_file_and_bad_speed_are_exit_2(tmp_path: Path) -> None:
    garbage = tmp_path / "bad.mcap"
    garbage.write_bytes(b"not mcap")
    with pytest.raises(CliError) as err:
        replay_command.run(_parse([str(garbage), "--fast"]))
    assert err.value.status == 2 and "\n" not in err.value.message
    with pytest.raises(SystemExit):
        _parse([str(garbage), "--speed", "0"])
    with pytest.raises(SystemExit):
        _parse([str(garbage), "--speed", "2", "--fast"])


def test_replay_republishes_payloads_into_another_namespace(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _record(path)
    target = unique_namespace("replay-test")
    received: list[tuple[str, bytes, str]] = []
    done = threading.Condition()

    with open_local_hub(namespace=target) as hub:

        def on_sample(sample: zenoh.Sample) -> None:
            with done:
                received.append(
                    (str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
                )
                done.notify_all()

        subscriber = hub.session.declare_subscriber(f"{target}/**", on_sample)
        args = _parse([str(path), "--namespace", target, *hub.bus.cli_args()[:2]])
        status: list[int] = []
        replaying = threading.Thread(target=lambda: status.append(replay_command.run(args)))
        replaying.start()
        with done:
            assert done.wait_for(lambda: len(received) >= 1, timeout=5.0)
        # While the replay runs (0.4 s of odometry), a late joiner can query the map.
        replies = list(hub.session.get(f"{target}/map", timeout=2.0))
        replaying.join(timeout=5.0)
        with done:
            done.wait_for(lambda: len(received) >= 6, timeout=5.0)
        subscriber.undeclare()

    assert status == [0]
    assert [key for key, _, _ in received] == [f"{target}/map"] + [f"{target}/robot/odom"] * 5
    assert [payload for _, payload, _ in received[1:]] == [b'{"i": %d}' % i for i in range(5)]
    assert received[1][2] == "application/json;antnav.Odometry"
    assert [reply.ok.payload.to_bytes() for reply in replies if reply.ok] == [b'{"map": true}']


# --- damaged and truncated files, replayed by the command as a user runs it ---------------------


def _record_many(path: Path, namespace: str, count: int = 2_000) -> None:
    with McapRecorder(
        path, chunk_size=2_048, flush_interval_s=None, metadata={"namespace": namespace}
    ) as recorder:
        recorder.add_topic(f"{namespace}/robot/odom", "antnav.Odometry", {"type": "object"})
        for i in range(count):
            t = 10**9 + i * 10**6
            recorder.write(f"{namespace}/robot/odom", b'{"i": %d}' % i, t, t)


def _replay_cli(path: Path, namespace: str) -> tuple[subprocess.CompletedProcess[str], int]:
    """``antnav replay FILE --fast`` onto a hub of its own; the result and what arrived."""
    arrived: list[bytes] = []
    with open_local_hub(namespace=namespace) as hub:
        subscriber = hub.session.declare_subscriber(
            f"{namespace}/**", lambda sample: arrived.append(sample.payload.to_bytes())
        )
        result = subprocess.run(
            [str(ANTNAV), "replay", str(path), "--fast", *hub.bus.cli_args()[:2]],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        expected = _replayed_count(result.stdout)
        deadline = time.monotonic() + 20.0
        while len(arrived) < expected and time.monotonic() < deadline:
            time.sleep(0.05)
        subscriber.undeclare()
    return result, len(arrived)


def _replayed_count(stdout: str) -> int:
    match = re.search(r"replayed (\d+) messages", stdout)
    return int(match.group(1)) if match else -1


def test_a_damaged_file_replays_what_is_readable_with_one_error_line_and_exit_2(
    tmp_path: Path,
) -> None:
    namespace = unique_namespace("replay-damaged")
    path = tmp_path / "run.mcap"
    _record_many(path, namespace)
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    chunk = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[5]
    data = bytearray(path.read_bytes())
    for k in range(8):
        data[chunk.chunk_start_offset + chunk.chunk_length // 2 + k] ^= 0x77
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    readable = inspect_recording(bad).message_count
    assert 0 < readable < 2_000

    result, arrived = _replay_cli(bad, namespace)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith(f"antnav: error: {bad}: damaged MCAP file: chunk at byte ")
    assert f"recovered {readable} messages; replaying those" in line
    assert _replayed_count(result.stdout) == readable == arrived


@pytest.mark.parametrize("fraction", [0.25, 0.5, 0.95])
def test_a_truncated_file_replays_up_to_its_torn_tail_with_a_warning(
    tmp_path: Path, fraction: float
) -> None:
    namespace = unique_namespace("replay-cut")
    path = tmp_path / "run.mcap"
    _record_many(path, namespace)
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: int(len(data) * fraction)])
    readable = len(list(iter_recorded(cut)))
    assert readable > 0

    result, arrived = _replay_cli(cut, namespace)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    for line in result.stderr.strip().splitlines():
        assert line.startswith(f"antnav: warning: {cut}: ends inside a record"), line
    assert _replayed_count(result.stdout) == readable == arrived
