"""antnav's ACO side by side with python-motion-planning 1.1.1's ACO on the 30×30 map.

Run: ``python -m benchmarks.compare_pmp [--pmp-python /tmp/pmp-venv/bin/python]``.

python-motion-planning (pmp) lives in its own virtual environment (it pins
its own numpy/scipy/matplotlib and pulls osqp and cvxopt), made with::

    python3 -m venv /tmp/pmp-venv && /tmp/pmp-venv/bin/pip install python-motion-planning==1.1.1

Its ACO runs there through ``benchmarks/pmp_worker.py`` in a subprocess; antnav
runs in this process after ``warm_up()``.  Each side times only planning.
Without the pmp interpreter the script prints why and exits 0.

Parameters: T=100, N=50, α=1, β=5, λ=0.3, Q=10 on both sides.  What pmp's API
cannot express: its η is 1/(Euclidean distance to the goal) (neither Eq 3.2's
1/d_ij nor Eq 3.6), an ant deposits Q/(number of nodes) rather than Q/length,
a stuck ant is dropped instead of backtracking, and an ant next to the goal
always steps onto it.  Both sides forbid corner cutting.
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from common.data import paper_map_path
from common.geometry import MOVE_DCOL, MOVE_DROW, step_allowed
from common.grid import Cell, OccupancyGrid
from common.map_formats import load_map
from common.paths import path_length
from services.global_planner.aco import plan_aco
from services.global_planner.aco_kernel import WORK_FIELDS
from services.global_planner.astar import astar
from services.global_planner.planner import params_for, plan, warm_up

WORKER = Path(__file__).resolve().parent / "pmp_worker.py"
DEFAULT_PMP_PYTHON = "/tmp/pmp-venv/bin/python"
PMP_PARAMS = {"n_ants": 50, "alpha": 1.0, "beta": 5.0, "rho": 0.3, "Q": 10.0, "max_iter": 100}
ANTNAV_ALGORITHMS = {"improved-aco": "antnav improved ACO", "aco": "antnav traditional ACO"}


def is_legal(blocked: np.ndarray, path: list[tuple[int, int]]) -> bool:
    """Every step one of the 8 moves, allowed without corner cutting."""
    moves = {
        (int(dr), int(dc)): k for k, (dr, dc) in enumerate(zip(MOVE_DROW, MOVE_DCOL, strict=True))
    }
    for (r0, c0), (r1, c1) in itertools.pairwise(path):
        k = moves.get((r1 - r0, c1 - c0))
        if k is None or not step_allowed(blocked, r0, c0, k, False):
            return False
    return True


def run_pmp(pmp_python: str, job: dict[str, object], timeout: float) -> dict[str, object]:
    proc = subprocess.run(
        [pmp_python, str(WORKER)],
        input=json.dumps(job),
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )
    if proc.returncode != 0:
        last = proc.stderr.strip().splitlines()[-1:] or ["(no message)"]
        raise RuntimeError(f"pmp worker failed (exit {proc.returncode}): {last[0]}")
    return json.loads(proc.stdout)


def row(label: str, seconds: list[float], lengths: list[float], found: int, reps: int) -> dict:
    return {
        "label": label,
        "median_ms": statistics.median(seconds) * 1000,
        "min_ms": min(seconds) * 1000,
        "length": statistics.median(lengths) if lengths else float("nan"),
        "found": f"{found}/{reps}",
    }


def profile_lines(grid: OccupancyGrid, start: Cell, goal: Cell) -> list[str]:
    """Where one seed-0 plan of each antnav colony spends its time: the A* seed path,
    the colony (its tables and Algorithm 1), and what the colony did (the kernel's
    ``work`` counters, :data:`~services.global_planner.aco_kernel.WORK_FIELDS`)."""
    began = time.perf_counter()
    seed_path = astar(grid, start, goal, allow_corner_cutting=False)
    astar_ms = (time.perf_counter() - began) * 1e3
    header = " | ".join(WORK_FIELDS)
    lines = [
        f"| planner | A* seed ms | colony ms | {header} | ns per step or backtrack |",
        "|---|---:|---:|" + "---:|" * (len(WORK_FIELDS) + 1),
    ]
    for algorithm, label in ANTNAV_ALGORITHMS.items():
        result = plan_aco(grid, start, goal, params_for(algorithm), 0, seed_path)
        moves = result.work["steps"] + result.work["backtracks"]
        counts = " | ".join(f"{result.work[name]:,}" for name in WORK_FIELDS)
        lines.append(
            f"| {label} | {astar_ms:.2f} | {result.runtime_s * 1e3:.1f} | {counts} "
            f"| {result.runtime_s * 1e9 / max(moves, 1):.0f} |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--pmp-python", default=DEFAULT_PMP_PYTHON)
    parser.add_argument("--reps", type=int, default=5, help="runs (seeds 0..reps-1) per planner")
    parser.add_argument("--map", default="30x30", choices=["20x20", "30x30"])
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds for all pmp runs")
    args = parser.parse_args(argv)
    if args.reps < 1:
        parser.error("--reps must be at least 1")
    if not Path(args.pmp_python).is_file():
        print(
            f"skipped: python-motion-planning interpreter {args.pmp_python} not found "
            "(python3 -m venv /tmp/pmp-venv && "
            "/tmp/pmp-venv/bin/pip install python-motion-planning==1.1.1)"
        )
        return 0

    grid = load_map(paper_map_path(args.map))
    start, goal = (0, 0), (grid.rows - 1, grid.cols - 1)
    job = {
        "rows": grid.rows,
        "cols": grid.cols,
        "blocked": np.argwhere(grid.blocked).tolist(),
        "start": list(start),
        "goal": list(goal),
        "params": PMP_PARAMS,
        "seeds": list(range(args.reps)),
    }
    try:
        pmp_out = run_pmp(args.pmp_python, job, args.timeout)
    except (OSError, RuntimeError, subprocess.TimeoutExpired, json.JSONDecodeError) as err:
        print(f"skipped: could not run python-motion-planning: {err}")
        return 0
    pmp_runs = pmp_out["runs"]
    pmp_paths = [[tuple(c) for c in r["path"]] for r in pmp_runs]  # type: ignore[index]
    ok = [
        p for p in pmp_paths if p and p[0] == start and p[-1] == goal and is_legal(grid.blocked, p)
    ]
    rows = [
        row(
            f"python-motion-planning {pmp_out['version']} ACO",
            [r["runtime_s"] for r in pmp_runs],  # type: ignore[index]
            [path_length(p) for p in ok],
            len(ok),
            args.reps,
        )
    ]

    warm_up()
    for algorithm, label in ANTNAV_ALGORITHMS.items():
        seconds, lengths = [], []
        for seed in range(args.reps):
            began = time.perf_counter()
            result = plan(grid, start, goal, algorithm, seed=seed)
            seconds.append(time.perf_counter() - began)
            lengths.append(result.length)
        rows.append(row(label, seconds, lengths, args.reps, args.reps))

    astar_length = plan(grid, start, goal, "astar").length
    pmp_ms = rows[0]["median_ms"]
    print(
        f"ACO on the {args.map} map, start {start} → goal {goal} (A* length {astar_length:.2f}); "
        f"T=100, N=50, α=1, β=5, λ=0.3, Q=10; {args.reps} runs each (seeds 0..{args.reps - 1}); "
        "planning time only."
    )
    print()
    print(
        "| planner | median ms | min ms | median path length | legal paths to goal | pmp ÷ this |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['label']} | {r['median_ms']:.1f} | {r['min_ms']:.1f} | {r['length']:.2f} "
            f"| {r['found']} | {pmp_ms / r['median_ms']:.0f}× |"
        )
    print()
    print("Profile (seed 0):")
    print()
    print("\n".join(profile_lines(grid, start, goal)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
