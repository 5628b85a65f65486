"""Both DWA variants on random dynamic scenarios the planners have not seen.

    python -m benchmarks.random_scenarios --map paper-20x20-dynamic --count 40
    python -m benchmarks.random_scenarios --map paper-30x30-dynamic --count 15

The scenarios are :func:`sim.random_scenarios.random_scenario` (scenario k on the
shipped map's start and goal, seeded by k).  Prints one line per run and a Markdown
table: reached, collisions, stuck, mean length and time to goal over the runs that
arrived.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict

import numpy as np

from antnav.navigation import NavigationOutcome, navigate
from sim.random_scenarios import random_scenario
from sim.scenario import SCENARIO_DIR, load_scenario, with_sensor

VARIANTS = ("improved", "traditional")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.random_scenarios")
    parser.add_argument("--map", default="paper-20x20-dynamic", help="a shipped scenario's name")
    parser.add_argument("--count", type=int, default=40)
    parser.add_argument("--first", type=int, default=0, help="the first scenario number k")
    parser.add_argument("--sensor", choices=("ideal", "scan"), help="default: the scenario's")
    args = parser.parse_args(argv)

    base = with_sensor(load_scenario(SCENARIO_DIR / f"{args.map}.toml"), args.sensor)
    runs: dict[str, list[NavigationOutcome]] = defaultdict(list)
    for k in range(args.first, args.first + args.count):
        scenario = random_scenario(base, k)
        for variant in VARIANTS:
            outcome = navigate(scenario, variant, seed=k)  # type: ignore[arg-type]
            runs[variant].append(outcome)
            print(
                f"{scenario.name} {variant}: {len(scenario.moving_obstacles)} moving, "
                f"reached {outcome.reached}, collisions {outcome.collisions}, "
                f"{outcome.trajectory_length_m:.1f} m, {outcome.reason}",
                flush=True,
            )
    sensing = base.sensor.kind
    print(
        f"\n{args.count} random scenarios on {args.map} (k = {args.first}…), {sensing} sensing:\n"
    )
    print("| planner | reached | collisions | stuck / time limit | length (m) | time to goal (s) |")
    print("|---|---|---|---|---|---|")
    for variant in VARIANTS:
        outcomes = runs[variant]
        arrived = [o for o in outcomes if o.reached]
        collided = sum(o.collisions for o in outcomes)
        other = len(outcomes) - len(arrived) - sum(1 for o in outcomes if o.collisions)
        length = np.mean([o.trajectory_length_m for o in arrived]) if arrived else math.nan
        time_s = np.mean([o.time_to_goal_s for o in arrived]) if arrived else math.nan
        print(
            f"| {variant} DWA | {len(arrived)}/{len(outcomes)} | {collided} | {other} "
            f"| {length:.2f} | {time_s:.1f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
