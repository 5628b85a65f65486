"""`antnav up` while its services run: waiting for their tokens and for outcomes, watching
for a service that dies (restarting it with ``--restart``), the live status line, the
goals of ``--keep-running``."""

from __future__ import annotations

import argparse
import queue
import sys
import time
from typing import TYPE_CHECKING

from antnav.errors import EXIT_NO_RESULT, CliError
from antnav.launcher import Deployment, ServiceProcess
from antnav.up_recording import RecordingState, recording_failed

if TYPE_CHECKING:
    import zenoh

    from common.messages import MissionOutcome, NavigationStatus
    from common.topics import Topics

READY_TIMEOUT_S = 120.0
"""Cold numba caches compile for a while on a fresh clone; warm starts take seconds."""
READY_TIMEOUT_PER_PROCESS_S = 8.0
"""And longer for each process beyond the five: every one compiles its kernels (cold, 32
local planner processes on 2 cores took 190 s)."""


def serve_goals(
    args: argparse.Namespace,
    deployment: Deployment,
    bus_args: list[str],
    outcomes: queue.Queue[MissionOutcome],
    latest: dict[str, NavigationStatus],
) -> list[MissionOutcome]:
    """--keep-running: say how to send goals, report each goal's outcome, until Ctrl-C
    (or SIGTERM) or a service fails; the outcomes."""
    from common.bus import install_signal_handlers

    shutdown = install_signal_handlers()
    print(
        f"antnav up: waiting for goals; e.g. antnav goal {' '.join(bus_args)} --x 3.5 --y 2.5 "
        "--wait   (Ctrl-C stops)",
        file=sys.stderr,
        flush=True,
    )
    served: list[MissionOutcome] = []
    while not shutdown.is_set():
        try:
            outcome = outcomes.get(timeout=0.2)
        except queue.Empty:
            outcome = None
        if outcome is None:
            crashed = [s for s in deployment.crashed() if not recording_failed(s)]
            if crashed and not args.restart:
                raise CliError("service_failed", crash_message(crashed[0]), EXIT_NO_RESULT)
            if crashed:
                deployment.restart_crashed()
            continue
        served.append(outcome)
        say(args, f"antnav up: goal {outcome.goal_id}: {outcome.reason}")
    return served


def wait_ready(
    session: zenoh.Session,
    topics: Topics,
    names: list[str],
    deployment: Deployment,
    recording: RecordingState,
    quiet: bool,
) -> None:
    """Wait for every token, failing early (with the log's tail) if a service dies; a
    recorder that stopped because writing failed is a failed recording, not a failure."""
    from common.bus import ServicesNotReadyError, wait_for_services

    extra = max(0, len(deployment.services) - 5) * READY_TIMEOUT_PER_PROCESS_S
    began = time.monotonic()
    deadline = began + READY_TIMEOUT_S + extra
    while True:
        dead = deployment.crashed()
        for service in [s for s in dead if recording_failed(s)]:
            recording.note_failure(service, quiet)
            names = [name for name in names if name != service.name]
            dead.remove(service)
        if dead:
            raise CliError("service_failed", crash_message(dead[0]), EXIT_NO_RESULT)
        try:
            wait_for_services(session, topics, names, timeout_s=1.0)
            return
        except ServicesNotReadyError as err:
            if time.monotonic() > deadline:  # the whole wait, not the last second of it
                waited_s = round(time.monotonic() - began)
                waited = ServicesNotReadyError(err.missing, err.alive, waited_s)
                raise CliError(
                    "not_ready",
                    f"{waited} (on a fresh checkout every process first compiles its numba "
                    "kernels; the next start is faster)",
                    EXIT_NO_RESULT,
                ) from None


def crash_message(service: ServiceProcess) -> str:
    return (
        f"service {service.name} exited with code {service.exit_code()} "
        f"(log {service.log_path}): {service.log_tail(3)}"
    )


def wait_outcome(
    args: argparse.Namespace,
    deployment: Deployment,
    outcomes: queue.Queue[MissionOutcome],
    latest: dict[str, NavigationStatus],
    timeout_s: float,
    recording: RecordingState,
) -> MissionOutcome:
    deadline = time.monotonic() + timeout_s
    shown = 0.0
    while True:
        try:
            return outcomes.get(timeout=0.2)
        except queue.Empty:
            pass
        now = time.monotonic()
        if now > deadline:
            raise CliError("timeout", f"no mission outcome after {timeout_s:g} s", EXIT_NO_RESULT)
        check_services(args, deployment, recording)
        if not args.quiet and now - shown > 0.5 and "last" in latest:
            shown = now
            status_line(latest["last"])


def check_services(
    args: argparse.Namespace, deployment: Deployment, recording: RecordingState
) -> None:
    """A crashed service fails the run (or is restarted with ``--restart``); a recorder
    that stopped on a write failure only fails the recording."""
    crashed = [s for s in deployment.crashed() if s.name != "simulator" or s.exit_code()]
    for service in [s for s in crashed if recording_failed(s)]:
        recording.note_failure(service, args.quiet)  # the mission goes on unrecorded
        crashed.remove(service)
    if crashed:
        if not args.restart:
            raise CliError("service_failed", crash_message(crashed[0]), EXIT_NO_RESULT)
        for service in crashed:  # Deployment.restart_crashed, minus a failed recording
            if service.exit_code() != 0:
                say(args, f"antnav up: restarting {service.name} ({crash_message(service)})")
                deployment.restart(service.name)


def status_line(status: NavigationStatus) -> None:
    t = status.stamp.sec + status.stamp.nsec * 1e-9
    line = (
        f"\rt={t:7.1f} s  tick {status.tick:5d}  {status.status:<10s} "
        f"to goal {status.distance_to_goal_m:6.2f} m  replans {status.replans}"
    )
    sys.stderr.write(line)
    sys.stderr.flush()


def say(args: argparse.Namespace, text: str) -> None:
    if not args.quiet:
        print(text, file=sys.stderr)


__all__ = [
    "READY_TIMEOUT_PER_PROCESS_S",
    "READY_TIMEOUT_S",
    "check_services",
    "crash_message",
    "say",
    "serve_goals",
    "status_line",
    "wait_outcome",
    "wait_ready",
]
