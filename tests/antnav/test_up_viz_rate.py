"""`antnav up --viz-rate HZ` reaches the recorder; a bad value is refused in one line."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from antnav.up_command import add_arguments, service_arguments

REPO = Path(__file__).resolve().parents[2]


def _recorder_args(*argv: str) -> list[str]:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(list(argv))
    services = service_arguments(args, Path("s.toml"), Path("run.mcap"))
    return services["recorder"]


def test_the_rate_is_passed_to_the_recorder_only_when_given() -> None:
    assert _recorder_args("--viz-rate", "5") == ["--output", "run.mcap", "--viz-rate", "5"]
    assert _recorder_args("--viz-rate", "0") == ["--output", "run.mcap", "--viz-rate", "0"]
    assert _recorder_args() == ["--output", "run.mcap"]  # the recorder's own default


def test_a_negative_rate_is_refused_in_one_line_before_anything_starts() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "antnav.cli", "up", "--viz-rate", "-1"],
        cwd=REPO, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    assert "--viz-rate" in done.stderr and "Traceback" not in done.stderr
