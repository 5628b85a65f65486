"""Scenarios on a base that latches every command a period late, with and without latency
compensation: the CPU-saturated realtime machine, emulated deterministically in one process.

Run with ``python -m benchmarks.late_base [SCENARIO ...] [--warehouse ROBOTS --seeds 0,1]``
(default: every shipped scenario, single-robot and fleet; with ``--warehouse`` only the
warehouse fleets unless scenarios are named).  Each scenario runs three times
in lockstep (``antnav.fleet_mission.run_fleet_in_process``, the improved preset, seed 0):
``on time`` (each command drives the period after its odometry), ``late`` (every answer
comes after the next odometry, so the base drives each period on the command before) and
``compensated`` (late, and the planners plan from where the robot will be when their
command comes into force, :mod:`services.local_planner.latency`, as the realtime service
does).  The table gives robots reached, robots in contact (with a robot or an obstacle),
the smallest clearance and the makespan.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

from antnav.fleet_mission import FleetRun, run_fleet_in_process
from sim.random_fleet import random_fleet
from sim.scenario import SCENARIO_DIR, Scenario, load_scenario

MODES = {"on time": (False, False), "late": (True, False), "compensated": (True, True)}
"""Mode → (late_base, compensate)."""


def _row(name: str, mode: str, run: FleetRun, wall_s: float) -> str:
    robots = run.robots
    reached = sum(robot.outcome.reached for robot in robots)
    contacts = sum(robot.outcome.collisions > 0 for robot in robots)
    clearances = [
        r.outcome.min_clearance_m for r in robots if r.outcome.min_clearance_m is not None
    ]
    clearance = f"{min(clearances):.3f}" if clearances else "–"
    return (f"| {name} | {mode} | {reached}/{len(robots)} | {contacts} | {clearance} | "
            f"{run.makespan_s:.1f} | {wall_s:.0f} |")  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("scenarios", nargs="*", type=Path, help="scenario files (default: shipped)")
    parser.add_argument("--warehouse", type=int, default=0, help="also a random warehouse fleet")
    parser.add_argument("--seeds", default="0", help="the warehouse fleets' seeds, e.g. 0,1")
    args = parser.parse_args(argv)
    shipped = [
        *sorted(SCENARIO_DIR.glob("*.toml")),
        *sorted((SCENARIO_DIR / "fleet").glob("*.toml")),
    ]
    paths = args.scenarios or ([] if args.warehouse else shipped)
    runs: list[tuple[str, Scenario]] = [(path.stem, load_scenario(path)) for path in paths]
    for seed in (int(s) for s in args.seeds.split(",")) if args.warehouse else ():
        fleet = random_fleet("warehouse-64x64", args.warehouse, seed)
        runs.append((f"warehouse, {args.warehouse} robots, seed {seed}", fleet))
    print(f"machine: {os.cpu_count()} CPUs, {platform.processor() or platform.machine()}, "
          f"load {os.getloadavg()[0]:.2f}")  # fmt: skip
    print()
    print(
        "| scenario | base | reached | in contact | min clearance (m) | makespan (s) | wall (s) |"
    )
    print("|---|---|---:|---:|---:|---:|---:|")
    for name, scenario in runs:
        for mode, (late_base, compensate) in MODES.items():
            began = time.perf_counter()
            run = run_fleet_in_process(
                scenario, "improved", 0, wire=False, late_base=late_base, compensate=compensate
            )
            print(_row(name, mode, run, time.perf_counter() - began), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
