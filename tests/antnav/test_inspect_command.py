"""`antnav inspect`: the report of a finished and of an unfinished recording, and bad files."""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from antnav import inspect_command
from antnav.errors import CliError
from common.recording import RECORDER_METADATA, McapRecorder, iter_recorded

ANTNAV = Path(sys.executable).with_name("antnav")


def _run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    inspect_command.add_arguments(parser)
    return inspect_command.run(parser.parse_args(argv))


def _record(path: Path, count: int = 300) -> None:
    with McapRecorder(path, chunk_size=2_048, flush_interval_s=None) as recorder:
        recorder.add_topic("antnav/robot/odom", "antnav.Odometry", {"type": "object"})
        for i in range(count):
            recorder.write("antnav/robot/odom", b'{"i": %d}' % i, 10**9 + i * 10**7, 0)


def test_a_finished_recording_lists_channels_schemas_counts_and_span(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "run.mcap"
    _record(path)
    assert _run([str(path)]) == 0
    out = capsys.readouterr().out
    assert "300 on 1 channels, 2.990 s" in out
    assert "antnav/robot/odom  antnav.Odometry      300" in out
    assert "json/jsonschema" in out
    assert "recovered" not in out


def test_an_unfinished_recording_says_how_many_messages_were_recovered(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "run.mcap"
    _record(path)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    assert _run([str(cut), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    recovered = report["recovered_messages"]
    assert 0 < recovered < 300 and report["has_summary"] is False
    assert _run([str(cut)]) == 0
    out = capsys.readouterr().out
    assert f"recovered {recovered} messages (file has no summary: writer did not finish)" in out


def test_a_garbage_file_is_one_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "garbage.mcap"
    path.write_text("hello")
    with pytest.raises(CliError) as err:
        _run([str(path)])
    assert err.value.status == 2
    assert "not an MCAP file" in err.value.message and "\n" not in err.value.message


# --- damaged, truncated and shared files, through the command as a user runs it ----------------


def _antnav(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(ANTNAV), *args], capture_output=True, text=True, timeout=120, check=False
    )


def _chunks(path: Path) -> list[tuple[int, int]]:
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    return sorted((c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes)


def _garble_chunk(path: Path, out: Path, which: int) -> None:
    offset, length = _chunks(path)[which]
    data = bytearray(path.read_bytes())
    for k in range(offset + length // 2, offset + length // 2 + 8):
        data[k] ^= 0x3C
    out.write_bytes(bytes(data))


def test_a_damaged_chunk_is_one_error_line_exit_2_and_the_rest_is_reported(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    _record(path, count=3_000)
    bad = tmp_path / "bad.mcap"
    _garble_chunk(path, bad, len(_chunks(path)) // 2)

    text = _antnav("inspect", str(bad))
    assert text.returncode == 2, text.stderr
    assert "Traceback" not in text.stderr
    (line,) = text.stderr.strip().splitlines()
    assert line.startswith(f"antnav: error: {bad}: damaged MCAP file: chunk at byte ")
    assert "skipped 1 chunk" in line
    assert "damaged:   damaged MCAP file: chunk at byte" in text.stdout

    report = _antnav("inspect", str(bad), "--json")
    assert report.returncode == 2 and "Traceback" not in report.stderr
    data = json.loads(report.stdout)
    lost = data["damage"]["skipped_messages"]
    assert 0 < lost < 300
    assert data["message_count"] == 3_000 - lost == data["channels"][0]["message_count"]
    assert data["error"]["code"] == "damaged_recording"
    assert f"recovered {3_000 - lost} messages" in data["error"]["message"]


def test_a_file_cut_at_any_offset_is_a_warning_exit_0_and_what_it_holds(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    _record(path, count=3_000)
    data = path.read_bytes()
    previous = 0
    for fraction in (0.02, 0.3, 0.61, 0.9, 0.999):
        cut = tmp_path / f"cut-{fraction}.mcap"
        cut.write_bytes(data[: int(len(data) * fraction)])
        result = _antnav("inspect", str(cut), "--json")
        assert result.returncode == 0, result.stderr
        assert "Traceback" not in result.stderr
        report = json.loads(result.stdout)
        recovered = report["recovered_messages"]
        assert recovered == len(list(iter_recorded(cut)))
        assert previous <= recovered <= 3_000
        previous = recovered
        if report["truncated"]:
            (line,) = result.stderr.strip().splitlines()
            assert line.startswith(f"antnav: warning: {cut}: ends inside a record at byte ")
            assert line.endswith(f"recovered {recovered} messages")
    assert previous > 2_500


def test_two_writers_in_one_file_are_one_error_line_exit_2(tmp_path: Path) -> None:
    first, second = tmp_path / "a.mcap", tmp_path / "b.mcap"
    _record(first, count=3_000)
    with McapRecorder(second, chunk_size=2_048, flush_interval_s=None) as recorder:
        recorder.add_topic("antnav/robot/clock", "antnav.ClockTick", {"type": "object"})
        for i in range(3_000):
            recorder.write("antnav/robot/clock", b'{"tick": %d}' % i, 10**9 + i * 10**7, 0)
    a, b = first.read_bytes(), second.read_bytes()
    mixed = bytearray(max(len(a), len(b)))
    for start in range(0, len(mixed), 7_000):
        piece = (a if (start // 7_000) % 2 == 0 else b)[start : start + 7_000]
        mixed[start : start + len(piece)] = piece
    shared = tmp_path / "shared.mcap"
    shared.write_bytes(bytes(mixed))
    for path in (shared, tmp_path / "shared-cut.mcap"):
        if path != shared:
            path.write_bytes(bytes(mixed[: len(mixed) * 2 // 3]))  # and without a summary
        result = _antnav("inspect", str(path), "--json")
        assert result.returncode == 2, result.stderr
        assert "Traceback" not in result.stderr
        (line,) = result.stderr.strip().splitlines()
        assert line.startswith(f"antnav: error: {path}: damaged MCAP file: ")
        report = json.loads(result.stdout)
        assert report["message_count"] == len(list(iter_recorded(path))) > 0


def test_the_recorders_gap_counts_are_shown(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "run.mcap"
    with McapRecorder(path, metadata={"namespace": "antnav", "service": "recorder"}) as recorder:
        recorder.add_topic("antnav/robot/odom", "antnav.Odometry", {"type": "object"})
        recorder.write("antnav/robot/odom", b"{}", 1, 1)
        recorder.add_metadata(
            RECORDER_METADATA,
            {
                "received:antnav/robot/odom": "10",
                "dropped:antnav/robot/odom": "2",
                "missed:antnav/robot/odom": "3",
                "received:antnav/clock": "4",
                "state": "complete",
            },
        )
    assert _run([str(path)]) == 0
    out = capsys.readouterr().out
    assert "gaps:      2 dropped, 3 missed of 14 received, on 1 keys" in out
    assert re.search(r"antnav/robot/odom\s+received\s+10\s+dropped\s+2\s+missed\s+3", out)
    assert _run([str(path), "--json"]) == 0
    gaps = json.loads(capsys.readouterr().out)["gaps"]
    assert gaps["dropped"] == 2 and gaps["missed"] == 3 and gaps["received"] == 14
    assert gaps["keys"]["antnav/clock"] == {"received": 4, "dropped": 0, "missed": 0}

    unfinished = tmp_path / "unfinished.mcap"
    with McapRecorder(unfinished, metadata={"service": "recorder"}) as recorder:
        recorder.add_topic("antnav/robot/odom", "antnav.Odometry", {"type": "object"})
    assert _run([str(unfinished)]) == 0
    assert "gaps:      not counted" in capsys.readouterr().out
