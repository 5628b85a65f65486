"""Both DWA variants on random dynamic scenarios the planners have not seen.

    python -m benchmarks.random_scenarios --map paper-20x20-dynamic --count 40
    python -m benchmarks.random_scenarios --map paper-30x30-dynamic --count 15

Scenario k (``numpy.random.default_rng(1000 + k)``) keeps the map, start and
goal of the shipped one and replaces its dynamics:

* 1–2 grey-cell clusters (one or two cells) on the A* path, present from the
  start but unknown to the planners until sensed, each kept only if the goal
  stays reachable;
* 1–3 moving obstacles (disc or square, 0.25–0.45 m, 0.2–0.5 m/s) going back
  and forth at a random phase on a straight route of up to 9 free cells that
  crosses the A* path, with no route end within 3 cells of the start or 2 of
  the goal.

Prints one line per run and a Markdown table: reached, collisions, stuck,
mean length and time to goal over the runs that arrived.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict

import msgspec
import numpy as np

from antnav.navigation import NavigationOutcome, navigate
from common.grid import Cell, OccupancyGrid
from services.global_planner.astar import astar
from sim.scenario import (
    SCENARIO_DIR,
    AddedCellsSpec,
    MovingObstacleSpec,
    Scenario,
    load_scenario,
    scenario_grid,
)

ROUTE_HALF_CELLS = 5
VARIANTS = ("improved", "traditional")


def _free_run(blocked: np.ndarray, cell: Cell, step: Cell, cells: int) -> Cell:
    """The last free cell of up to ``cells`` cells from ``cell`` in direction ``step``."""
    r, c = cell
    for _ in range(cells - 1):
        nr, nc = r + step[0], c + step[1]
        inside = 0 <= nr < blocked.shape[0] and 0 <= nc < blocked.shape[1]
        if not inside or blocked[nr, nc]:
            break
        r, c = nr, nc
    return (r, c)


def random_scenario(base: Scenario, k: int) -> Scenario:
    """Scenario ``k`` on ``base``'s map (see the module docstring)."""
    rng = np.random.default_rng(1000 + k)
    blocked = scenario_grid(base).blocked.copy()
    start_row, start_col = base.start.cell or (0, 0)
    start = (int(start_row), int(start_col))
    goal = (int(base.goal.cell[0]), int(base.goal.cell[1]))
    path = astar(OccupancyGrid(blocked), start, goal)
    assert path is not None, f"{base.name}: no path"
    added = []
    for _ in range(int(rng.integers(1, 3))):
        i = int(rng.integers(4, len(path) - 4))
        cells = [path[i]] + ([path[i + 1]] if rng.random() < 0.5 else [])
        trial = blocked.copy()
        for cell in cells:
            trial[cell] = True
        if astar(OccupancyGrid(trial), start, goal) is None:
            continue
        blocked = trial
        added.append(AddedCellsSpec(time_s=0.0, cells=[(int(r), int(c)) for r, c in cells]))
    moving = []
    for _ in range(int(rng.integers(1, 4))):
        crossing = path[int(rng.integers(3, len(path) - 3))]
        step = [(0, 1), (1, 0)][int(rng.integers(0, 2))]
        a = _free_run(blocked, crossing, step, ROUTE_HALF_CELLS)
        b = _free_run(blocked, crossing, (-step[0], -step[1]), ROUTE_HALF_CELLS)
        near_start = min(math.dist(a, start), math.dist(b, start)) < 3
        near_goal = min(math.dist(a, goal), math.dist(b, goal)) < 2
        if a == b or near_start or near_goal:
            continue
        moving.append(
            MovingObstacleSpec(
                shape=("disc", "square")[int(rng.integers(0, 2))],
                size_m=float(rng.uniform(0.25, 0.45)),
                speed_mps=float(rng.uniform(0.2, 0.5)),
                route_cells=[a, b],
                mode="pingpong",
                phase_s=float(rng.uniform(0.0, 20.0)),
            )
        )
    return msgspec.structs.replace(
        base, name=f"{base.name}-random{k}", added_cells=added, moving_obstacles=moving,
        time_limit_s=300.0,
    )  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.random_scenarios")
    parser.add_argument("--map", default="paper-20x20-dynamic", help="a shipped scenario's name")
    parser.add_argument("--count", type=int, default=40)
    parser.add_argument("--first", type=int, default=0, help="the first scenario number k")
    args = parser.parse_args(argv)

    base = load_scenario(SCENARIO_DIR / f"{args.map}.toml")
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
    print(f"\n{args.count} random scenarios on {args.map} (k = {args.first}…):\n")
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
