"""`antnav navigate --scenario FLEET.toml`: every robot of a fleet scenario in one world.

The JSON is one object ``{"robots": [{"name": ..., <every field of the single-robot
outcome>}, ...], "fleet": {"robots", "reached", "robot_collisions",
"obstacle_collisions", "makespan_s"}}``; the text summary is one line per robot
and the fleet's figures; ``--plot`` draws every robot in its own colour.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

import msgspec

from antnav import human
from antnav.errors import EXIT_NO_RESULT, EXIT_OK, CliError

if TYPE_CHECKING:
    from antnav.navigation import FleetOutcome
    from sim.scenario import Scenario


def run_fleet(args: argparse.Namespace, scenario: Scenario) -> int:
    """``antnav navigate`` for a fleet scenario; exit 0 when every robot with a goal
    reached it."""
    from antnav.navigate_command import finite_or_none, navigation_json, planner_config

    if args.animate:
        raise CliError("bad_argument", "--animate draws one robot: use --plot for a fleet")
    config, planner = planner_config(args.planner_config, args.planner)
    outcome = _navigate(scenario, planner, args.seed, config)
    if args.plot:
        _plot(scenario, outcome, args.plot)
    if args.json:
        robots = [
            {"name": name, **navigation_json(scenario.for_robot(name), run)}
            for name, run in outcome.robots
        ]
        payload = finite_or_none({"robots": robots, "fleet": outcome.fleet_json()})
        sys.stdout.write(msgspec.json.encode(payload).decode() + "\n")
    else:
        _print_summary(scenario, outcome)
    with_goals = {spec.name for spec in scenario.fleet() if spec.goal is not None}
    arrived = {name for name, run in outcome.robots if run.reached}
    return EXIT_OK if with_goals <= arrived else EXIT_NO_RESULT


def _navigate(scenario: Scenario, planner: str, seed: int | None, config: object) -> FleetOutcome:
    from antnav.navigation import navigate_fleet
    from sim.scenario import ScenarioError

    try:
        return navigate_fleet(scenario, planner, seed, config=config)  # type: ignore[arg-type]
    except ScenarioError as err:
        raise CliError("bad_scenario", str(err)) from None


def _plot(scenario: Scenario, outcome: FleetOutcome, out: str) -> None:
    from antnav.navigate_command import added_cells, obstacle_routes
    from antnav.plotting import plot_fleet
    from sim.scenario import scenario_grid

    title = (
        f"{scenario.name}: {outcome.reached} of {len(outcome.robots)} robots reached, "
        f"makespan {outcome.makespan_s:.1f} s"
    )
    try:
        plot_fleet(
            scenario_grid(scenario), outcome.robots, out, title=title,
            added_cells=added_cells(scenario), obstacle_routes=obstacle_routes(scenario),
        )  # fmt: skip
    except (OSError, ValueError) as err:
        raise CliError(
            "bad_output", f"cannot write plot {out}: {' '.join(str(err).split())}"
        ) from None


def _print_summary(scenario: Scenario, outcome: FleetOutcome) -> None:
    first = outcome.robots[0][1]
    print(f"scenario             {scenario.name} ({first.planner} DWA, seed {first.seed}), "
          f"{len(outcome.robots)} robots")  # fmt: skip
    width = max(len(name) for name, _ in outcome.robots)
    for name, run in outcome.robots:
        when = f" in {run.time_to_goal_s:.1f} s" if run.time_to_goal_s is not None else ""
        status = "reached" if run.reached else run.reason
        print(f"  {name:<{width}}  {status}{when}, {human.metres(run.trajectory_length_m)}")
    print(
        f"fleet                {outcome.reached} of {len(outcome.robots)} reached, "
        f"{outcome.robot_collisions} robot and {outcome.obstacle_collisions} obstacle "
        f"collisions, makespan {outcome.makespan_s:.1f} s (simulated)"
    )
