"""Runtime of the compiled ACO against its plain-Python reference, and growth with map size.

Run: ``python -m benchmarks.aco_runtime`` (``make bench``).

For every map (the shipped 20×20 and 30×30 maps, two MovingAI maps when
``tests/data/movingai`` is there, and seeded random maps of :data:`GENERATED_SIZES`
with 20% of the cells blocked, like MovingAI's ``random-64-64-20``) the start and goal
are the free cells nearest two opposite corners that A* can join.  Then, for the traditional and
the improved ACO with the paper's parameters (section 5.1: T=100, N=50, α=1,
β=5, λ=0.3, ρ=2.6, σ=0.6, Q=10):

* the whole plan (``services.global_planner.planner.plan``: A* seed, tables,
  colony) is timed over several seeds with the JIT already warm, median kept;
* the plain-Python colony (``aco_reference.run_colony_reference``) is far too
  slow for T=100, so it runs only the first few iterations (``--ref-iterations``,
  one on maps of more than ``--big-map-cells`` cells).  The compiled colony
  (``aco_kernel.run_colony``) runs exactly the same iterations on the same
  tables with the same seed, so both do the same work draw for draw (the
  benchmark checks the two histories agree), and the speed-up is the ratio of
  those two times.  Early iterations cost more than late ones (the ants still
  wander), so the T=100 per-iteration time is shown separately.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from common.data import paper_map_path
from common.grid import Cell, OccupancyGrid
from common.map_formats import load_map
from services.global_planner.aco import initial_pheromone
from services.global_planner.aco_kernel import allowed_moves, heuristic_table, run_colony
from services.global_planner.aco_params import ACOParams
from services.global_planner.aco_reference import run_colony_reference
from services.global_planner.astar import astar
from services.global_planner.planner import params_for, plan, warm_up
from services.global_planner.rng import seed_state

SHARED_MAPS = Path(__file__).resolve().parents[1] / "tests" / "data" / "movingai"
MOVINGAI_MAPS = ("random-64-64-20.map", "maze-128-128-10.map")
GENERATED_SIZES = (256, 512)
"""Sides of the generated random maps (issue 13: a 256×256 and a 512×512 row)."""
GENERATED_DENSITY = 0.2
GENERATED_SEED = 0


def generated_map(size: int) -> OccupancyGrid:
    """A seeded random map: each cell blocked with probability :data:`GENERATED_DENSITY`."""
    rng = np.random.default_rng(GENERATED_SEED + size)
    return OccupancyGrid(rng.random((size, size)) < GENERATED_DENSITY)


ALGORITHMS = {"improved-aco": "improved ACO", "aco": "traditional ACO"}


@dataclass(frozen=True)
class Case:
    name: str
    grid: OccupancyGrid
    start: Cell
    goal: Cell
    astar_length: float

    @property
    def cells(self) -> int:
        return self.grid.rows * self.grid.cols


@dataclass(frozen=True)
class Row:
    case: Case
    algorithm: str
    run_ms: float
    length: float
    ref_iterations: int
    numba_ref_ms_per_iter: float
    python_ms_per_iter: float


def corner_endpoints(grid: OccupancyGrid) -> tuple[Cell, Cell]:
    """Free cells nearest the top-left and bottom-right corners that A* can join."""
    free = np.argwhere(~grid.blocked)
    if free.size == 0:
        raise ValueError("map has no free cell")

    def nearest(corner: tuple[int, int]) -> list[Cell]:
        d = np.hypot(free[:, 0] - corner[0], free[:, 1] - corner[1])
        return [(int(r), int(c)) for r, c in free[np.argsort(d, kind="stable")]]

    starts = nearest((0, 0))
    goals = nearest((grid.rows - 1, grid.cols - 1))
    for start in starts[:20]:
        for goal in goals[:200]:
            if astar(grid, start, goal) is not None:
                return start, goal
    raise ValueError("no reachable pair of cells near opposite corners")


def load_cases() -> list[Case]:
    grids: list[tuple[str, OccupancyGrid]] = [
        (size, load_map(paper_map_path(size))) for size in ("20x20", "30x30")
    ]
    for name in MOVINGAI_MAPS:
        path = SHARED_MAPS / name
        if path.is_file():
            grids.append((path.stem, load_map(path)))
        else:
            print(f"note: {path} not found, skipped", file=sys.stderr)
    for size in GENERATED_SIZES:
        grids.append((f"random-{size}-{size}-20 (generated)", generated_map(size)))
    cases = []
    for name, grid in grids:
        start, goal = corner_endpoints(grid)
        cases.append(Case(name, grid, start, goal, plan(grid, start, goal, "astar").length))
    return cases


def timed(fn: Callable[[], object]) -> tuple[float, object]:
    began = time.perf_counter()
    value = fn()
    return time.perf_counter() - began, value


def colony_inputs(case: Case, params: ACOParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tables :func:`services.global_planner.aco.plan_aco` gives the colony."""
    cols = case.grid.cols
    goal_i = case.goal[0] * cols + case.goal[1]
    allowed = allowed_moves(case.grid.blocked, params.allow_corner_cutting)
    eta_beta = heuristic_table(
        allowed, cols, goal_i, params.beta, params.sigma, params.goal_heuristic
    )
    seed_path = astar(case.grid, case.start, case.goal)
    tau = initial_pheromone(case.grid, params, seed_path)
    return allowed, eta_beta, tau


def reference_pair(case: Case, params: ACOParams, seed: int) -> tuple[float, float]:
    """Seconds of the compiled and the plain-Python colony on identical inputs."""
    allowed, eta_beta, tau = colony_inputs(case, params)
    cols = case.grid.cols
    start_i = case.start[0] * cols + case.start[1]
    goal_i = case.goal[0] * cols + case.goal[1]
    p = params
    fast_s, fast = timed(
        lambda: run_colony(
            allowed, eta_beta, tau.copy(), cols, start_i, goal_i, p.iterations, p.ants,
            p.alpha, p.evaporation, p.q, p.best_worst, p.min_max, p.tau_min, p.tau_max,
            p.stagnation_iterations, p.shortcut, seed_state(seed), np.zeros(4, dtype=np.int64),
        )
    )  # fmt: skip
    slow_s, slow = timed(
        lambda: run_colony_reference(
            allowed, eta_beta, tau.copy(), cols, start_i, goal_i, p.iterations, p.ants,
            p.alpha, p.evaporation, p.q, p.best_worst, p.min_max, p.tau_min, p.tau_max,
            p.shortcut, [int(seed_state(seed)[0])],
        )
    )  # fmt: skip
    fast_history = fast[1].tolist()  # type: ignore[index]
    slow_history = slow[1]  # type: ignore[index]
    if fast_history != slow_history:
        raise AssertionError(f"{case.name}: compiled and reference colonies disagree")
    return fast_s, slow_s


def measure(case: Case, algorithm: str, args: argparse.Namespace) -> Row:
    runs = []
    lengths = []
    for seed in range(args.seeds):
        seconds, result = timed(
            lambda seed=seed: plan(case.grid, case.start, case.goal, algorithm, seed=seed)
        )
        runs.append(seconds)
        lengths.append(result.length)  # type: ignore[attr-defined]
    cells = case.cells
    ref_iterations = 1 if cells > args.big_map_cells else args.ref_iterations
    ref_params = params_for(algorithm, iterations=ref_iterations)
    fast, slow = [], []
    for seed in range(args.ref_seeds):
        fast_s, slow_s = reference_pair(case, ref_params, seed)
        fast.append(fast_s)
        slow.append(slow_s)
    return Row(
        case=case,
        algorithm=algorithm,
        run_ms=statistics.median(runs) * 1000,
        length=statistics.median(lengths),
        ref_iterations=ref_iterations,
        numba_ref_ms_per_iter=statistics.median(fast) * 1000 / ref_iterations,
        python_ms_per_iter=statistics.median(slow) * 1000 / ref_iterations,
    )


def growth_exponent(cells: list[int], ms: list[float]) -> float:
    """Least-squares slope of log(runtime) against log(cells)."""
    x = np.log(np.asarray(cells, dtype=float))
    y = np.log(np.asarray(ms, dtype=float))
    return float(np.polyfit(x, y, 1)[0])


def format_tables(rows: list[Row], args: argparse.Namespace) -> str:
    iterations = ACOParams().iterations
    ants = ACOParams().ants
    lines = [
        f"ACO runtime, paper parameters (T={iterations}, N={ants}, α=1, β=5, λ=0.3, Q=10); "
        f"median over {args.seeds} seeds (numba, whole plan incl. A* seed) and "
        f"{args.ref_seeds} seed(s) (plain-Python reference vs numba colony on the same "
        f"first iterations).",
        "",
        "| map | cells | start → goal | A* length | algorithm | median length "
        "| numba ms per run (T=100) "
        "| numba ms/iteration (T=100) | ref. iterations | numba ms/iteration (same iter.) "
        "| Python ms/iteration | speed-up |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = r.case.cells
        lines.append(
            f"| {r.case.name} | {cells} | {r.case.start} → {r.case.goal} "
            f"| {r.case.astar_length:.2f} | {ALGORITHMS[r.algorithm]} | {r.length:.2f} "
            f"| {r.run_ms:.1f} "
            f"| {r.run_ms / iterations:.3f} | {r.ref_iterations} "
            f"| {r.numba_ref_ms_per_iter:.3f} | {r.python_ms_per_iter:.1f} "
            f"| {r.python_ms_per_iter / r.numba_ref_ms_per_iter:.0f}× |"
        )
    lines += [
        "",
        "Growth with map size (numba, whole run, relative to the smallest map; "
        "path length and map structure change too, so this is not cells alone):",
        "",
        "| map | cells | × cells | "
        + " | ".join(f"× {v} runtime" for v in ALGORITHMS.values())
        + " |",
        "|---|---|---|" + "---|" * len(ALGORITHMS),
    ]
    by_algorithm = {a: [r for r in rows if r.algorithm == a] for a in ALGORITHMS}
    base = {a: rs[0] for a, rs in by_algorithm.items()}
    base_cells = base["improved-aco"].case.cells
    for i, r in enumerate(by_algorithm["improved-aco"]):
        cells = r.case.cells
        ratios = " | ".join(f"{by_algorithm[a][i].run_ms / base[a].run_ms:.1f}" for a in ALGORITHMS)
        lines.append(f"| {r.case.name} | {cells} | {cells / base_cells:.1f} | {ratios} |")
    lines.append("")
    for a, label in ALGORITHMS.items():
        rs = by_algorithm[a]
        if len(rs) >= 2:
            k = growth_exponent([r.case.cells for r in rs], [r.run_ms for r in rs])
            lines.append(f"{label}: runtime ∝ cells^{k:.2f} (log-log fit over {len(rs)} maps)")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=5, help="seeds of the T=100 runs")
    parser.add_argument("--ref-seeds", type=int, default=2, help="seeds of the reference runs")
    parser.add_argument(
        "--ref-iterations", type=int, default=5, help="iterations of the Python reference"
    )
    parser.add_argument(
        "--big-map-cells",
        type=int,
        default=10_000,
        help="above this many cells the reference runs one iteration",
    )
    args = parser.parse_args(argv)
    if min(args.seeds, args.ref_seeds, args.ref_iterations) < 1:
        parser.error("--seeds, --ref-seeds and --ref-iterations must be at least 1")
    warm_up()
    cases = load_cases()
    rows = []
    for case in cases:
        for algorithm in ALGORITHMS:
            row = measure(case, algorithm, args)
            print(
                f"  {case.name:>18} {algorithm:>12}: {row.run_ms:9.1f} ms/run, "
                f"Python {row.python_ms_per_iter:9.1f} ms/iter",
                file=sys.stderr,
            )
            rows.append(row)
    print(format_tables(rows, args))
    return 0


if __name__ == "__main__":
    sys.exit(main())
