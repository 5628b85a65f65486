"""The recorder's intake and writer thread, without a network: what it keeps, drops and
misses, and how it ends on a write error."""

from __future__ import annotations

import threading
from pathlib import Path
from types import SimpleNamespace

from common.messages import Odometry, Time, encode
from common.recording import (
    RECORDER_METADATA,
    McapRecorder,
    RecordingWriteError,
    inspect_recording,
    iter_recorded,
    recorder_counts,
)
from common.topics import Topics
from services.recorder.core import (
    MAX_COUNTER_NAME,
    QueuedSample,
    RecorderCore,
    RecorderPipeline,
    SampleQueue,
    SampleSource,
    SequenceGaps,
    sample_source,
    schema_of_encoding,
)
from tests.tmpfs import DiskThatFills

TOPICS = Topics("antnav")
ODOM_ENCODING = "application/json;antnav.Odometry"
WAIT_S = 30.0


def _odom(i: int) -> bytes:
    return encode(
        Odometry(stamp=Time(sec=1, nsec=i), tick=i, x=0.1, y=0.5, theta=0.0, v=0.3, w=0.0)
    )


def _source(sn: int, eid: int = 7, zid: str = "a1b2") -> SampleSource:
    return SampleSource(zid, eid, sn)


def test_a_jump_in_sequence_numbers_is_a_gap_a_restart_is_not() -> None:
    gaps = SequenceGaps()
    key = TOPICS.odom
    assert [gaps.observe(key, _source(sn)) for sn in (0, 1, 2)] == [0, 0, 0]
    assert gaps.observe(key, _source(6)) == 3  # 3, 4, 5 never came
    assert gaps.observe(key, _source(0)) == 0  # the publisher started again
    assert gaps.observe(key, _source(1)) == 0
    assert gaps.observe(key, _source(40, eid=8)) == 0  # another publisher: a stream of its own
    assert gaps.observe(key, _source(42, eid=8)) == 1
    assert gaps.observe(TOPICS.clock, _source(9)) == 0  # another key: a stream of its own
    assert gaps.observe(key, _source(1)) == 0  # a duplicate is no gap


def test_source_info_is_read_from_zenoh_shaped_objects_and_may_be_absent() -> None:
    info = SimpleNamespace(source_id=SimpleNamespace(zid="ff00", eid=3), source_sn=12)
    assert sample_source(info) == SampleSource("ff00", 3, 12)
    assert sample_source(None) is None
    assert sample_source(SimpleNamespace(source_id=None, source_sn=1)) is None
    assert schema_of_encoding(ODOM_ENCODING) == "antnav.Odometry"
    assert schema_of_encoding("application/json") is None
    assert schema_of_encoding(None) is None


def test_the_queue_counts_what_it_receives_drops_and_misses() -> None:
    queue = SampleQueue(max_messages=3, max_bytes=1_000)
    key = TOPICS.odom
    taken = [queue.offer(key, b"{}", i, ODOM_ENCODING, _source(sn)) for i, sn in enumerate([0, 1])]
    taken.append(queue.offer(key, b"{}", 2, ODOM_ENCODING, _source(5)))  # 2, 3, 4 missed
    taken.append(queue.offer(key, b"{}", 3, ODOM_ENCODING, _source(6)))  # full: dropped
    taken.append(queue.offer(key, b"{}", 4, ODOM_ENCODING, None))  # no source info: no check
    assert taken == [True, True, True, False, False]
    assert queue.counters() == {
        f"received:{key}": 5,
        f"dropped:{key}": 2,
        f"missed:{key}": 3,
        "queue_peak": 3,
    }
    assert [s.receive_ns for s in queue.take(0.0)] == [0, 1, 2]
    # A payload larger than the byte bound still goes into an empty queue ...
    assert queue.offer(key, b"x" * 5_000, 5)
    # ... but nothing joins it beyond the bound.
    assert not queue.offer(key, b"{}", 6)
    queue.close()
    assert not queue.offer(key, b"{}", 7)  # closed: counted as dropped
    assert queue.dropped[key] == 4


def test_the_writer_writes_everything_queued_in_order_and_drains_on_stop(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    recorder = McapRecorder(path)
    core = RecorderCore(recorder, TOPICS, draw=False)
    queue = SampleQueue()
    pipeline = RecorderPipeline(core, queue)
    pipeline.start()
    count = 3_000
    for i in range(count):
        sn = i if i < 1_000 else i + 5  # five lost on the way, after the first 1000
        queue.offer(TOPICS.odom, _odom(i), 10**9 + i, ODOM_ENCODING, _source(sn))
    assert pipeline.stop(WAIT_S)  # returns once everything queued is written
    counters = pipeline.counters()
    assert counters[f"recorded:{TOPICS.odom}"] == count
    assert counters[f"received:{TOPICS.odom}"] == count
    assert counters[f"missed:{TOPICS.odom}"] == 5
    assert counters["errors"] == 0 and "write_failed" not in counters
    recorder.add_metadata(RECORDER_METADATA, pipeline.metadata())
    recorder.close()

    summary = inspect_recording(path)
    assert summary.counts() == {TOPICS.odom: count}
    assert [r.payload for r in iter_recorded(path)] == [_odom(i) for i in range(count)]
    assert summary.metadata[RECORDER_METADATA]["state"] == "complete"
    assert recorder_counts(summary) == {
        TOPICS.odom: {"received": count, "missed": 5, "recorded": count}
    }


def test_a_write_error_ends_the_writing_once_and_later_samples_count_as_dropped(
    tmp_path: Path,
) -> None:
    path = tmp_path / "full.mcap"
    recorder = McapRecorder(
        path, stream=DiskThatFills(path, 30_000), chunk_size=2_048, flush_interval_s=0.05
    )
    core = RecorderCore(recorder, TOPICS, draw=False)
    queue = SampleQueue()
    failures: list[RecordingWriteError] = []
    failed = threading.Event()
    pipeline = RecorderPipeline(
        core, queue, on_failure=lambda err: (failures.append(err), failed.set())
    )
    pipeline.start()
    i = 0
    while not failed.is_set() and i < 100_000:
        queue.offer(TOPICS.odom, _odom(i), 10**9 + i * 10**6, ODOM_ENCODING, _source(i))
        i += 1
        if i % 100 == 0:
            failed.wait(0.01)
    assert failed.wait(WAIT_S)
    assert len(failures) == 1 and pipeline.write_failure is failures[0]
    assert "No space left on device (ENOSPC)" in str(failures[0])
    assert not queue.offer(TOPICS.odom, _odom(i), 1, ODOM_ENCODING, _source(i))
    assert pipeline.stop(WAIT_S)
    counters = pipeline.counters()
    assert counters["write_failed"] == 1
    assert counters["kept_messages"] == failures[0].kept_messages
    assert counters[f"dropped:{TOPICS.odom}"] >= 1
    assert (
        counters[f"recorded:{TOPICS.odom}"] + counters[f"dropped:{TOPICS.odom}"]
        == counters[f"received:{TOPICS.odom}"]
    )
    assert pipeline.metadata()["state"] == "failed"


def test_one_sample_that_fails_is_counted_and_the_next_is_written(tmp_path: Path) -> None:
    class Fussy(RecorderCore):
        def on_sample(self, key: str, payload: bytes, **kwargs: object) -> bool:
            if payload == b"boom":
                raise RuntimeError("a sample this core cannot take")
            return super().on_sample(key, payload, **kwargs)  # type: ignore[arg-type]

    with McapRecorder(tmp_path / "run.mcap") as recorder:
        pipeline = RecorderPipeline(Fussy(recorder, TOPICS, draw=False), SampleQueue())
        pipeline.start()
        pipeline.queue.offer(TOPICS.odom, b"boom", 1, ODOM_ENCODING)
        pipeline.queue.offer(TOPICS.odom, _odom(1), 2, ODOM_ENCODING)
        assert pipeline.stop(WAIT_S)
        counters = pipeline.counters()
    assert counters["errors"] == 1 and counters[f"recorded:{TOPICS.odom}"] == 1


def test_counter_names_too_long_for_a_status_stay_in_the_metadata(tmp_path: Path) -> None:
    long_key = "antnav/" + "k" * 300
    with McapRecorder(tmp_path / "run.mcap") as recorder:
        pipeline = RecorderPipeline(RecorderCore(recorder, TOPICS, draw=False), SampleQueue())
        pipeline.start()
        pipeline.queue.offer(long_key, b'{"a": 1}', 1)
        assert pipeline.stop(WAIT_S)
        assert all(len(name) <= MAX_COUNTER_NAME for name in pipeline.counters())
        assert pipeline.metadata()[f"received:{long_key}"] == "1"


def test_the_writer_is_woken_by_a_batch_or_the_close_not_by_each_sample() -> None:
    queue = SampleQueue(wake_at=4)
    taken: list[list[QueuedSample]] = []
    # its own timeout far beyond the joins below: only a wake-up ends it in time
    waiter = threading.Thread(target=lambda: taken.append(queue.take(10 * WAIT_S)), daemon=True)
    waiter.start()
    for i in range(3):
        queue.offer(TOPICS.odom, _odom(i), i, ODOM_ENCODING)
    waiter.join(0.3)
    assert waiter.is_alive()  # three of four: it sleeps on (its timeout is WAIT_S)
    queue.offer(TOPICS.odom, _odom(3), 3, ODOM_ENCODING)
    waiter.join(WAIT_S)
    assert not waiter.is_alive() and [s.receive_ns for s in taken[0]] == [0, 1, 2, 3]
    closer = threading.Thread(target=lambda: taken.append(queue.take(10 * WAIT_S)), daemon=True)
    closer.start()
    queue.close()
    closer.join(WAIT_S)
    assert not closer.is_alive() and taken[1] == []


def test_large_samples_wake_the_writer_before_the_batch_is_full() -> None:
    queue = SampleQueue(max_bytes=1_000, wake_at=100)
    taken: list[list[QueuedSample]] = []
    # its own timeout far beyond the joins below: only a wake-up ends it in time
    waiter = threading.Thread(target=lambda: taken.append(queue.take(10 * WAIT_S)), daemon=True)
    waiter.start()
    queue.offer(TOPICS.odom, b"x" * 400, 0, ODOM_ENCODING)
    waiter.join(0.3)
    assert waiter.is_alive()  # 400 of 1000 bytes, 1 of 100 samples: it sleeps on
    queue.offer(TOPICS.odom, b"x" * 200, 1, ODOM_ENCODING)  # 600 bytes: past half
    waiter.join(WAIT_S)
    assert not waiter.is_alive() and [s.receive_ns for s in taken[0]] == [0, 1]
