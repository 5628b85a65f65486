"""MCAP recording: byte-exact round trips, bounded loss after SIGKILL, torn and garbage files."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from common.recording import (
    LOSS_BOUND_S,
    MCAP_MAGIC,
    RECORDER_METADATA,
    McapRecorder,
    RecordingBusyError,
    RecordingDamage,
    RecordingError,
    RecordingWriteError,
    inspect_recording,
    is_being_written,
    iter_recorded,
    recorder_counts,
)
from tests.tmpfs import DiskThatFills

REPO = Path(__file__).resolve().parents[2]

ODOM_SCHEMA = {
    "type": "object",
    "properties": {"seq": {"type": "integer"}, "x": {"type": "number"}},
    "required": ["seq", "x"],
}
MAP_SCHEMA = {"type": "object", "properties": {"rows": {"type": "integer"}}}


def _odom_payload(seq: int) -> bytes:
    # Deliberately odd spacing and key order: the file must keep the wire bytes as they are.
    return b'{"x": %.3f,"seq":%d }' % (seq * 0.1, seq)


def _write_sample(path: Path, count: int = 500, **recorder_options: object) -> None:
    with McapRecorder(path, **recorder_options) as recorder:  # type: ignore[arg-type]
        recorder.add_topic("antnav/r1/odom", "antnav.Odometry", ODOM_SCHEMA)
        recorder.add_topic("antnav/map", "antnav.OccupancyGridMsg", MAP_SCHEMA)
        recorder.write("antnav/map", b'{"rows":3}', 1_000, 900)
        for seq in range(count):
            recorder.write("antnav/r1/odom", _odom_payload(seq), 2_000 + seq, 1_500 + seq)


def test_round_trip_with_the_mcap_reader_keeps_channels_schemas_and_bytes(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _write_sample(path)
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == 501
        topics = {channel.topic: channel for channel in summary.channels.values()}
        assert set(topics) == {"antnav/r1/odom", "antnav/map"}
        for channel in topics.values():
            assert channel.message_encoding == "json"
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "jsonschema"
        odom_schema = summary.schemas[topics["antnav/r1/odom"].schema_id]
        assert odom_schema.name == "antnav.Odometry"
        assert json.loads(odom_schema.data) == ODOM_SCHEMA
        messages = [
            (channel.topic, message)
            for _, channel, message in reader.iter_messages(log_time_order=True)
        ]
    assert messages[0][0] == "antnav/map"
    assert messages[0][1].data == b'{"rows":3}'
    assert messages[0][1].publish_time == 900
    odom = [message for topic, message in messages if topic == "antnav/r1/odom"]
    assert [m.data for m in odom] == [_odom_payload(seq) for seq in range(500)]
    assert [m.log_time for m in odom] == [2_000 + seq for seq in range(500)]
    assert [m.publish_time for m in odom] == [1_500 + seq for seq in range(500)]


def test_inspect_reports_counts_times_and_a_summary(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _write_sample(path)
    summary = inspect_recording(path)
    assert summary.has_summary and summary.has_footer and not summary.truncated
    assert summary.counts() == {"antnav/r1/odom": 500, "antnav/map": 1}
    odom = summary.channel("antnav/r1/odom")
    assert odom.schema_name == "antnav.Odometry"
    assert odom.schema_encoding == "jsonschema" and odom.message_encoding == "json"
    assert (odom.first_log_time_ns, odom.last_log_time_ns) == (2_000, 2_499)
    assert (summary.start_time_ns, summary.end_time_ns) == (1_000, 2_499)
    assert summary.recovered_messages is None


def test_iter_recorded_yields_keys_schema_names_and_exact_payloads(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _write_sample(path, count=20)
    records = list(iter_recorded(path))
    assert len(records) == 21
    assert records[0] == ("antnav/map", "antnav.OccupancyGridMsg", b'{"rows":3}', 1_000, 900)
    only_odom = list(iter_recorded(path, topics=["antnav/r1/odom"]))
    assert [r.payload for r in only_odom] == [_odom_payload(seq) for seq in range(20)]


def test_add_topic_is_idempotent_and_refuses_a_second_schema(tmp_path: Path) -> None:
    with McapRecorder(tmp_path / "run.mcap") as recorder:
        first = recorder.add_topic("antnav/a", "antnav.A", {"type": "object"})
        assert recorder.add_topic("antnav/a", "antnav.A", {"type": "object"}) == first
        with pytest.raises(ValueError, match="already recorded"):
            recorder.add_topic("antnav/a", "antnav.B", {"type": "object"})
        with pytest.raises(KeyError):
            recorder.write("antnav/unregistered", b"{}", 1, 1)


def test_a_topic_without_messages_is_still_listed(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with McapRecorder(path) as recorder:
        recorder.add_topic("antnav/quiet", "antnav.Quiet", {"type": "object"})
    summary = inspect_recording(path)
    assert summary.counts() == {"antnav/quiet": 0}
    assert summary.duration_s == 0.0


_KILLED_WRITER = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {repo!r})
    from common.recording import McapRecorder
    recorder = McapRecorder({path!r})
    recorder.add_topic("antnav/r1/odom", "antnav.Odometry", {{"type": "object"}})
    seq = 0
    while True:
        now = time.time_ns()
        recorder.write("antnav/r1/odom", b'{{"seq":%d}}' % seq, now, now)
        print(seq, now, flush=True)
        seq += 1
        time.sleep(0.002)
    """
)


def test_a_sigkilled_writer_loses_at_most_its_last_half_second(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    script = _KILLED_WRITER.format(repo=str(REPO), path=str(path))
    child = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert child.stdout is not None
        first = child.stdout.readline()
        assert first, child.stderr.read() if child.stderr else "writer died"
        time.sleep(1.3)  # several flush periods, ending at an arbitrary phase
        kill_ns = time.time_ns()
        os.kill(child.pid, signal.SIGKILL)
        rest = child.stdout.read()
    finally:
        child.kill()
        child.wait()
    lines = [line.split() for line in [first, *rest.splitlines()]]
    written = [(int(seq), int(ns)) for seq, ns in (p for p in lines if len(p) == 2)]  # whole lines
    assert len(written) > 100

    summary = inspect_recording(path)
    assert not summary.has_summary and not summary.has_footer
    recovered = list(iter_recorded(path))
    assert summary.recovered_messages == len(recovered) > 0
    # What survived is exactly the first messages written (seq 0, 1, ...), byte for byte
    # (the message of a line the kill cut may be among them).
    assert [seq for seq, _ in written] == list(range(len(written)))
    assert [r.payload for r in recovered] == [b'{"seq":%d}' % k for k in range(len(recovered))]
    lost = written[len(recovered) :]
    oldest_lost_age_s = (kill_ns - lost[0][1]) / 1e9 if lost else 0.0
    assert oldest_lost_age_s <= LOSS_BOUND_S, f"lost messages up to {oldest_lost_age_s:.3f} s old"


def test_a_file_cut_anywhere_reads_up_to_its_last_whole_chunk(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _write_sample(path, count=2_000, chunk_size=4_096, flush_interval_s=None)
    data = path.read_bytes()
    total = inspect_recording(path).message_count
    previous = 0
    for fraction in (0.1, 0.3, 0.5, 0.7, 0.9):
        cut = tmp_path / f"cut-{fraction}.mcap"
        cut.write_bytes(data[: int(len(data) * fraction)])
        summary = inspect_recording(cut)
        assert not summary.has_summary
        assert summary.recovered_messages is not None
        assert previous <= summary.recovered_messages <= total
        previous = summary.recovered_messages
        records = list(iter_recorded(cut))
        assert len(records) == summary.recovered_messages
        odom = [r.payload for r in records if r.key == "antnav/r1/odom"]
        assert odom == [_odom_payload(seq) for seq in range(len(odom))]
    assert previous > 0


def test_a_file_cut_inside_the_header_has_no_messages(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _write_sample(path, count=5)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:12])
    summary = inspect_recording(cut)
    assert summary.truncated and summary.recovered_messages == 0
    assert list(iter_recorded(cut)) == []


@pytest.mark.parametrize(
    ("content", "reason"),
    [
        (b"", "empty"),
        (b"this is not an mcap file at all", "not an MCAP file"),
        (b"\x89PNG\r\n\x1a\n" + bytes(64), "not an MCAP file"),
    ],
)
def test_a_non_mcap_file_is_a_clear_error(tmp_path: Path, content: bytes, reason: str) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    with pytest.raises(RecordingError, match=reason):
        inspect_recording(path)
    with pytest.raises(RecordingError, match=reason):
        list(iter_recorded(path))


def test_a_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="cannot read"):
        inspect_recording(tmp_path / "absent.mcap")


def test_writes_after_close_are_refused(tmp_path: Path) -> None:
    recorder = McapRecorder(tmp_path / "run.mcap")
    recorder.add_topic("antnav/a", "antnav.A", {"type": "object"})
    recorder.close()
    recorder.close()  # idempotent
    with pytest.raises(RecordingError, match="closed"):
        recorder.write("antnav/a", b"{}", 1, 1)


def test_without_writer_flush_the_recorder_writes_unchunked_and_still_reads_back(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """mcap < 1.6 has no Writer.flush: the recorder then writes every record straight out."""
    from mcap.writer import Writer

    monkeypatch.delattr(Writer, "flush")
    path = tmp_path / "unchunked.mcap"
    _write_sample(path, count=50)
    summary = inspect_recording(path)
    assert summary.has_summary and summary.chunk_count == 0
    assert summary.counts() == {"antnav/r1/odom": 50, "antnav/map": 1}
    odom = summary.channel("antnav/r1/odom")
    assert (odom.first_log_time_ns, odom.last_log_time_ns) == (2_000, 2_049)
    assert [r.payload for r in iter_recorded(path, ["antnav/r1/odom"])] == [
        _odom_payload(seq) for seq in range(50)
    ]


def test_metadata_is_read_back_with_or_without_a_summary(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with McapRecorder(path, metadata={"namespace": "lab/run7"}) as recorder:
        recorder.add_topic("lab/run7/map", "antnav.Map", MAP_SCHEMA)
        recorder.write("lab/run7/map", b"{}", 1, 1)
    assert inspect_recording(path).metadata == {"antnav": {"namespace": "lab/run7"}}
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:-40])
    assert inspect_recording(cut).metadata == {"antnav": {"namespace": "lab/run7"}}


# --- one writer per file ------------------------------------------------------------------


def test_a_second_writer_of_a_locked_file_is_refused_and_leaves_it_untouched(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    first = McapRecorder(path, flush_interval_s=None)
    first.add_topic("antnav/a", "antnav.A", {"type": "object"})
    first.write("antnav/a", b"{}", 1, 1)
    first.flush()
    before = path.read_bytes()
    with pytest.raises(RecordingBusyError, match="another process is writing it") as err:
        McapRecorder(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    assert path.read_bytes() == before  # not truncated by the refused writer
    assert is_being_written(path)
    first.close()
    assert not is_being_written(path)
    assert inspect_recording(path).counts() == {"antnav/a": 1}
    McapRecorder(path).close()  # once closed, the file can be written again


def test_a_locked_file_is_refused_across_processes(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            f"import sys; sys.path.insert(0, {str(REPO)!r})\n"
            "from common.recording import McapRecorder\n"
            f"r = McapRecorder({str(path)!r}, flush_interval_s=None)\n"
            "r.add_topic('antnav/a', 'antnav.A', {'type': 'object'})\n"
            "print('locked', flush=True)\nsys.stdin.read()\nr.close()\n",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        with pytest.raises(RecordingBusyError, match="another process is writing it"):
            McapRecorder(path)
    finally:
        holder.communicate("", timeout=20)
    assert inspect_recording(path).has_summary


def test_create_new_refuses_an_existing_file(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    path.write_bytes(b"keep me")
    with pytest.raises(RecordingBusyError, match="exists"):
        McapRecorder(path, create_new=True)
    assert path.read_bytes() == b"keep me"


# --- disk full -------------------------------------------------------------------------------


def test_a_full_disk_ends_the_recording_with_one_line_and_the_file_reads_up_to_there(
    tmp_path: Path,
) -> None:
    path = tmp_path / "full.mcap"
    recorder = McapRecorder(
        path, stream=DiskThatFills(path, 20_000), chunk_size=1_024, flush_interval_s=None
    )
    recorder.add_topic("antnav/r1/odom", "antnav.Odometry", ODOM_SCHEMA)
    written = 0
    with pytest.raises(RecordingWriteError) as failed:
        for seq in range(100_000):
            recorder.write("antnav/r1/odom", _odom_payload(seq), 10**9 + seq * 10**7, 0)
            written += 1
            if seq % 20 == 19:
                recorder.flush()
    error = failed.value
    message = str(error)
    assert "\n" not in message and str(path) in message
    assert "No space left on device (ENOSPC)" in message
    assert f"kept at least {error.kept_messages} messages" in message
    assert 0 < error.kept_messages <= written
    assert recorder.failure is error
    with pytest.raises(RecordingWriteError):  # nothing more is written
        recorder.write("antnav/r1/odom", b"{}", 1, 1)
    with pytest.raises(RecordingWriteError):
        recorder.close()
    assert recorder.closed

    summary = inspect_recording(path)
    assert not summary.has_summary and not summary.damaged
    # the failing write's own chunk may have reached the disk whole (its index did not)
    assert error.kept_messages <= summary.message_count <= written + 1
    odom = [r.payload for r in iter_recorded(path)]
    assert odom == [_odom_payload(seq) for seq in range(len(odom))]


# --- damaged and truncated files -------------------------------------------------------------


def _chunk_offsets(path: Path) -> list[tuple[int, int]]:
    """(offset, length) of each chunk, from the file's own chunk index."""
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    return sorted((c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes)


def _damage_chunk(path: Path, out: Path, which: int) -> tuple[int, int]:
    """``out``: ``path`` with bytes inside the compressed data of chunk ``which`` garbled."""
    offset, length = _chunk_offsets(path)[which]
    data = bytearray(path.read_bytes())
    middle = offset + length // 2
    for k in range(8):
        data[middle + k] ^= 0xA5
    out.write_bytes(bytes(data))
    return offset, length


def test_a_damaged_chunk_is_skipped_counted_and_the_rest_read_in_order(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _write_sample(path, count=2_000, chunk_size=4_096, flush_interval_s=None)
    chunks = _chunk_offsets(path)
    bad = tmp_path / "bad.mcap"
    offset, _ = _damage_chunk(path, bad, len(chunks) // 2)

    summary = inspect_recording(bad)
    assert summary.has_summary and summary.damaged and not summary.truncated
    damage = summary.damage
    assert damage.skipped_chunks == 1 and not damage.unknown_loss
    assert f"chunk at byte {offset}" in damage.problems[0]
    assert summary.message_count == 2_001 - damage.skipped_messages
    assert 0 < damage.skipped_messages < 200
    line = summary.problem()
    assert line is not None and "\n" not in line and str(bad) in line
    assert f"recovered {summary.message_count} messages" in line

    found = RecordingDamage()
    records = list(iter_recorded(bad, damage=found))
    assert len(records) == summary.message_count
    assert found.skipped_chunks == 1 and found.skipped_messages == damage.skipped_messages
    odom = [json.loads(r.payload)["seq"] for r in records if r.key == "antnav/r1/odom"]
    assert odom == sorted(odom) and len(set(odom)) == len(odom)
    lost = set(range(2_000)) - set(odom)
    assert len(lost) == damage.skipped_messages and max(lost) - min(lost) < len(lost)


def test_a_damaged_chunk_in_an_unfinished_file_is_skipped_and_the_scan_goes_on(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    _write_sample(path, count=2_000, chunk_size=4_096, flush_interval_s=None)
    bad = tmp_path / "bad.mcap"
    _damage_chunk(path, bad, 3)
    cut = tmp_path / "bad-cut.mcap"
    cut.write_bytes(bad.read_bytes()[: bad.stat().st_size * 3 // 4])
    summary = inspect_recording(cut)
    assert not summary.has_summary and summary.damaged and summary.truncated
    assert summary.damage.skipped_chunks == 1
    assert summary.recovered_messages == summary.message_count == len(list(iter_recorded(cut)))
    odom = [json.loads(r.payload)["seq"] for r in iter_recorded(cut) if r.key == "antnav/r1/odom"]
    assert odom[-1] > 1_000  # well past the damaged chunk


@pytest.mark.parametrize("fraction", [0.05, 0.25, 0.5, 0.75, 0.95, 0.999])
def test_a_truncated_file_is_a_torn_tail_not_damage(tmp_path: Path, fraction: float) -> None:
    path = tmp_path / "run.mcap"
    _write_sample(path, count=2_000, chunk_size=4_096, flush_interval_s=None)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    summary = inspect_recording(cut)
    assert not summary.damaged, summary.damage
    line = summary.problem()
    if summary.truncated:
        assert line is not None and "ends inside a record" in line and str(cut) in line
    records = list(iter_recorded(cut))
    assert len(records) == summary.message_count
    odom = [r.payload for r in records if r.key == "antnav/r1/odom"]
    assert odom == [_odom_payload(seq) for seq in range(len(odom))]


def _interleave(first: bytes, second: bytes, block: int) -> bytes:
    """Two writers of one file, each overwriting the other's blocks: what two recorders
    that both opened the same path (without a lock) left."""
    mixed = bytearray(max(len(first), len(second)))
    for start in range(0, len(mixed), block):
        source = first if (start // block) % 2 == 0 else second
        piece = source[start : start + block]
        mixed[start : start + len(piece)] = piece
    return bytes(mixed)


def test_two_writers_interleaved_in_one_file_recover_their_whole_chunks(tmp_path: Path) -> None:
    first, second = tmp_path / "a.mcap", tmp_path / "b.mcap"
    _write_sample(first, count=2_000, chunk_size=2_048, flush_interval_s=None)
    with McapRecorder(second, chunk_size=2_048, flush_interval_s=None) as recorder:
        recorder.add_topic("antnav/r2/odom", "antnav.Odometry", ODOM_SCHEMA)
        for seq in range(2_000):
            recorder.write("antnav/r2/odom", _odom_payload(10_000 + seq), 5_000 + seq, 5_000)
    mixed = tmp_path / "mixed.mcap"
    mixed.write_bytes(_interleave(first.read_bytes(), second.read_bytes(), 9_000))
    summary = inspect_recording(mixed)
    assert summary.damaged
    assert 0 < summary.message_count < 2 * 2_001  # the chunks the summary indexes, if whole
    line = summary.problem()
    assert line is not None and "\n" not in line and "damaged MCAP file" in line
    assert len(list(iter_recorded(mixed))) == summary.message_count
    # Without a summary (both writers were killed), the scan finds both writers' chunks.
    cut = tmp_path / "mixed-cut.mcap"
    cut.write_bytes(mixed.read_bytes()[: mixed.stat().st_size * 4 // 5])
    summary = inspect_recording(cut)
    assert summary.damaged and not summary.has_summary
    records = list(iter_recorded(cut))
    assert len(records) == summary.message_count
    seqs = [json.loads(r.payload)["seq"] for r in records if b"seq" in r.payload]
    assert any(seq < 10_000 for seq in seqs) and any(seq >= 10_000 for seq in seqs)


def test_a_damaged_header_and_garbage_after_the_magic_are_damage_not_errors(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    _write_sample(path, count=500, chunk_size=2_048, flush_interval_s=None)
    data = bytearray(path.read_bytes())
    data[8:40] = bytes(32)  # the header record zeroed
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    summary = inspect_recording(bad)
    assert summary.message_count == 501 and not summary.damaged  # the summary is intact
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(MCAP_MAGIC + random.Random(7).randbytes(5_000))
    summary = inspect_recording(garbage)
    assert summary.message_count == 0 and summary.damaged
    assert list(iter_recorded(garbage)) == []


def test_recorder_counts_are_read_from_the_metadata(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with McapRecorder(path) as recorder:
        recorder.add_topic("antnav/a", "antnav.A", {"type": "object"})
        recorder.add_metadata(
            RECORDER_METADATA,
            {"received:antnav/a": "7", "dropped:antnav/a": "1", "missed:antnav/a": "2", "x": "y"},
        )
    counts = recorder_counts(inspect_recording(path))
    assert counts == {"antnav/a": {"received": 7, "dropped": 1, "missed": 2}}


def test_a_payload_that_compresses_a_thousandfold_is_no_damage(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    huge = b'{"path": [' + b"[0,0]," * 1_000_000 + b"[0,1]]}"
    with McapRecorder(path) as recorder:
        recorder.add_topic("antnav/r1/global_path", "antnav.GlobalPath", {"type": "object"})
        recorder.write("antnav/r1/global_path", huge, 1, 1)
    summary = inspect_recording(path)
    assert not summary.damaged and summary.message_count == 1
    assert [r.payload for r in iter_recorded(path)] == [huge]
