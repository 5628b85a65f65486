"""`python -m services.local_planner [--robot-config FILE.toml]`: the DWA local planner.

Waits for a map on ``{ns}/map`` and a goal on ``{ns}/{robot}/goal``
(``antnav.NavigationGoal``; ``antnav goal`` sends one) and drives to it: asks
``{ns}/plan`` for global plans and answers each ``Odometry`` with a
``VelocityCommand``, a ``LocalPlan`` and a ``NavigationStatus`` naming the goal
(:mod:`services.local_planner.service`).  A new goal preempts the current one;
``{ns}/{robot}/goal/cancel`` cancels it.

The robot's limits, footprint, sensor range and control period come from
``--robot-config`` (:mod:`services.local_planner.robot_file`), or from a scenario's
``[robot]`` table with ``--scenario`` (a TOML file or a shipped scenario's name; only its
robot, sensor range, period and seed are used, never its goal; of a fleet scenario, the
robot named by ``--robot``), else the paper's robot.  A robot other than the default
announces itself as ``local_planner.{robot}`` (one local planner process per robot, or
``--robots r1,r2,...`` of a fleet scenario: several robots' local planners in this one
process, each with its own keys, token, status and session, see
:mod:`services.local_planner.process`).

Exit status: 0 after SIGINT/SIGTERM, 1 if the bus cannot be joined, 2 for bad
arguments or an unusable robot file or scenario (one line on stderr).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING

from common.arguments import non_negative_int, period_fraction, positive_float
from common.bus import BusOptions, add_bus_arguments, options_from_args
from common.process_exit import exit_process
from common.service_main import service_main
from services.local_planner.command_release import COMMAND_PHASE

if TYPE_CHECKING:
    from services.local_planner.core import LocalPlannerSettings

SERVICE = "local_planner"


def build_parser() -> argparse.ArgumentParser:
    from services.global_planner.planner import ALGORITHMS

    parser = argparse.ArgumentParser(
        prog="python -m services.local_planner",
        description="Follow global plans with the DWA: odometry in, velocity commands out.",
        allow_abbrev=False,
    )
    robot = parser.add_mutually_exclusive_group()
    robot.add_argument(
        "--robot-config",
        metavar="FILE.toml",
        help="the robot's limits, footprint, sensor range and control period "
        "(default: the paper's robot)",
    )
    robot.add_argument(
        "--scenario",
        help="take the robot from this scenario TOML file or shipped scenario "
        "(e.g. paper-20x20-dynamic); goals still come from the bus",
    )
    parser.add_argument(
        "--planner",
        choices=("traditional", "improved"),
        default="improved",
        help="DWA variant (default %(default)s)",
    )
    parser.add_argument(
        "--planner-config",
        metavar="FILE.toml",
        help="the local planner's tuning (antnav config --defaults prints every field); "
        "its variant replaces --planner",
    )
    parser.add_argument(
        "--global-algorithm",
        choices=ALGORITHMS,
        default="improved-aco",
        help="algorithm asked of the global planner (default %(default)s)",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, help="planning seed (default: the scenario's, else 0)"
    )
    parser.add_argument(
        "--plan-timeout-s",
        type=positive_float,
        default=10.0,
        help="how long one plan query waits for its answer (default %(default)s)",
    )
    parser.add_argument(
        "--first-plan-patience-s",
        type=positive_float,
        default=30.0,
        help="how long a mission's first plan is asked again while it fails transiently "
        "(no global planner, no answer) before the mission ends stuck (default %(default)s)",
    )
    parser.add_argument(
        "--replan-patience-s",
        type=positive_float,
        default=120.0,
        help="the same for replans failing one after the other (default %(default)s)",
    )
    parser.add_argument(
        "--command-phase",
        type=period_fraction,
        default=COMMAND_PHASE,
        metavar="FRACTION",
        help="in realtime, send each velocity command this fraction of the control period "
        "after its tick (the base latches it at the next boundary; a step that ends later "
        "sends at once); 0 sends every command as soon as it is ready (default %(default)s)",
    )
    parser.add_argument(
        "--robots",
        type=_robot_names,
        metavar="NAME,NAME,...",
        help="host these robots of the --scenario fleet in this one process, each as its own "
        "local_planner.NAME (its keys, token and status, one session each; one kernel "
        "warm-up for all); instead of --robot",
    )
    add_bus_arguments(parser)
    return parser


class RobotsError(ValueError):
    """``--robots`` that cannot be served (no fleet scenario, an unknown or repeated name)."""


def _robot_names(text: str) -> tuple[str, ...]:
    names = tuple(name.strip() for name in text.split(","))
    if not all(names):
        raise argparse.ArgumentTypeError(f"{text!r}: give robot names separated by commas")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"{text!r}: a robot is named twice")
    return names


def main(argv: Sequence[str] | None = None) -> int:
    from services.local_planner.config.files import PlannerConfigError
    from services.local_planner.process import run
    from services.local_planner.robot_file import RobotFileError
    from sim.scenario import ScenarioError

    return service_main(
        SERVICE, argv, build_parser(), _setup, lambda args, prepared: run(args, *prepared),
        input_errors=(ScenarioError, RobotFileError, PlannerConfigError, RobotsError),
    )  # fmt: skip


def _setup(args: argparse.Namespace) -> tuple[BusOptions, list[LocalPlannerSettings]]:
    """Bus options and the planner settings of each robot hosted (``--robot``'s, or each
    of ``--robots``); no standing goal: goals come from the bus."""
    import dataclasses

    from common.topics import DEFAULT_ROBOT
    from services.local_planner.config.files import load_planner_config

    options = options_from_args(args)
    config = load_planner_config(args.planner_config) if args.planner_config else None
    robots = [options.robot]
    if args.robots:
        if args.scenario is None:
            raise RobotsError("--robots NAME,...: give the fleet's --scenario too")
        if options.robot != DEFAULT_ROBOT:
            raise RobotsError("give --robot NAME or --robots NAME,..., not both")
        robots = list(args.robots)
    hosted = []
    for robot in robots:
        dataclasses.replace(options, robot=robot)  # the name is a key segment (TopicError)
        settings = _settings(args, robot)
        if config is not None:
            settings = dataclasses.replace(settings, variant=config.variant, planner_config=config)
        hosted.append(settings)
    return options, hosted


def _settings(args: argparse.Namespace, robot_name: str) -> LocalPlannerSettings:
    """The robot from ``--scenario``, ``--robot-config`` or the paper's."""
    from services.local_planner.core import LocalPlannerSettings
    from services.local_planner.robot_file import RobotFile, load_robot_file
    from sim.scenario import ScenarioError
    from sim.shipped import load_named_scenario

    if args.scenario is not None:
        scenario = load_named_scenario(args.scenario)
        fleet = tuple(spec.name for spec in scenario.fleet()) if scenario.is_fleet else ()
        if scenario.is_fleet:  # the robot of this name (--robot)
            try:
                scenario = scenario.for_robot(robot_name)
            except KeyError as err:
                raise ScenarioError(
                    str(args.scenario), "robots", robot_name, f"{err.args[0]}: pass --robot NAME"
                ) from None
        return LocalPlannerSettings.from_scenario(
            scenario,
            args.planner,
            algorithm=args.global_algorithm,
            seed=args.seed,
            robot=robot_name,
            standing_goal=False,
            fleet=fleet,
        )
    robot = load_robot_file(args.robot_config) if args.robot_config else RobotFile()
    return LocalPlannerSettings(
        goal=None,
        limits=robot.limits(),
        variant=args.planner,
        algorithm=args.global_algorithm,
        seed=args.seed or 0,
        control_period_s=robot.control_period_s,
        robot=robot_name,
        detection_radius_m=robot.detection_radius_m,
    )


if __name__ == "__main__":
    exit_process(main())
