"""`antnav up`: every service as its own process over Zenoh, one mission, a recording.

The launcher opens the bus hub in its own process, starts the five services
(recorder, map server, global planner, local planner, simulator), waits for
their liveliness tokens, shows a live status line, waits for the simulator's
mission outcome, stops everything cleanly and prints the outcome with the
field names of ``antnav navigate --json``.  With ``--secure`` the hub checks
users and rights (:mod:`common.security`, fresh credentials for the run) and
each service joins as its own user.

The recording: ``--record FILE``, else a new file
``recordings/<scenario>-<YYYYmmdd-HHMMSS>-<6 hex digits>.mcap`` that the
launcher creates exclusively (``O_EXCL``), so two deployments started in the
same second never share one (the recorder also locks its file).

A failed recording never stops the mission.  The launcher learns of it from
the recorder's exit status: :data:`services.recorder.core.EXIT_WRITE_FAILED`
while the mission runs (disk full, an I/O error: the recorder stopped, the
mission goes on unrecorded), or any non-zero status once it is stopped at the
end.  The reason is the recorder's last ``recorder: error:`` log line; the
launcher prints ``antnav up: warning: recording failed: <reason>`` on stderr
at once and reports it as ``recording_error`` in the outcome (null when the
recording is fine).  (A recorder that crashes in any other way mid-mission is
a failed service, as any other: exit 3, or a restart with ``--restart``.)

Exit status: 0 goal reached and recorded; :data:`EXIT_RECORDING_FAILED` (4)
goal reached but the recording failed; 3 not reached, whatever the recording
(a failed mission outranks a failed recording); 2 bad scenario.
"""

from __future__ import annotations

import argparse
import contextlib
import queue
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from antnav.errors import EXIT_BAD_INPUT, EXIT_NO_RESULT, EXIT_OK, CliError
from antnav.launcher import Deployment, default_log_dir
from antnav.navigate_command import resolve_scenario
from antnav.up_fleet import (
    AUTO,
    FleetOutcomes,
    check_fleet_arguments,
    planner_processes,
    ready_names,
    resolve_robots_per_process,
    robots_per_process_arg,
)
from antnav.up_outcome import mission_result, print_result
from antnav.up_recording import (
    RECORDER_ERROR_PREFIX,
    RecordingState,
    default_recording_path,
    remove_if_empty,
)
from antnav.up_secure import secure_profile
from antnav.up_waiting import (
    READY_TIMEOUT_S,
    check_services,
    say,
    serve_goals,
    wait_outcome,
    wait_ready,
)
from common.arguments import non_negative_float, period_fraction, positive_int
from common.topics import global_planner_service

if TYPE_CHECKING:
    from common.messages import MissionOutcome, NavigationStatus

DEFAULT_SCENARIO = "paper-20x20-dynamic"
EXIT_RECORDING_FAILED = 4
"""Exit status when the goal was reached but the recording failed (``recording_error``)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenario", default=DEFAULT_SCENARIO, help="scenario file or shipped name"
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="advance on each command (default)")
    mode.add_argument("--realtime", action="store_true", help="advance with the wall clock")
    parser.add_argument("--record", help="MCAP file to record every topic to")
    parser.add_argument("--no-record", action="store_true", help="run without the recorder")
    parser.add_argument(
        "--viz-rate",
        type=non_negative_float,
        metavar="HZ",
        help="the recorder draws each robot's streaming messages at most HZ times a second "
        "(its default 20; 0 every one; a 32-robot fleet's recorder: 5 saves ~30%% of its CPU)",
    )
    after = parser.add_mutually_exclusive_group()
    after.add_argument(
        "--keep-running",
        action="store_true",
        help="after the scenario's mission(s) keep every service up, waiting for goals "
        "(antnav goal); Ctrl-C stops (default: stop once the missions ended)",
    )
    after.add_argument(
        "--no-goal",
        action="store_true",
        help="do not drive to the scenario's goal at all: start the world and wait for goals "
        "(implies --keep-running)",
    )
    parser.add_argument("--planner", choices=("traditional", "improved"), default="improved")
    parser.add_argument(
        "--planner-config", metavar="FILE.toml", help="the local planner's tuning (antnav config)"
    )
    parser.add_argument("--seed", type=int, help="planner seed (default: the scenario's)")
    parser.add_argument("--restart", action="store_true", help="restart a service that crashes")
    parser.add_argument("--namespace", default="antnav", help="key prefix of this deployment")
    parser.add_argument("--port", type=int, help="hub TCP port on 127.0.0.1 (default: a free one)")
    parser.add_argument(
        "--secure",
        action="store_true",
        help="Zenoh user/password authentication and access control, with fresh "
        "credentials for this run (docs/security.md)",
    )
    parser.add_argument(
        "--missions",
        type=positive_int,
        default=1,
        metavar="N",
        help="run the scenario N times back to back in this deployment (soak runs)",
    )
    parser.add_argument(
        "--robots-per-process",
        type=robots_per_process_arg,
        default=AUTO,
        metavar="K",
        help="a fleet: K robots' local planners in each local planner process (default "
        "auto: a process per robot, but a realtime fleet of more than 8 robots per core "
        "shares as many processes as cores; 1: always a process per robot)",
    )
    parser.add_argument(
        "--command-phase",
        type=period_fraction,
        metavar="FRACTION",
        help="realtime: when in the control period each robot's command leaves, after its "
        "tick (python -m services.local_planner --command-phase; default 0.75, 0: at once)",
    )
    parser.add_argument(
        "--planner-replicas",
        type=positive_int,
        default=1,
        metavar="N",
        help="N global planner processes on the one plan key, each planning its share of the "
        "queries (global_planner.1, ...; default %(default)s)",
    )
    parser.add_argument(
        "--ros2", metavar="ENDPOINT",
        help="also bridge the robot to a ROS 2 system over rmw_zenoh (its router, e.g. "
        "tcp/127.0.0.1:7447): python -m services.ros2_bridge",
    )  # fmt: skip
    parser.add_argument(
        "--ros-domain", type=int, metavar="N", help="ROS domain id for --ros2 (default 0)"
    )
    parser.add_argument(
        "--sensor", choices=("ideal", "scan"),
        help="the simulated robot's sensor: exact (ideal) or a laser scan through the tracker",
    )  # fmt: skip
    parser.add_argument(
        "--foxglove", nargs="?", type=int, const=8765, metavar="PORT",
        help="serve the run live to Foxglove on ws://127.0.0.1:PORT (default 8765; needs "
        "the viz extra): python -m services.viz",
    )  # fmt: skip
    parser.add_argument(
        "--no-sim", action="store_true",
        help="with --ros2: no antnav simulator or map server; drive the ROS robot "
        "(its /map, /odom, /scan; goals on /goal_pose or antnav goal): antnav/up_ros2.py",
    )  # fmt: skip
    parser.add_argument("--timeout-s", type=float, help="wall-clock limit for the mission")
    parser.add_argument("--log-dir", help="folder for the services' logs")
    parser.add_argument("--json", action="store_true", help="print the outcome as JSON")
    parser.add_argument("--quiet", action="store_true", help="no live status line")


def service_arguments(
    args: argparse.Namespace, scenario: Path, record: Path | None, robots: Sequence[str] = ()
) -> dict[str, list[str]]:
    """Each service's own arguments (the bus arguments are added by the deployment); with
    ``robots`` (a fleet) one local planner per robot, ``local_planner.{robot}``, or one
    per ``--robots-per-process`` robots (:func:`antnav.up_fleet.planner_processes`)."""
    seed = [] if args.seed is None else ["--seed", str(args.seed)]
    tuning = (
        ["--planner-config", str(Path(args.planner_config).resolve())]
        if args.planner_config
        else []
    )
    clock = ["--realtime"] if args.realtime else ["--lockstep"]
    command_phase = getattr(args, "command_phase", None)
    phase = [] if command_phase is None else ["--command-phase", str(command_phase)]
    service_args: dict[str, list[str]] = {
        "map_server": ["--scenario", str(scenario)],
        "global_planner": [],
        "local_planner": [
            "--scenario",
            str(scenario),
            "--planner",
            args.planner,
            *seed,
            *tuning,
            *phase,
        ],
        "simulator": [
            "--scenario",
            str(scenario),
            *clock,
            *([] if _keeps_running(args) else ["--until-done"]),
            *(["--no-scenario-goal"] if args.no_goal else []),
            *(["--sensor", args.sensor] if getattr(args, "sensor", None) else []),
            "--missions",
            str(args.missions),
        ],
    }
    if record is not None:
        service_args["recorder"] = ["--output", str(record)]
        if args.viz_rate is not None:
            service_args["recorder"] += ["--viz-rate", f"{args.viz_rate:g}"]
    if getattr(args, "foxglove", None) is not None:
        service_args["viz"] = ["--port", str(args.foxglove)]
    if getattr(args, "ros2", None):
        domain = [] if args.ros_domain is None else ["--ros-domain", str(args.ros_domain)]
        service_args["ros2_bridge"] = ["--ros2", args.ros2, *domain]
    replicas = planner_replicas(args)
    if replicas:  # several global planners on one {ns}/plan (services/global_planner/replicas.py)
        del service_args["global_planner"]
        for name in replicas:
            service_args[global_planner_service(name)] = ["--replica", name]
    if robots:  # a fleet: one local planner process per robot, or per K robots
        planner_args = service_args.pop("local_planner")
        per_process = resolve_robots_per_process(args, len(robots))  # run() did: a number
        for process, hosted in planner_processes(robots, per_process).items():
            which = ["--robot", hosted[0]] if per_process <= 1 else ["--robots", ",".join(hosted)]
            service_args[process] = [*planner_args, *which]
    return service_args


def planner_replicas(args: argparse.Namespace) -> list[str]:
    """``--planner-replicas N`` > 1: the replicas' names, ``1`` .. ``N`` (none for one)."""
    count = getattr(args, "planner_replicas", 1)
    return [str(n) for n in range(1, count + 1)] if count > 1 else []


def _keeps_running(args: argparse.Namespace) -> bool:
    return bool(args.keep_running or args.no_goal)


def run(args: argparse.Namespace) -> int:
    from common.bus import BusError, TokenHolders, TypedSubscriber, open_local_hub
    from common.messages import MissionOutcome, NavigationStatus
    from sim.scenario import ScenarioError, load_scenario

    if args.no_sim:
        from antnav.up_ros2 import run_no_sim

        return run_no_sim(args)
    scenario_path = resolve_scenario(args.scenario)
    try:
        scenario = load_scenario(scenario_path)
    except ScenarioError as err:
        raise CliError("bad_scenario", str(err)) from None
    check_fleet_arguments(args, is_fleet=scenario.is_fleet)
    args.robots_per_process = resolve_robots_per_process(args, len(scenario.fleet()))
    if args.ros2 and args.secure:
        raise CliError("bad_argument", "--ros2 with --secure: not yet (the bridge has no user)")
    record = None
    if not args.no_record:
        record = Path(args.record) if args.record else default_recording_path(scenario.name)
        record.parent.mkdir(parents=True, exist_ok=True)
    recording = RecordingState()
    log_dir = Path(args.log_dir) if args.log_dir else default_log_dir()
    timeout_s = args.timeout_s or args.missions * max(120.0, 4.0 * scenario.time_limit_s)

    outcomes: queue.Queue[MissionOutcome] = queue.Queue()
    latest: dict[str, NavigationStatus] = {}

    with contextlib.ExitStack() as stack:
        if record is not None and not args.record:
            stack.callback(remove_if_empty, record)
        robots = [spec.name for spec in scenario.fleet()] if scenario.is_fleet else []
        processes = planner_processes(robots, args.robots_per_process)
        profile = secure_profile(args, stack, processes, planner_replicas(args))
        router_config = None if profile is None else str(profile.router_config)
        try:
            hub = stack.enter_context(
                open_local_hub(namespace=args.namespace, port=args.port, config_file=router_config)
            )
        except BusError as err:  # a port taken or out of range
            raise CliError("no_bus", f"antnav up: {err}", EXIT_BAD_INPUT) from None
        topics = hub.bus.topics
        own_args = service_arguments(args, scenario_path, record, robots)
        if profile is not None:
            for name in own_args:
                own_args[name] = [*own_args[name], "--config", str(profile.client_config(name))]
        deployment = Deployment.build(hub.bus.cli_args(), own_args, log_dir)
        names = ready_names(list(deployment.services), processes)  # in start order
        # The outcome only from the simulator, the status line only from the local planner:
        # a stranger's MissionOutcome must not end the run (common.bus.TokenHolders).
        simulators = TokenHolders(hub.session, topics, "simulator")
        planners = TokenHolders(hub.session, topics, "local_planner")
        status_sub = TypedSubscriber(
            hub.session,
            topics.nav_status,
            NavigationStatus,
            lambda m: latest.update(last=m),
            senders=planners,
        )
        outcome_sub = TypedSubscriber(
            hub.session, topics.outcome, MissionOutcome, outcomes.put, senders=simulators
        )
        fleet = (
            FleetOutcomes(hub.session, topics, robots, simulators, processes) if robots else None
        )
        if fleet is not None:
            stack.callback(fleet.close)
        try:
            # The recorder subscribes before anything is published, so it misses nothing
            # once-only (the first global path came before a slow recorder did).
            for first in ("recorder", "viz", "ros2_bridge"):  # they must see the first plan too
                if deployment.start_first(first):
                    wait_ready(hub.session, topics, [first], deployment, recording, args.quiet)
            deployment.start_all()
            wait_ready(hub.session, topics, names, deployment, recording, args.quiet)
            if fleet is not None:
                fleet.cpu.start(deployment.pids())
            say(args, f"antnav up: {', '.join(names)} ready; scenario {scenario.name}")
            deadline = time.monotonic() + timeout_s
            if fleet is not None:

                def check() -> None:
                    check_services(args, deployment, recording)

                fleet.wait(0 if args.no_goal else args.missions, deadline, check)
                if not _keeps_running(args):  # the missions' time (the simulator still runs)
                    fleet.cpu.stop(deployment.pids())
                if _keeps_running(args):
                    fleet.serve_goals(args, hub.bus.cli_args(), check)
            missions = [
                wait_outcome(
                    args, deployment, outcomes, latest, deadline - time.monotonic(), recording
                )
                for _ in range(0 if args.no_goal or fleet else args.missions)
            ]
            if _keeps_running(args) and fleet is None:
                if missions:
                    print_result(
                        args, mission_result(args, missions, record, recording, deployment, {})
                    )
                missions += serve_goals(args, deployment, hub.bus.cli_args(), outcomes, latest)
        finally:
            if fleet is not None:  # with goals at runtime: up to the stop
                fleet.cpu.stop(deployment.pids())
            exit_codes = _stop(deployment)
            for watcher in (status_sub, outcome_sub, simulators, planners):
                watcher.undeclare()
        recorder = deployment.services.get("recorder")
        if recorder is not None and exit_codes.get("recorder") not in (0, None):
            recording.note_failure(recorder, args.quiet)
    if fleet is not None:
        return fleet.report(args, record, recording, deployment, exit_codes)
    if not missions:  # --no-goal, and no goal came
        say(args, "antnav up: stopped; no mission ran")
        return EXIT_OK
    result = mission_result(args, missions, record, recording, deployment, exit_codes)
    print_result(args, result)
    if not result["reached"]:
        return EXIT_NO_RESULT
    return EXIT_RECORDING_FAILED if recording.error is not None else EXIT_OK


def _stop(deployment: Deployment) -> dict[str, int | None]:
    simulator = deployment.services.get("simulator")
    if simulator is not None:
        deployment.wait_exit("simulator", 5.0)  # it exits by itself after the outcome
    return deployment.stop_all()


__all__ = [
    "DEFAULT_SCENARIO",
    "EXIT_RECORDING_FAILED",
    "READY_TIMEOUT_S",
    "RECORDER_ERROR_PREFIX",
    "RecordingState",
    "add_arguments",
    "default_recording_path",
    "planner_replicas",
    "run",
    "service_arguments",
]
