"""`python -m services.local_planner --scenario FILE|NAME`: the DWA local planner on the bus.

Takes the goal, the robot's limits and the control period from the scenario
(``--scenario``: a TOML file or a shipped scenario's name, as ``antnav
navigate`` resolves it), gets the map from ``{ns}/map``, asks ``{ns}/plan`` for
global plans and answers each ``Odometry`` of the simulator with a
``VelocityCommand``, a ``LocalPlan`` and a ``NavigationStatus``
(:mod:`services.local_planner.service`; the protocol's startup step 4 and tick
loop).

Exit status: 0 after SIGINT/SIGTERM, 1 if the bus cannot be joined, 2 for bad
arguments or an unusable scenario (one line on stderr).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from common.arguments import non_negative_int, positive_float
from common.bus import BusOptions, add_bus_arguments, options_from_args
from common.service_main import service_main

SERVICE = "local_planner"


def build_parser() -> argparse.ArgumentParser:
    from services.global_planner.planner import ALGORITHMS

    parser = argparse.ArgumentParser(
        prog="python -m services.local_planner",
        description="Follow global plans with the DWA: odometry in, velocity commands out.",
        allow_abbrev=False,
    )
    parser.add_argument(
        "--scenario",
        required=True,
        help="scenario TOML file, or the name of a shipped one (e.g. paper-20x20-dynamic)",
    )
    parser.add_argument(
        "--planner",
        choices=("traditional", "improved"),
        default="improved",
        help="DWA variant (default %(default)s)",
    )
    parser.add_argument(
        "--global-algorithm",
        choices=ALGORITHMS,
        default="improved-aco",
        help="algorithm asked of the global planner (default %(default)s)",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, help="planning seed (default: the scenario's `seed`)"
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
    add_bus_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from services.local_planner.service import run
    from sim.scenario import ScenarioError

    return service_main(
        SERVICE, argv, build_parser(), _setup, lambda args, prepared: run(args, *prepared),
        input_errors=(ScenarioError,),
    )  # fmt: skip


def _setup(args: argparse.Namespace) -> tuple[BusOptions, object]:
    """Bus options and the planner settings from the scenario."""
    from services.local_planner.core import LocalPlannerSettings
    from sim.shipped import load_named_scenario

    options = options_from_args(args)
    settings = LocalPlannerSettings.from_scenario(
        load_named_scenario(args.scenario),
        args.planner,
        algorithm=args.global_algorithm,
        seed=args.seed,
        robot=options.robot,
    )
    return options, settings


if __name__ == "__main__":
    sys.exit(main())
