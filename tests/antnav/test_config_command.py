"""`antnav config`: the local planner's configuration printed, read back and checked."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from services.local_planner.config import PlannerConfig
from services.local_planner.config.files import load_planner_config
from tests.services.helpers import REPO


def _antnav(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "antnav.cli", "config", *args],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def test_the_defaults_print_every_field_and_read_back_as_the_preset(tmp_path: Path) -> None:
    for preset, expected in (("improved", PlannerConfig.improved()),
                             ("traditional", PlannerConfig.traditional())):  # fmt: skip
        done = _antnav("--defaults", "--preset", preset)
        assert done.returncode == 0, done.stderr
        path = tmp_path / f"{preset}.toml"
        path.write_text(done.stdout)
        assert load_planner_config(path) == expected
        checked = _antnav("--check", str(path))
        assert checked.returncode == 0 and "a valid planner configuration" in checked.stdout


def test_a_bad_field_is_one_line_naming_file_field_and_value(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[window]\nv_samples = 1\n")
    done = _antnav("--check", str(path))
    assert done.returncode == 2
    assert (
        done.stderr.strip() == f"antnav: error: {path}: window.v_samples = 1: expected `int` >= 2"
    )
