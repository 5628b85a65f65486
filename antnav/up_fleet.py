"""`antnav up --scenario FLEET.toml`: every robot's outcome, and the fleet's.

One local planner process per robot (``local_planner.{name}``), or with
``--robots-per-process K`` one per K robots (``local_planners.{n}``, each hosting its
robots with ``--robots``; see :func:`planner_processes` and
:func:`antnav.up_command.service_arguments`).  The default, ``auto``, is one per robot
but for a realtime fleet denser than the machine (:func:`auto_robots_per_process`); the
simulator publishes each robot's
:class:`MissionOutcome` on ``{ns}/{name}/outcome`` (only the simulator's are taken).
The result has the shape of ``antnav navigate --json`` for a fleet: ``{"robots":
[{"name": ..., <the outcome's fields>}, ...], "fleet": {...}}`` plus what the fleet cost
(``cost``: each robot's command intervals and planner CPU, :mod:`antnav.up_figures`) and
the deployment's ``recording``, ``recording_error``, ``restarts`` and ``exit_codes``; a robot with
several outcomes (``--missions``, goals at runtime) has them all under ``missions``.
With ``--keep-running`` / ``--no-goal`` goals come at runtime, each to one robot
(``antnav goal --robot NAME``), until Ctrl-C.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import msgspec

from antnav.errors import EXIT_NO_RESULT, EXIT_OK, CliError
from antnav.up_outcome import outcome_dict
from common.arguments import positive_int
from common.topics import local_planner_service

if TYPE_CHECKING:
    import zenoh

    from antnav.launcher import Deployment
    from antnav.up_recording import RecordingState
    from common.bus import TokenHolders, TypedSubscriber
    from common.messages import MissionOutcome
    from common.topics import Topics

PLANNER_GROUP = "local_planners"
"""Name of a process hosting several robots' local planners: ``local_planners.1``, ..."""
AUTO = "auto"
DENSE_ROBOTS_PER_CORE = 8
"""A realtime fleet of more robots than this per core shares its planner processes (auto)."""


def robots_per_process_arg(text: str) -> int | str:
    """``--robots-per-process``: ``auto`` or a positive integer."""
    return AUTO if text == AUTO else positive_int(text)


def usable_cores() -> int:
    """The cores this process may run on (its affinity, not the machine's count)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def auto_robots_per_process(robots: int, *, realtime: bool, cores: int) -> int:
    """``--robots-per-process auto``: a process per robot (as on real robots), unless a
    realtime fleet has more than :data:`DENSE_ROBOTS_PER_CORE` robots per core; then as many
    processes as cores, sharing the robots.

    Why: on a machine with far fewer cores than robots, one process per robot is a crowd
    of interpreters and Zenoh runtimes woken by every tick at once, and the simulator's own
    clock waits among them (32 robots on 2 cores, session 15, recorder on: the simulator's
    tick interval p99 145 ms, the worst robot's command interval p99 190 and 210 ms; two
    processes of 16 robots that step in turn, :mod:`services.local_planner.turns`: 145 and
    140 ms).  A lockstep clock waits for every answer, so there the crowd costs time, never
    a period: one per robot.  Beside other load (one CPU hog) the hosted robots' ticks
    wait longer for their turn; a tick that went stale meanwhile is replaced by the newest
    (:meth:`services.local_planner.service.LocalPlannerService.handle_odometry`): no contact
    in the three such runs of session 16 (session 15, without it: a robot grazed a shelf in
    both runs, its commands 2-3 periods late).
    """
    if not realtime or robots <= DENSE_ROBOTS_PER_CORE * cores:
        return 1
    return math.ceil(robots / cores)


def resolve_robots_per_process(args: argparse.Namespace, robots: int) -> int:
    """``args.robots_per_process`` as a number (``auto`` decided here, said on stderr)."""
    chosen = getattr(args, "robots_per_process", 1)
    if chosen != AUTO:
        return int(chosen)
    cores = usable_cores()
    per_process = auto_robots_per_process(
        robots, realtime=bool(getattr(args, "realtime", False)), cores=cores
    )
    if per_process > 1 and not getattr(args, "quiet", False):
        print(
            f"antnav up: {robots} robots in realtime on {cores} cores: {per_process} robots' "
            "planners per process (--robots-per-process 1: a process per robot)",
            file=sys.stderr,
        )
    return per_process


def check_fleet_arguments(args: argparse.Namespace, *, is_fleet: bool) -> None:
    """A one-line error for an option the scenario does not take."""
    if is_fleet and getattr(args, "ros2", None):
        raise CliError("bad_argument", "--ros2: one robot's scenario only (not yet a fleet)")
    if not is_fleet and getattr(args, "robots_per_process", 1) not in (1, AUTO):
        raise CliError(
            "bad_argument", "--robots-per-process: only for a fleet scenario ([[robots]])"
        )


def planner_processes(robots: Sequence[str], per_process: int = 1) -> dict[str, list[str]]:
    """Local planner process name → the robots it hosts: ``local_planner.{name}`` each
    (``per_process`` 1), else ``local_planners.{n}`` for each ``per_process`` robots in
    the scenario's order."""
    if per_process <= 1:
        return {local_planner_service(robot): [robot] for robot in robots}
    chunks = [list(robots[i : i + per_process]) for i in range(0, len(robots), per_process)]
    return {f"{PLANNER_GROUP}.{n}": chunk for n, chunk in enumerate(chunks, start=1)}


def ready_names(services: Sequence[str], processes: dict[str, list[str]]) -> list[str]:
    """The liveliness names to wait for: each service's, but for a process hosting
    several robots each of its robots' ``local_planner.{name}``."""
    names: list[str] = []
    for service in services:
        if service.startswith(f"{PLANNER_GROUP}."):
            names += [local_planner_service(robot) for robot in processes[service]]
        else:
            names.append(service)
    return names


class FleetOutcomes:
    """Every robot's outcomes, from the simulator only."""

    def __init__(
        self,
        session: zenoh.Session,
        topics: Topics,
        robots: Sequence[str],
        simulators: TokenHolders,
        processes: dict[str, list[str]] | None = None,
    ) -> None:
        from antnav.up_figures import CpuWindow, PacingWatch
        from common.bus import TypedSubscriber
        from common.messages import MissionOutcome
        from common.topics import Topics as RobotTopics

        self.robots = list(robots)
        self.processes = processes or planner_processes(robots)
        """Local planner process → the robots it hosts."""
        self.cpu = CpuWindow()
        """Each process's CPU while the fleet drives (started and stopped by the caller)."""
        self.pacing = PacingWatch(session, topics)
        self.outcomes: dict[str, list[MissionOutcome]] = {name: [] for name in robots}
        self._changed = threading.Condition()
        self._subscribers: list[TypedSubscriber[MissionOutcome]] = [
            TypedSubscriber(
                session,
                RobotTopics(topics.namespace, name).outcome,
                MissionOutcome,
                lambda msg, name=name: self._add(name, msg),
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

    def serve_goals(
        self, args: argparse.Namespace, bus_args: Sequence[str], check: Callable[[], None]
    ) -> None:
        """``--keep-running``: say how to send a robot a goal, then one line per outcome,
        until Ctrl-C (or SIGTERM); ``check`` (crashed services) runs meanwhile."""
        from common.bus import install_signal_handlers

        shutdown = install_signal_handlers()
        bus = list(bus_args)
        if "--robot" in bus:
            del bus[bus.index("--robot") : bus.index("--robot") + 2]
        print(
            f"antnav up: waiting for goals, one robot each ({', '.join(self.robots)}); e.g. "
            f"antnav goal {' '.join(bus)} --robot {self.robots[0]} --x 3.5 --y 2.5 --wait"
            "   (Ctrl-C stops)",
            file=sys.stderr,
            flush=True,
        )
        shown = {name: len(self.outcomes[name]) for name in self.robots}
        while not shutdown.is_set():
            with self._changed:
                self._changed.wait(0.2)
                fresh = [(name, outcome) for name in self.robots
                         for outcome in self.outcomes[name][shown[name]:]]  # fmt: skip
                shown = {name: len(self.outcomes[name]) for name in self.robots}
            for name, outcome in fresh:
                if not args.quiet:
                    print(f"antnav up: {name}: goal {outcome.goal_id}: {outcome.reason}",
                          file=sys.stderr)  # fmt: skip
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
            "cost": self._cost(),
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
                print(f"{entry['name']:<12s}{entry.get('reason', 'no goal came')}  "
                      f"({entry.get('trajectory_length_m', 0.0):.2f} m)")  # fmt: skip
            figures = result["fleet"]
            assert isinstance(figures, dict)
            print(
                f"fleet       {figures['reached']} of {figures['robots']} reached, "
                f"{figures['robot_collisions']} robot and {figures['obstacle_collisions']} "
                f"obstacle collisions, makespan {figures['makespan_s']:.1f} s (simulated)"
            )
            print(f"recording   {result['recording']}")
        # Every goal reached (a robot the scenario gave no goal counts as none), and with
        # the scenario's goals every robot has its outcome.
        every_goal = all(
            o.reached for name in self.robots for o in self.outcomes[name]
            if o.reason_code != "no_goal"
        )  # fmt: skip
        if not every_goal or (not args.no_goal and len(finished) < len(self.robots)):
            return EXIT_NO_RESULT
        return EXIT_RECORDING_FAILED if recording.error is not None else EXIT_OK

    def _cost(self) -> dict[str, object]:
        """Each robot's command pacing (as the simulator saw its commands arrive) and its
        share of its planner process's CPU (% of one core, while the fleet drove); the
        fleet's worst p99, mean CPU per robot, and every service process's CPU."""
        robots: dict[str, dict[str, float]] = {}
        for process, hosted in self.processes.items():
            for name in hosted:
                entry: dict[str, float] = {}
                intervals = self.pacing.intervals_ms(name)
                if intervals is not None:
                    entry["cmd_interval_p50_ms"], entry["cmd_interval_p99_ms"] = intervals
                if process in self.cpu.percent:
                    entry["planner_cpu_percent"] = self.cpu.percent[process] / len(hosted)
                robots[name] = entry
        p99 = [e["cmd_interval_p99_ms"] for e in robots.values() if "cmd_interval_p99_ms" in e]
        cpu = [e["planner_cpu_percent"] for e in robots.values() if "planner_cpu_percent" in e]
        return {
            "robots": robots,
            "cmd_interval_p99_ms_max": max(p99, default=None),
            "planner_cpu_percent_mean": sum(cpu) / len(cpu) if cpu else None,
            "services_cpu_percent": dict(sorted(self.cpu.percent.items())),
        }

    def close(self) -> None:
        self.pacing.close()
        for subscriber in self._subscribers:
            subscriber.undeclare()


__all__ = [
    "AUTO",
    "DENSE_ROBOTS_PER_CORE",
    "PLANNER_GROUP",
    "FleetOutcomes",
    "auto_robots_per_process",
    "check_fleet_arguments",
    "planner_processes",
    "ready_names",
    "resolve_robots_per_process",
    "robots_per_process_arg",
    "usable_cores",
]
