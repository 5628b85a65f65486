"""`antnav experiment global`: the paper's Tables 1–2 over many seeds, with Figures 4–7."""

from __future__ import annotations

import argparse
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from antnav.errors import EXIT_OK, CliError, output_folder
from common.data import PAPER_MAPS, paper_map_path
from common.grid import OccupancyGrid
from common.map_formats import load_map
from services.global_planner.planner import PlanResult, plan
from services.global_planner.planner import warm_up as warm_up_planner

GLOBAL_ALGORITHMS: dict[str, str] = {
    "aco": "Traditional ACO",
    "improved-aco-paper": "Improved ACO (paper)",
    "improved-aco": "Improved ACO + shortcut",
}

PAPER_TABLES: dict[str, dict[str, tuple[float, float, float, float]]] = {
    "20x20": {"aco": (34.48, 42, 17, 10.22), "improved-aco-paper": (28.62, 8, 8, 4.81)},
    "30x30": {"aco": (55.55, 84, 26, 29.47), "improved-aco-paper": (45.69, 16, 11, 25.38)},
}
"""Tables 1–2 of the paper: length, convergence iteration, turning points, runtime (s)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="experiment", required=True, parser_class=type(parser))
    glob = sub.add_parser("global", help="Tables 1–2: traditional vs improved ACO")
    glob.add_argument("--seeds", type=int, default=30, help="runs per algorithm and map (≥ 1)")
    glob.add_argument("--maps", nargs="+", default=list(PAPER_MAPS), choices=list(PAPER_MAPS))
    glob.add_argument("--out", default="out/experiments", help="folder for the table and PNGs")
    glob.add_argument("--no-progress", action="store_true")
    glob.set_defaults(handler=run_global)


@dataclass(frozen=True)
class MapRuns:
    """Every run of every algorithm on one map, with A*'s length for reference."""

    size: str
    grid: OccupancyGrid
    astar: PlanResult
    runs: dict[str, list[PlanResult]]


def run_global(args: argparse.Namespace) -> int:
    if args.seeds < 1:
        raise CliError("bad_argument", f"--seeds must be at least 1, got {args.seeds}")
    out = output_folder(args.out)
    warm_up_planner()
    results = [_run_map(size, args.seeds, show_progress=not args.no_progress) for size in args.maps]
    table = format_global_table(results, args.seeds)
    try:
        (out / "global.md").write_text(table)
        _write_figures(results, out)
    except OSError as err:
        raise CliError("bad_output", f"cannot write results in {out}: {err}") from None
    print(table)
    print(f"wrote {out / 'global.md'} and figures in {out}/")
    return EXIT_OK


def _run_map(size: str, seeds: int, show_progress: bool) -> MapRuns:
    grid = load_map(paper_map_path(size))
    start, goal = (0, 0), (grid.rows - 1, grid.cols - 1)
    reference = plan(grid, start, goal, "astar")
    runs: dict[str, list[PlanResult]] = {name: [] for name in GLOBAL_ALGORITHMS}
    jobs = [(name, seed) for name in GLOBAL_ALGORITHMS for seed in range(seeds)]
    for name, seed in tqdm(jobs, desc=f"{size} map", disable=not show_progress, leave=False):
        runs[name].append(plan(grid, start, goal, name, seed=seed))
    return MapRuns(size, grid, reference, runs)


def _mean_std(values: Sequence[float]) -> str:
    if not values:
        return "–"
    mean = statistics.fmean(values)
    std = statistics.pstdev(values) if len(values) > 1 else 0.0
    return f"{mean:.2f} ± {std:.2f}"


def format_global_table(results: Sequence[MapRuns], seeds: int) -> str:
    """Markdown: one row per (map, algorithm), mean ± std over seeds, the paper's row beside."""
    lines = [
        f"Global planning, {seeds} seeds per row, paper parameters (T=100, N=50, λ=0.3, α=1, "
        "β=5, ρ=2.6, σ=0.6, Q=10); start top-left, goal bottom-right.",
        "",
        "| map | algorithm | path length | pruned length | convergence iter. | turning points "
        "| runtime (ms) | octile-optimal | paper (length / iter. / turns / s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for res in results:
        lines.append(
            f"| {res.size} | A* | {res.astar.length:.2f} | {res.astar.pruned_length:.2f} | – "
            f"| {res.astar.turning_points} | {res.astar.runtime_s * 1000:.2f} | – | – |"
        )
        for name, label in GLOBAL_ALGORITHMS.items():
            runs = res.runs[name]
            optimal = sum(abs(r.length - res.astar.length) < 1e-6 for r in runs)
            paper = PAPER_TABLES.get(res.size, {}).get(name)
            paper_text = " / ".join(f"{v:g}" for v in paper) if paper else "–"
            conv = [float(r.convergence_iteration) for r in runs if r.convergence_iteration]
            lines.append(
                f"| {res.size} | {label} | {_mean_std([r.length for r in runs])} "
                f"| {_mean_std([r.pruned_length for r in runs])} | {_mean_std(conv)} "
                f"| {_mean_std([float(r.turning_points) for r in runs])} "
                f"| {_mean_std([r.runtime_s * 1000 for r in runs])} "
                f"| {optimal}/{len(runs)} | {paper_text} |"
            )
    return "\n".join(lines) + "\n"


def _write_figures(results: Sequence[MapRuns], out: Path) -> None:
    from antnav.plotting import plot_convergence, plot_paths

    for res in results:
        trad = min(res.runs["aco"], key=lambda r: r.length)
        best = min(res.runs["improved-aco"], key=lambda r: r.length)
        plot_paths(
            res.grid,
            {
                f"traditional ACO ({trad.length:.2f})": trad.path,
                f"improved ACO ({best.length:.2f})": best.path,
                f"improved, pruned ({best.pruned_length:.2f})": best.pruned_path,
            },
            out / f"global-{res.size}-paths.png",
            title=f"{res.size}: best path of each algorithm over seeds",
        )
        plot_convergence(
            {GLOBAL_ALGORITHMS[n]: [r.history for r in res.runs[n]] for n in GLOBAL_ALGORITHMS},
            out / f"global-{res.size}-convergence.png",
            title=f"{res.size}: convergence (best-so-far length)",
        )
