"""`antnav up --scenario FLEET.toml`: every robot's outcome, and the fleet's.

One local planner process per robot (``local_planner.{name}``, see
:func:`antnav.up_command.service_arguments`); the simulator publishes each robot's
:class:`MissionOutcome` on ``{ns}/{name}/outcome`` (only the simulator's are taken).
The result has the shape of ``antnav navigate --json`` for a fleet: ``{"robots":
[{"name": ..., <the outcome's fields>}, ...], "fleet": {...}}`` plus the deployment's
``recording``, ``recording_error``, ``restarts`` and ``exit_codes``.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import msgspec

from antnav.errors import EXIT_NO_RESULT, EXIT_OK, CliError
from antnav.up_outcome import outcome_dict

if TYPE_CHECKING:
    import zenoh

    from antnav.launcher import Deployment
    from antnav.up_recording import RecordingState
    from common.bus import TokenHolders, TypedSubscriber
    from common.messages import MissionOutcome
    from common.topics import Topics

FLEET_UNAVAILABLE = ("realtime", "no_goal", "keep_running", "secure")
"""``antnav up`` options not available for a fleet yet (each names its flag)."""


def check_fleet_arguments(args: argparse.Namespace) -> None:
    """A one-line error for an option a fleet deployment does not take yet."""
    for name in FLEET_UNAVAILABLE:
        if getattr(args, name, False):
            flag = "--" + name.replace("_", "-")
            raise CliError(
                "bad_argument",
                f"{flag}: not available for a fleet scenario yet (lockstep, the scenario's goals)",
            )


class FleetOutcomes:
    """Every robot's outcomes, from the simulator only."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        robots: Sequence[str],
        simulators: TokenHolders,
    ) -> None:
        from common.bus import TypedSubscriber
        from common.messages import MissionOutcome
        from common.topics import Topics as RobotTopics

        self.robots = list(robots)
        self.outcomes: dict[str, list[MissionOutcome]] = {name: [] for name in robots}
        self._changed = threading.Condition()
        self._subscribers: list[TypedSubscriber[MissionOutcome]] = [
            TypedSubscriber(
                session,
                RobotTopics(topics.namespace, name).outcome,
                MissionOutcome,
                lambda msg, name=name: self._add(name, msg),  # type: ignore[misc]
                senders=simulators,
            )
            for name in robots
        ]

    def _add(self, name: str, outcome: MissionOutcome) -> None:
        with self._changed:
            self.outcomes[name].append(outcome)
            self._changed.notify_all()

    def wait(self, missions: int, deadline: float, check: Callable[[], None]) -> None:
        """Until every robot has ``missions`` outcomes; ``check`` (crashed services) runs
        meanwhile; a CliError past ``deadline`` (``time.monotonic()``)."""
        while True:
            with self._changed:
                if all(len(self.outcomes[n]) >= missions for n in self.robots):
                    return
                self._changed.wait(0.2)
            if time.monotonic() > deadline:
                missing = [n for n in self.robots if len(self.outcomes[n]) < missions]
                raise CliError(
                    "timeout", f"no mission outcome of {', '.join(missing)} in time", EXIT_NO_RESULT
                )
            check()

    def report(
        self,
        args: argparse.Namespace,
        record: Path | None,
        recording: RecordingState,
        deployment: Deployment,
        exit_codes: dict[str, int | None],
    ) -> int:
        """Print the result (JSON or a summary); the exit status (0: every robot reached in
        every mission and the recording is fine)."""
        from antnav.up_command import EXIT_RECORDING_FAILED

        robots = []
        for name in self.robots:
            last = self.outcomes[name][-1] if self.outcomes[name] else None
            entry: dict[str, object] = {"name": name}
            if last is not None:
                entry.update(outcome_dict(last))
                entry["planner"] = entry["planner"] or args.planner
            if len(self.outcomes[name]) > 1:
                entry["missions"] = [outcome_dict(o) for o in self.outcomes[name]]
            robots.append(entry)
        finished = [o for name in self.robots for o in self.outcomes[name][-1:]]
        reached = [o for o in finished if o.reached]
        robot_hits = sum(1 for o in finished if o.reason.startswith("collision with robot"))
        times = [o.stamp.sec + o.stamp.nsec * 1e-9 for o in finished]
        result = {
            "robots": robots,
            "fleet": {
                "robots": len(self.robots),
                "reached": len(reached),
                "robot_collisions": robot_hits,
                "obstacle_collisions": sum(1 for o in finished if o.collisions) - robot_hits,
                "makespan_s": max(times, default=0.0),
            },
            "recording": str(record) if record else None,
            "recording_error": recording.error,
            "restarts": {n: s.restarts for n, s in deployment.services.items() if s.restarts},
            "exit_codes": exit_codes,
        }
        if args.json:
            sys.stdout.write(msgspec.json.encode(result).decode() + "\n")
            sys.stdout.flush()
        else:
            print()
            for entry in robots:
                print(f"{entry['name']:<12s}{entry.get('reason')}  "
                      f"({entry.get('trajectory_length_m', 0.0):.2f} m)")  # fmt: skip
            figures = result["fleet"]
            assert isinstance(figures, dict)
            print(
                f"fleet       {figures['reached']} of {figures['robots']} reached, "
                f"{figures['robot_collisions']} robot and {figures['obstacle_collisions']} "
                f"obstacle collisions, makespan {figures['makespan_s']:.1f} s (simulated)"
            )
            print(f"recording   {result['recording']}")
        every_mission = all(o.reached for name in self.robots for o in self.outcomes[name])
        if len(reached) < len(self.robots) or not every_mission:
            return EXIT_NO_RESULT
        return EXIT_RECORDING_FAILED if recording.error is not None else EXIT_OK

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()


__all__ = ["FLEET_UNAVAILABLE", "FleetOutcomes", "check_fleet_arguments"]
