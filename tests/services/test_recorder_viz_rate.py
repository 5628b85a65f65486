"""The recorder draws a streaming key at display rate and records every message.

:attr:`services.recorder.viz_bridge.VizOptions.max_rate_hz`: a flood on one key is drawn
``max_rate_hz`` times a second of log time, a 10 Hz control loop with jitter is drawn
whole, the map and global paths are never thinned, and every bus message is in the file.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from common.messages import GlobalPath, Odometry, Time, encode
from common.recording import McapRecorder, inspect_recording
from common.topics import Topics
from services.recorder.core import RecorderCore
from services.recorder.viz_bridge import VizOptions

TOPICS = Topics("vizrate", "robot")
REPO = Path(__file__).resolve().parents[2]
MS = 1_000_000


def _odom(i: int) -> bytes:
    return encode(
        Odometry(stamp=Time(sec=0, nsec=i), tick=i, x=0.1, y=0.2, theta=0.0, v=0.0, w=0.0)
    )


def _record(tmp_path: Path, rate_hz: float, times_ns: list[int], key: str) -> dict[str, int]:
    path = tmp_path / f"rate-{rate_hz}.mcap"
    recorder = McapRecorder(path)
    core = RecorderCore(recorder, TOPICS, viz=VizOptions(max_rate_hz=rate_hz))
    for i, t in enumerate(times_ns):
        assert core.on_sample(key, _odom(i), receive_ns=t)
    recorder.close()
    counts = inspect_recording(path).counts()
    assert counts[key] == len(times_ns)  # every bus message recorded
    return {**counts, "viz_thinned": core.counters().get("viz_thinned", 0)}


def test_a_flood_on_one_key_is_drawn_at_the_rate_and_recorded_whole(tmp_path: Path) -> None:
    flood = [10**12 + i * MS for i in range(1_000)]  # 1 kHz for one second
    counts = _record(tmp_path, 20.0, flood, TOPICS.odom)
    assert counts["/viz/tf"] == 20  # t = 0, 50, ..., 950 ms
    assert counts["viz_thinned"] == 980
    every = _record(tmp_path, 0.0, flood, TOPICS.odom)
    assert every["/viz/tf"] == 1_000 and every["viz_thinned"] == 0


def test_each_key_is_thinned_on_its_own_and_a_10_hz_loop_with_jitter_is_drawn_whole(
    tmp_path: Path,
) -> None:
    jittered = [10**12 + i * 100 * MS + (7 * MS if i % 2 else -7 * MS) for i in range(50)]
    assert _record(tmp_path, 20.0, jittered, TOPICS.odom)["/viz/tf"] == 50
    path = tmp_path / "two.mcap"
    recorder = McapRecorder(path)
    core = RecorderCore(recorder, TOPICS, viz=VizOptions(max_rate_hz=20.0))
    other = Topics("vizrate", "other").odom
    for i in range(100):  # two robots at 1 kHz for 0.1 s, interleaved: 2 drawings each
        core.on_sample(TOPICS.odom, _odom(i), receive_ns=10**12 + i * MS)
        core.on_sample(other, _odom(i), receive_ns=10**12 + i * MS)
    recorder.close()
    assert inspect_recording(path).counts()["/viz/tf"] == 2 * 2  # t = 0 and 50 ms, each


def test_global_paths_are_never_thinned(tmp_path: Path) -> None:
    path = tmp_path / "paths.mcap"
    recorder = McapRecorder(path)
    core = RecorderCore(recorder, TOPICS, viz=VizOptions(max_rate_hz=1.0))
    for i in range(5):  # five revisions within 5 ms, at 1 Hz
        cells = [(0, 0), (0, 1)]
        msg = GlobalPath(stamp=Time(sec=0, nsec=i), revision=i, path=cells, pruned_path=cells)
        core.on_sample(TOPICS.global_path, encode(msg), receive_ns=10**12 + i * MS)
    recorder.close()
    assert inspect_recording(path).counts()[TOPICS.global_path] == 5
    assert core.counters().get("viz_thinned", 0) == 0


@pytest.mark.parametrize("value", ["-1", "nan", "fast"])
def test_a_bad_viz_rate_is_refused_in_one_line(tmp_path: Path, value: str) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "services.recorder", "--output", str(tmp_path / "x.mcap"),
         "--viz-rate", value],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    assert "--viz-rate" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "x.mcap").exists()


def test_garbage_on_a_key_does_not_take_the_real_messages_drawing(tmp_path: Path) -> None:
    path = tmp_path / "garbage.mcap"
    recorder = McapRecorder(path)
    core = RecorderCore(recorder, TOPICS, viz=VizOptions(max_rate_hz=20.0))
    for i in range(10):  # garbage a microsecond before each real message, 10 Hz
        t = 10**12 + i * 100 * MS
        core.on_sample(TOPICS.odom, b'{"not": "odometry"}', receive_ns=t)
        core.on_sample(TOPICS.odom, _odom(i), receive_ns=t + 1_000)
    recorder.close()
    assert inspect_recording(path).counts()["/viz/tf"] == 10
    assert core.counters()[f"viz_failed:{TOPICS.odom}"] == 10
