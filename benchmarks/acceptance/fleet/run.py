"""Run the fleet acceptance scenarios (``benchmarks/acceptance/fleet/*.toml``) in-process.

``nice -n 5 .venv/bin/python benchmarks/acceptance/fleet/run.py [NAME ...]`` runs each
scenario (or the named ones) once, every robot in this process in lockstep with the
improved DWA and the scenario's seed (``antnav.navigation.navigate_fleet``, what
``antnav navigate --scenario FILE --json`` runs), and prints one markdown row per
scenario: robots reached, robot–robot and obstacle collisions (robots whose mission
ended in contact), makespan, and the wall time of the run.  Exit status 1 if any robot
did not reach its goal or collided.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> int:
    from antnav.navigation import navigate_fleet
    from sim.scenario import load_scenario

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="scenario names (default: every file here)")
    args = parser.parse_args(argv)
    paths = [HERE / f"{name}.toml" for name in args.names] or sorted(HERE.glob("*.toml"))
    print(
        "| scenario | robots | reached | robot–robot / obstacle collisions "
        "| makespan (s) | wall (s) |"
    )
    print("|---|---:|---:|---|---:|---:|")
    failed = False
    for path in paths:
        scenario = load_scenario(path)
        started = time.perf_counter()
        fleet = navigate_fleet(scenario)
        wall_s = time.perf_counter() - started
        robots = len(fleet.robots)
        failed |= bool(fleet.reached < robots or fleet.robot_collisions)
        failed |= bool(fleet.obstacle_collisions)
        print(
            f"| `{scenario.name}` | {robots} | {fleet.reached}/{robots} "
            f"| {fleet.robot_collisions} / {fleet.obstacle_collisions} "
            f"| {fleet.makespan_s:.1f} | {wall_s:.1f} |",
            flush=True,
        )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
