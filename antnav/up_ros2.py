"""`antnav up --ros2 ENDPOINT --no-sim`: antnav's planners driving a ROS 2 robot.

No antnav simulator and no antnav map server: the ROS 2 bridge stands in for both
(``python -m services.ros2_bridge --as-base``, :mod:`services.ros2_bridge.base`), so the
map, the odometry and the laser scans come from ROS and the commands go back on
``/cmd_vel``.  The global planner and the local planner (the robot of ``--scenario``'s
``[robot]`` table: limits, footprint, sensor range, period; never its map, start or
goal) run as usual, the recorder too unless ``--no-record``.  Goals come from
``/goal_pose`` (RViz's or Foxglove's goal tool) or ``antnav goal``.

Runs until Ctrl-C / SIGTERM or ``--timeout-s``; each goal's end is printed
(``antnav up: goal G reached``), with ``--json`` as one JSON object a line
(``goal_id``, ``status``, ``reason``, ``reason_code``, ``distance_to_goal_m``).  A
service that crashes ends the run (exit 3) unless ``--restart``.  Exit 0 at the stop.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import threading
import time
from pathlib import Path

from antnav.errors import EXIT_BAD_INPUT, EXIT_NO_RESULT, EXIT_OK, CliError
from antnav.launcher import Deployment, default_log_dir
from antnav.navigate_command import resolve_scenario
from antnav.up_recording import (
    RecordingState,
    default_recording_path,
    recording_failed,
    remove_if_empty,
)
from antnav.up_waiting import crash_message, say, wait_ready

ENDED = ("reached", "stuck", "canceled")


def service_arguments(
    args: argparse.Namespace, scenario: Path, record: Path | None
) -> dict[str, list[str]]:
    """The services of a ROS-driven run and their own arguments."""
    seed = [] if args.seed is None else ["--seed", str(args.seed)]
    domain = [] if args.ros_domain is None else ["--ros-domain", str(args.ros_domain)]
    # A ROS base acts on a command when it comes, not at the period's boundary as the
    # simulator's does: no phase unless asked (services/local_planner/command_release.py).
    phase = getattr(args, "command_phase", None)
    tuning = [*seed, "--command-phase", str(0.0 if phase is None else phase)]
    services = {
        "global_planner": [],
        "local_planner": ["--scenario", str(scenario), "--planner", args.planner, *tuning],
        "ros2_bridge": ["--ros2", args.ros2, "--as-base", *domain],
    }
    if record is not None:
        services["recorder"] = ["--output", str(record)]
    if args.foxglove is not None:
        services["viz"] = ["--port", str(args.foxglove)]
    return services


def check_arguments(args: argparse.Namespace) -> None:
    if not args.ros2:
        raise CliError("bad_argument", "--no-sim: needs --ros2 ENDPOINT (the robot is ROS's)")
    refused = {
        "--secure": args.secure, "--realtime": args.realtime,
        "--keep-running": args.keep_running, "--no-goal": args.no_goal,
        "--sensor": args.sensor is not None,
    }  # fmt: skip
    for option, given in refused.items():
        if given:
            raise CliError("bad_argument", f"--no-sim: {option} does not apply (ROS drives)")


class GoalEnds:
    """Prints each goal's end from the local planner's statuses (once per goal)."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.ended: list[str] = []
        self._lock = threading.Lock()

    def on_status(self, status: object) -> None:
        goal_id = getattr(status, "goal_id", "")
        state = getattr(status, "status", "")
        with self._lock:
            if state not in ENDED or not goal_id or goal_id in self.ended:
                return
            self.ended.append(goal_id)
        if self.args.json:
            record = {
                "goal_id": goal_id, "status": state, "reason": getattr(status, "reason", ""),
                "reason_code": getattr(status, "reason_code", ""),
                "distance_to_goal_m": getattr(status, "distance_to_goal_m", None),
            }  # fmt: skip
            print(json.dumps(record), flush=True)
        else:
            print(f"antnav up: goal {goal_id} {state}", flush=True)


def run_no_sim(args: argparse.Namespace) -> int:
    from common.bus import (
        BusError,
        TokenHolders,
        TypedSubscriber,
        install_signal_handlers,
        open_local_hub,
    )
    from common.messages import NavigationStatus

    check_arguments(args)
    scenario = resolve_scenario(args.scenario)
    record = None
    if not args.no_record:
        record = Path(args.record) if args.record else default_recording_path("ros2")
        record.parent.mkdir(parents=True, exist_ok=True)
    recording = RecordingState()
    log_dir = Path(args.log_dir) if args.log_dir else default_log_dir()
    ends = GoalEnds(args)
    shutdown = install_signal_handlers()
    with contextlib.ExitStack() as stack:
        if record is not None and not args.record:
            stack.callback(remove_if_empty, record)
        try:
            hub = stack.enter_context(open_local_hub(namespace=args.namespace, port=args.port))
        except BusError as err:
            raise CliError("no_bus", f"antnav up: {err}", EXIT_BAD_INPUT) from None
        topics = hub.bus.topics
        deployment = Deployment.build(
            hub.bus.cli_args(), service_arguments(args, scenario, record), log_dir
        )
        planners = TokenHolders(hub.session, topics, "local_planner")
        stack.callback(planners.undeclare)
        statuses = TypedSubscriber(
            hub.session, topics.nav_status, NavigationStatus, ends.on_status, senders=planners
        )
        stack.callback(statuses.undeclare)
        try:
            for first in ("recorder", "viz", "ros2_bridge"):
                if deployment.start_first(first):
                    wait_ready(hub.session, topics, [first], deployment, recording, args.quiet)
            deployment.start_all()
            names = list(deployment.services)
            wait_ready(hub.session, topics, names, deployment, recording, args.quiet)
            say(
                args, f"antnav up: {', '.join(names)} ready; driving the ROS 2 robot at {args.ros2}"
            )
            goal_command = f"antnav goal {' '.join(hub.bus.cli_args())} --x X --y Y"
            say(args, f"antnav up: goals on /goal_pose, or {goal_command}   (Ctrl-C stops)")
            deadline = time.monotonic() + (args.timeout_s or float("inf"))
            while not shutdown.wait(0.2) and time.monotonic() < deadline:
                crashed = [s for s in deployment.crashed() if not recording_failed(s)]
                if crashed and not args.restart:
                    raise CliError("service_failed", crash_message(crashed[0]), EXIT_NO_RESULT)
                if crashed:
                    deployment.restart_crashed()
        finally:
            deployment.stop_all()
    say(args, f"antnav up: stopped; {len(ends.ended)} goal(s) ended")
    return EXIT_OK


__all__ = ["run_no_sim", "service_arguments"]
