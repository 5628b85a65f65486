"""`antnav experiment fleet`: a tiny run for real (table, JSON, figure), bad arguments, and
the summary and table on records made by hand."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import msgspec
import pytest

from antnav.claims.report import Machine
from antnav.fleet_experiment import DEFAULT_MAP, mode_config, robot_counts
from antnav.fleet_report import (
    HEADER,
    FleetReport,
    FleetRunRecord,
    RealtimeFigures,
    format_fleet_table,
    summarise,
)
from sim.random_fleet import WAREHOUSE_MAP

REPO = Path(__file__).resolve().parents[2]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
RUN_FIELDS = {
    "robots", "seed", "mode", "scenario", "success", "reached", "reached_fraction",
    "robot_collisions", "obstacle_collisions", "makespan_s", "mean_time_to_goal_s", "ticks",
    "wall_s", "wall_ms_per_tick", "failures",
}  # fmt: skip
SUMMARY_FIELDS = {
    "robots", "mode", "runs", "successes", "reached_fraction", "robot_collisions",
    "obstacle_collisions", "makespan_s", "mean_time_to_goal_s", "wall_ms_per_tick",
}  # fmt: skip


def antnav(*args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "antnav.cli", *args],
        cwd=REPO, capture_output=True, text=True, timeout=timeout, check=False,
    )  # fmt: skip


def test_one_and_two_robots_on_the_warehouse_in_both_modes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = antnav(
        "experiment", "fleet", "--robots", "2,1", "--seeds", "1", "--out", str(out),
        "--no-progress", "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    report = json.loads(proc.stdout)
    assert report == json.loads((out / "fleet.json").read_text())
    assert report["command"] == "antnav experiment fleet --robots 1,2 --seeds 1"
    assert report["map"] == WAREHOUSE_MAP and report["clock"] == "lockstep"
    assert report["robots"] == [1, 2] and report["seeds"] == 1
    runs = report["runs"]
    assert [(r["robots"], r["mode"]) for r in runs] == [
        (1, "cooperative"), (1, "anonymous"), (2, "cooperative"), (2, "anonymous"),
    ]  # fmt: skip
    for run in runs:
        assert set(run) == RUN_FIELDS  # no realtime figures from a lockstep run
        assert run["reached"] == round(run["reached_fraction"] * run["robots"])
        assert run["success"] == (run["reached"] == run["robots"])
        assert run["ticks"] > 0 and run["wall_ms_per_tick"] > 0
        assert run["wall_ms_per_tick"] == pytest.approx(1000 * run["wall_s"] / run["ticks"])
        assert run["makespan_s"] > 0
    assert runs[0]["reached"] == 1  # one robot alone in the warehouse arrives
    summaries = report["summaries"]
    assert [(s["robots"], s["mode"]) for s in summaries] == [(r["robots"], r["mode"]) for r in runs]
    for summary in summaries:
        assert set(summary) == SUMMARY_FIELDS and summary["runs"] == 1
        assert summary["wall_ms_per_tick"]["n"] == 1 and summary["wall_ms_per_tick"]["std"] == 0
    table = (out / "fleet.md").read_text()
    assert HEADER in table
    rows = [line for line in table.splitlines() if line.startswith(("| 1 |", "| 2 |"))]
    assert [row.split(" | ")[1] for row in rows] == ["cooperative", "anonymous"] * 2
    assert (out / "fleet.png").read_bytes().startswith(PNG_SIGNATURE)


OPEN_ROOM = "\n".join(["." * 9] * 5) + "\n"
"""9 × 5 free cells: both robots of its fleet 0 arrive in 12.8 s (lockstep; 18.5 s on the
15 × 7 room with a 4-cell wall this test used before, so its two realtime fleets end
about 12 s sooner)."""


def test_realtime_fleets_are_deployed_and_add_their_pacing_and_cpu(tmp_path: Path) -> None:
    """``--clock realtime``: each fleet as ``antnav up --realtime`` (its own processes and
    recording), the table gaining the cmd_vel interval and CPU columns."""
    room = tmp_path / "room.txt"
    room.write_text(OPEN_ROOM)
    out = tmp_path / "out"
    proc = antnav(
        "experiment", "fleet", "--robots", "2", "--seeds", "1", "--map", str(room),
        "--clock", "realtime", "--out", str(out), "--no-progress", "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["clock"] == "realtime"
    assert report["command"].endswith("--clock realtime")
    for run in report["runs"]:
        assert run["robots"] == 2 and run["ticks"] > 0
        figures = run["realtime"]
        assert 50 <= figures["cmd_vel_interval_p50_ms"] <= figures["cmd_vel_interval_p99_ms"]
        assert 0 < figures["cpu_percent_per_robot"] < 100
    assert "cmd_vel" in (out / "fleet.md").read_text()


@pytest.mark.parametrize(
    ("args", "problem"),
    [
        (["--robots", "0"], "--robots"),
        (["--robots", "1,two"], "--robots"),
        (["--seeds", "0"], "--seeds"),
        (["--robots", "5000"], "cannot place 5000 robots"),
        (["--map", "no-such-map"], "no such map file or shipped map"),
        (["--clock", "sundial"], "--clock"),
        (["--clock", "realtime", "--robots-per-process", "0"], "--robots-per-process"),
    ],
)
def test_bad_arguments_exit_2_in_one_line_before_any_run(
    tmp_path: Path, args: list[str], problem: str
) -> None:
    proc = antnav("experiment", "fleet", "--out", str(tmp_path), "--no-progress", *args)
    assert proc.returncode == 2, (args, proc.stderr)
    assert len(proc.stderr.splitlines()) == 1 and problem in proc.stderr, proc.stderr
    assert not (tmp_path / "fleet.json").exists()


def test_fleet_sizes_are_sorted_without_repeats() -> None:
    assert robot_counts("8, 2,2,1") == [1, 2, 8]


def test_the_modes_differ_only_in_cooperation() -> None:
    cooperative, anonymous = mode_config("cooperative"), mode_config("anonymous")
    assert cooperative.additions()["cooperation"] and not anonymous.additions()["cooperation"]
    assert cooperative.without("cooperation") == anonymous
    assert cooperative.variant == anonymous.variant == "improved"


def test_the_default_map_is_the_shipped_warehouse() -> None:
    assert DEFAULT_MAP == WAREHOUSE_MAP


def _record(robots: int, seed: int, mode: str, reached: int, wall_ms: float) -> FleetRunRecord:
    return FleetRunRecord(
        robots=robots, seed=seed, mode=mode, scenario="s", success=reached == robots,
        reached=reached, reached_fraction=reached / robots, robot_collisions=robots - reached,
        obstacle_collisions=0, makespan_s=60.0 + seed, mean_time_to_goal_s=None if not reached
        else 50.0, ticks=600, wall_s=wall_ms * 0.6, wall_ms_per_tick=wall_ms, failures=[],
    )  # fmt: skip


def _report(records: list[FleetRunRecord]) -> FleetReport:
    machine = Machine(cpus=2, cpu_model="test", load_before=[0, 0, 0], load_after=[0, 0, 0])
    return FleetReport(
        command="c", map="m", clock="lockstep", robots=[2], seeds=2, machine=machine,
        summaries=summarise(records), runs=records,
    )  # fmt: skip


def test_the_table_shows_mean_and_std_over_seeds_per_size_and_mode() -> None:
    records = [
        _record(2, 0, "anonymous", 1, 3.0),
        _record(2, 1, "anonymous", 2, 5.0),
        _record(2, 0, "cooperative", 2, 2.0),
        _record(2, 1, "cooperative", 2, 2.0),
    ]
    report = _report(records)
    assert [s.mode for s in report.summaries] == ["cooperative", "anonymous"]
    anonymous = report.summaries[1]
    assert anonymous.successes == 1 and anonymous.reached_fraction.mean == 0.75
    lines = format_fleet_table(report).splitlines()
    assert lines[-1] == (
        "| 2 | anonymous | 1/2 | 0.75 ± 0.25 | 0.50 ± 0.50 | 0.00 ± 0.00 | 60.5 ± 0.5 "
        "| 50.0 ± 0.0 | 4.00 ± 1.00 |"
    )
    assert "cmd_vel" not in "\n".join(lines)


def test_realtime_columns_appear_only_when_runs_measured_them() -> None:
    figures = RealtimeFigures(
        cmd_vel_interval_p50_ms=100.0, cmd_vel_interval_p99_ms=130.0, cpu_percent_per_robot=12.0
    )
    record = _record(2, 0, "cooperative", 2, 2.0)
    table = format_fleet_table(_report([msgspec.structs.replace(record, realtime=figures)]))
    assert "cmd_vel interval p50 (ms)" in table
    assert table.splitlines()[-1].endswith("| 100.0 ± 0.0 | 130.0 ± 0.0 | 12.0 ± 0.0 |")


def test_a_realtime_run_without_cpu_figures_keeps_its_pacing_columns() -> None:
    """No ``/proc`` to read: the CPU cell is a dash, the pacing still shows."""
    figures = RealtimeFigures(
        cmd_vel_interval_p50_ms=100.0, cmd_vel_interval_p99_ms=130.0, cpu_percent_per_robot=None
    )
    record = _record(2, 0, "cooperative", 2, 2.0)
    table = format_fleet_table(_report([msgspec.structs.replace(record, realtime=figures)]))
    assert table.splitlines()[-1].endswith("| 100.0 ± 0.0 | 130.0 ± 0.0 | – |")
