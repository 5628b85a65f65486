"""`python -m services.simulator --scenario FILE|NAME`: the world as its own process.

Owns the clock (protocol step 3 and the tick loop).  Start-up: load the
scenario (``--phase-seed K`` draws the moving obstacles' phases with
``sim.scenario.randomized_phases``), subscribe to ``{ns}/{robot}/cmd_vel`` and
``{ns}/{robot}/nav_status`` and to the local planner's liveliness, declare the
``simulator`` token, wait for the ``local_planner`` token.

A mission drives to one goal (:mod:`services.simulator.service`; the clocks in
:mod:`services.simulator.ticking`):

1. *probe*: publish the current tick (tick 0 of the scenario's world for its
   missions); once a status shows the local planner has it, announce the scenario's
   goal on ``{ns}/{robot}/goal`` (``--no-scenario-goal``: no announcement — the
   world waits, paused, its tick published again every 0.5 s, for a goal from
   outside, e.g. ``antnav goal``, and drives to it from where the robot stands).
   The local planner asks for its first plan and answers
   ``NavigationStatus(status="ready", goal_id=..., initial_heading_rad=...)`` — or,
   when its first plan failed for good, a final status: the mission then ends at
   once and its outcome is published (``reached`` false, that reason, no step);
2. on a world not stepped yet, rebuild it with that heading (None: the
   scenario's) and publish the tick again — the first tick the local planner
   answers;
3. ``--lockstep`` (default): for each tick wait for the local planner's
   ``VelocityCommand`` and ``NavigationStatus`` of that tick (or a final
   status), up to ``--deadline-s`` (``--first-deadline-s`` for tick 0 and the
   probe); on the deadline step with no new command (the base's timeout
   brakes the robot) and count a missed tick.  When the local planner's token
   goes (it crashed, or froze for a lease), the simulator steps on without
   commands, at once, until the robot is at rest — what a real base does: the
   last command holds for the command timeout (0.5 s), then the robot brakes
   — and then the clock stands still (no deadline runs) until the local
   planner is back.  When it comes back it gets the goal again (it lost it),
   and on a ``ready`` status in the middle of a mission the simulator
   publishes the current tick again.
   ``--realtime``: tick every control period of wall time (divided by
   ``--speed``) with the newest command (stamped with the tick it answers, so
   the base's timeout applies, whether the local planner is there or not).  A
   simulator that fell more than a period behind (it was frozen, or starved of
   CPU) starts its schedule again from now instead of racing through the
   missed ticks;
4. at the end (goal reached, stuck, canceled, collision, time limit, or a new goal
   preempting it) publish the final ``GroundTruth`` and the ``MissionOutcome`` on
   ``{ns}/{robot}/outcome`` (:class:`services.simulator.core.SimulatorCore`: the
   values of ``antnav navigate --json`` plus ``goal_id`` and ``reason_code``).
   ``--missions N`` runs the scenario N times back to back (each a new world from
   tick 0, its goal announced).  With ``--until-done`` exit 0 after the last;
   otherwise stay up, the world paused, serving goals from outside.

A fleet scenario (``[[robots]]``) is served by
:mod:`services.simulator.fleet_service`: every robot's keys ``{ns}/{name}/...`` in one
world, on one clock, lockstep or ``--realtime``; goals at runtime address one robot
(``{ns}/{name}/goal``) and start its next mission while the others go on;
``--no-scenario-goal`` starts every robot standing, waiting for its goal.

``ServiceStatus`` on ``{ns}/status/simulator`` twice a second carries the bus
counters plus ``tick``, ``missed_ticks``, ``missions``, ``resent_ticks``,
``goals_resent`` (the active goal sent again because the local planner answered
``idle``: it lost the goal, e.g. while it reconnected), ``ticks_without_planner``
(lockstep: stepped while the local planner was gone), ``late_restarts``
(realtime: schedules started again after a stall) and ``cmd_interval_p50_ms`` /
``cmd_interval_p99_ms`` (wall time between two velocity commands of a mission as they
arrived, :mod:`services.simulator.pacing`; a fleet's per robot, ``...:NAME``, and its
``missed_ticks:NAME``: in realtime the ticks a robot drove on its previous command
because the new one came after the step) and ``late_commands`` (``...:NAME``; realtime:
commands that came into force a period or more after their tick — a planner that fell
behind, whose every later command is then a period late too).

A restarted simulator starts the scenario again from its start (nothing of the
world survives a crash); the local planner, which forgot the old mission when
the token went, plans the new one from the start pose.

Exit status: 0 after the mission with ``--until-done`` or after SIGINT/SIGTERM,
1 if the bus cannot be joined, 2 for bad arguments or an unusable scenario.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

from common.arguments import positive_float, positive_int
from common.bus import (
    BusCounters,
    BusOptions,
    add_bus_arguments,
    declare_alive,
    describe,
    install_signal_handlers,
    open_session,
    options_from_args,
)
from common.heap import freeze_startup_heap
from common.messages import (
    MissionOutcome,
)
from common.process_exit import exit_process
from common.service_main import service_main
from common.service_status import StatusReporter
from services.simulator.service import SimulatorService

if TYPE_CHECKING:
    from sim.scenario import Scenario

SERVICE = "simulator"
DEFAULT_DEADLINE_S = 2.0
DEFAULT_FIRST_DEADLINE_S = 60.0
"""Tick 0 (and the probe before it) holds the first plan and the first step."""
FLUSH_S = 0.2
"""Pause before closing the session after the outcome, so it leaves the process."""

log = logging.getLogger("antnav.simulator")


def build_parser() -> argparse.ArgumentParser:
    from common.arguments import non_negative_int

    parser = argparse.ArgumentParser(
        prog="python -m services.simulator",
        description="Simulate the scenario's world and robot; publish the clock, odometry, "
        "sensed obstacles and ground truth; step on the local planner's commands.",
        allow_abbrev=False,
    )
    parser.add_argument(
        "--scenario",
        required=True,
        help="scenario TOML file, or the name of a shipped one (e.g. paper-20x20-dynamic)",
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep", action="store_true", help="advance on each tick's command (default)"
    )
    mode.add_argument("--realtime", action="store_true", help="advance with the wall clock")
    parser.add_argument(
        "--speed",
        type=positive_float,
        default=1.0,
        help="realtime: simulated seconds per wall second (default %(default)s)",
    )
    parser.add_argument(
        "--deadline-s",
        type=positive_float,
        default=DEFAULT_DEADLINE_S,
        help="lockstep: wall time a tick waits for its command (default %(default)s)",
    )
    parser.add_argument(
        "--first-deadline-s",
        type=positive_float,
        default=DEFAULT_FIRST_DEADLINE_S,
        help="lockstep: the same for the probe and tick 0 (default %(default)s)",
    )
    parser.add_argument(
        "--until-done", action="store_true", help="exit 0 once the mission outcome is published"
    )
    parser.add_argument(
        "--missions",
        type=positive_int,
        default=1,
        metavar="N",
        help="run the scenario N times back to back, each a new mission from tick 0 with the "
        "scenario's goal (default %(default)s); with --no-scenario-goal: the number of goals "
        "--until-done waits for",
    )
    parser.add_argument(
        "--no-scenario-goal",
        action="store_true",
        help="do not send the scenario's goal: the world waits (its clock stopped) for goals "
        "on {ns}/{robot}/goal (antnav goal); in a fleet every robot stands until a goal "
        "comes on its own {ns}/{name}/goal (antnav goal --robot NAME)",
    )
    parser.add_argument(
        "--phase-seed",
        type=non_negative_int,
        metavar="K",
        help="start the moving obstacles at random phases (sim.scenario.randomized_phases)",
    )
    parser.add_argument(
        "--sensor", choices=("ideal", "scan"),
        help="the robot's sensor: exact (ideal) or a simulated laser scan through the tracker "
        "(scan, sim/scan_sensor.py); default: the scenario's [sensor] table",
    )  # fmt: skip
    add_bus_arguments(parser)
    return parser


def run(args: argparse.Namespace, options: BusOptions, scenario: object) -> int:
    """Run the mission (and idle, without ``--until-done``) until done or signalled."""
    from sim.scenario import Scenario

    assert isinstance(scenario, Scenario)
    if scenario.is_fleet:
        return run_fleet(args, options, scenario)
    topics = options.topics
    shutdown = install_signal_handlers()
    with open_session(options) as session:
        counters = BusCounters()
        service = SimulatorService(session, topics, scenario, args, shutdown, counters)
        extra = service.status_counters
        try:
            with (  # the token outlives the last status: a reader trusting the token takes it
                declare_alive(session, topics, SERVICE),
                StatusReporter(session, topics, SERVICE, counters, extra) as status,
            ):
                freeze_startup_heap()
                status.set_state("ready")
                log.info(
                    "%s, %s (%s)", getattr(scenario, "name", "?"), service.mode, describe(options)
                )
                outcome = serve_missions(service, args)
                if args.until_done and outcome is not None:
                    time.sleep(FLUSH_S)
        finally:
            service.close()
    return 0


def run_fleet(args: argparse.Namespace, options: BusOptions, scenario: Scenario) -> int:
    """A fleet scenario (:mod:`services.simulator.fleet_service`): ``--missions`` fleet
    missions (none with ``--no-scenario-goal``), then (without ``--until-done``) goals
    from outside, robot by robot, in the same world."""
    from services.simulator.fleet_service import FleetSimulatorService

    topics = options.topics
    shutdown = install_signal_handlers()
    with open_session(options) as session:
        counters = BusCounters()
        service = FleetSimulatorService(session, topics, scenario, args, shutdown, counters)
        try:
            with (
                declare_alive(session, topics, SERVICE),  # outlives the last status
                StatusReporter(
                    session, topics, SERVICE, counters, service.status_counters
                ) as status,
            ):
                freeze_startup_heap()
                status.set_state("ready")
                log.info("%s, a fleet of %d, %s (%s)", scenario.name, len(service.links),
                         service.mode, describe(options))  # fmt: skip
                service.serve(
                    args.missions,
                    scenario_goals=not args.no_scenario_goal,
                    until_done=args.until_done,
                )
                if args.until_done and not shutdown.is_set():
                    time.sleep(FLUSH_S)
        finally:
            service.close()
    return 0


def serve_missions(service: SimulatorService, args: argparse.Namespace) -> MissionOutcome | None:
    """The scenario's missions (``--missions``, each from its start with its goal, unless
    ``--no-scenario-goal``), then goals from outside in the same world, until
    ``--until-done`` is satisfied or shutdown; the last outcome."""
    scenario_runs = outcomes = 0
    outcome: MissionOutcome | None = None
    while not service.shutdown.is_set():
        if args.until_done and (
            outcomes >= args.missions if args.no_scenario_goal else scenario_runs >= args.missions
        ):
            break
        if (
            service.mailbox.pending_goal is None
            and not args.no_scenario_goal
            and scenario_runs < args.missions
        ):
            scenario_runs += 1
            outcome = service.run_mission()
        else:
            outcome = service.serve_goal()
        if outcome is None:
            break
        outcomes += 1
        log.info(
            "outcome %d (goal %s): reached %s, %s, %d steps, %.2f m",
            outcomes, outcome.goal_id, outcome.reached, outcome.reason, outcome.steps,
            outcome.trajectory_length_m,
        )  # fmt: skip
    return outcome


def main(argv: Sequence[str] | None = None) -> int:
    from sim.scenario import ScenarioError

    return service_main(
        SERVICE, argv, build_parser(), _setup, lambda args, prepared: run(args, *prepared),
        input_errors=(ScenarioError,),
    )  # fmt: skip


def _setup(args: argparse.Namespace) -> tuple[BusOptions, object]:
    """Bus options and the scenario, every problem found now, as one line."""
    from sim.scenario import build_fleet, build_world, randomized_phases, with_sensor
    from sim.shipped import load_named_scenario

    options = options_from_args(args)
    scenario = with_sensor(load_named_scenario(args.scenario), args.sensor)
    if args.phase_seed is not None:
        scenario = randomized_phases(scenario, args.phase_seed)
    if scenario.is_fleet:
        build_fleet(scenario)
    else:
        build_world(scenario)
    return options, scenario


if __name__ == "__main__":
    exit_process(main())
