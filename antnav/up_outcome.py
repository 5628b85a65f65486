"""`antnav up`'s outcome: the mission's fields as ``antnav navigate --json`` names them,
with the deployment's (recording, restarts, exit codes), as JSON or a summary."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import msgspec

from antnav.launcher import Deployment
from antnav.up_recording import RecordingState

if TYPE_CHECKING:
    from common.messages import MissionOutcome


def mission_result(
    args: argparse.Namespace,
    missions: list[MissionOutcome],
    record: Path | None,
    recording: RecordingState,
    deployment: Deployment,
    exit_codes: dict[str, int | None],
) -> dict[str, object]:
    """The outcome of the last mission (every mission's too when there were several: reached
    only if all were), with the planner, the recording, restarts and exit codes."""
    result = outcome_dict(missions[-1])
    if len(missions) > 1:
        result["missions"] = [outcome_dict(outcome) for outcome in missions]
        result["reached"] = all(outcome.reached for outcome in missions)
        result["collisions"] = sum(outcome.collisions for outcome in missions)
    result["planner"] = result["planner"] or args.planner
    result["recording"] = str(record) if record else None
    result["recording_error"] = recording.error
    result["restarts"] = {n: s.restarts for n, s in deployment.services.items() if s.restarts}
    result["exit_codes"] = exit_codes
    return result


def print_result(args: argparse.Namespace, result: dict[str, object]) -> None:
    """One JSON line with ``--json``, else the summary."""
    if args.json:
        sys.stdout.write(msgspec.json.encode(result).decode() + "\n")
        sys.stdout.flush()
    else:
        print_summary(result)


def outcome_dict(outcome: MissionOutcome) -> dict[str, object]:
    """A mission outcome's fields under the names of ``antnav navigate --json``."""
    fields = (
        "reached", "collisions", "min_clearance_m", "trajectory_length_m", "time_to_goal_s",
        "steps", "replans", "compute_ms_per_step", "samples_per_step", "reason",
        "scenario", "planner", "seed", "goal_id", "reason_code",
    )  # fmt: skip
    return {name: getattr(outcome, name) for name in fields}


def print_summary(result: dict[str, object]) -> None:
    """The fields a person reads first, one per line."""
    print()
    for key in ("scenario", "planner", "reached", "reason", "trajectory_length_m",
                "time_to_goal_s", "replans", "collisions", "min_clearance_m",
                "compute_ms_per_step", "recording", "recording_error"):  # fmt: skip
        print(f"{key:<22s}{result.get(key)}")
