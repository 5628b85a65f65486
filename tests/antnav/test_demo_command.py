"""`antnav demo` (what `make demo` runs) end to end: services over Zenoh, a recording, a plot."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from common.recording import inspect_recording

REPO = Path(__file__).resolve().parents[2]


def test_demo_runs_the_default_scenario_records_it_and_plots_it(tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "demo", "--out", str(tmp_path / "plots")],
        cwd=tmp_path, capture_output=True, text=True, timeout=300,
        env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Traceback" not in done.stderr
    recordings = list((tmp_path / "recordings").glob("paper-20x20-dynamic-*.mcap"))
    assert len(recordings) == 1, list(tmp_path.rglob("*"))
    summary = inspect_recording(recordings[0])
    assert summary.has_summary and summary.message_count > 1000
    plots = list((tmp_path / "plots").glob("*.png"))
    assert len(plots) == 1 and plots[0].stat().st_size > 10_000
    assert "reached" in done.stdout and "True" in done.stdout
