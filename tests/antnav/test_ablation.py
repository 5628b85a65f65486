"""`antnav experiment ablation`, run for real on a few scenarios: its rows and counts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from services.local_planner.config import PlannerConfig

REPO = Path(__file__).resolve().parents[2]


def antnav(*args: str, timeout: float = 900) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "antnav.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def test_a_generated_and_a_shipped_scenario_give_every_row_with_consistent_counts(
    tmp_path: Path,
) -> None:
    proc = antnav(
        "experiment", "ablation", "--count", "1", "--scenarios", "sample-small",
        "--bases", "u-trap", "--out", str(tmp_path), "--no-progress",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "ablation.json").read_text())
    assert report["scenarios"] == ["sample-small", "u-trap-random0"]
    rows = {(row["variant"], row["name"]): row for row in report["rows"]}
    for variant in ("improved", "traditional"):
        full = getattr(PlannerConfig, variant)()
        expected = ["paper", "full"] + [f"without {n}" for n in full.variant_additions()]
        assert [name for v, name in rows if v == variant] == expected
        assert rows[(variant, "full")]["additions_off"] == []
        assert rows[(variant, "paper")]["additions_off"] == list(full.additions())
        for name in full.variant_additions():
            assert rows[(variant, f"without {name}")]["additions_off"] == [name]
    assert ("improved", "without lookahead") not in rows  # the traditional DWA's only
    assert ("traditional", "without footprint_fitting") not in rows
    for row in report["rows"]:
        records = row["records"]
        assert row["runs"] == len(records) == 2
        assert row["reached"] + row["collisions"] + row["stuck"] + row["time_limit"] == 2
        assert row["reached"] == sum(r["reached"] for r in records)
        assert 0 <= row["moving_collisions"] <= row["collisions"]
        assert [(r["scenario"], r["seed"]) for r in records] == [
            (name, 0) for name in report["scenarios"]
        ]
        if row["reached"]:
            times = [r["time_to_goal_s"] for r in records if r["reached"]]
            assert abs(row["mean_time_to_goal_s"] - sum(times) / len(times)) < 1e-9
        if row["name"] == "full":
            assert row["changed_vs_full"] == 0
    table = (tmp_path / "ablation.md").read_text()
    assert "| improved | without subgoal_room | 2 |" in table
    assert table in proc.stdout
    assert "Traceback" not in proc.stderr


def test_bad_counts_exit_2_before_any_run(tmp_path: Path) -> None:
    for args in (["--count", "-1"], ["--seeds", "0"], ["--scenarios", "no-such-scenario"]):
        proc = antnav("experiment", "ablation", "--out", str(tmp_path), "--no-progress", *args)
        assert proc.returncode == 2, (args, proc.stderr)
        assert len(proc.stderr.splitlines()) == 1, proc.stderr
    assert not (tmp_path / "ablation.json").exists()
