"""`antnav plan`: one global plan, or every query of a MovingAI .scen file."""

from __future__ import annotations

import argparse
import sys

import msgspec

from antnav.errors import EXIT_BAD_INPUT, EXIT_NO_RESULT, EXIT_OK, CliError
from common.arguments import positive_int
from common.grid import Cell, GridError, OccupancyGrid
from common.map_formats import MapFormatError, load_map
from common.movingai_scen import load_scen
from services.global_planner.planner import (
    ALGORITHMS,
    NoPathError,
    PlanResult,
    PlanTooLargeError,
    check_budget,
    params_for,
    plan,
)
from services.global_planner.planner import warm_up as warm_up_planner


def parse_cell(text: str) -> Cell:
    """``"ROW,COL"`` (zero-based) to a cell; argparse shows the ValueError's message."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return (int(parts[0]), int(parts[1]))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ROW,COL (two integers), got {text!r}") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--map", required=True, help="map file: text grid, MovingAI .map, ROS .yaml"
    )
    parser.add_argument("--start", type=parse_cell, help="start cell ROW,COL (zero-based)")
    parser.add_argument("--goal", type=parse_cell, help="goal cell ROW,COL (zero-based)")
    parser.add_argument(
        "--queries", help="MovingAI .scen file: plan every query (x = col, y = row)"
    )
    parser.add_argument("--algorithm", choices=ALGORITHMS, default="improved-aco")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterations", type=positive_int, help="ACO iterations T (paper: 100)")
    parser.add_argument("--ants", type=positive_int, help="ACO ants per iteration N (paper: 50)")
    parser.add_argument("--allow-corner-cutting", action="store_true")
    parser.add_argument("--json", action="store_true", help="machine-readable output")
    parser.add_argument("--plot", help="write a PNG of the map, path and pruned path")


def run(args: argparse.Namespace) -> int:
    grid = _load(args.map)
    overrides = {k: v for k, v in (("iterations", args.iterations), ("ants", args.ants)) if v}
    aco_params = None if args.algorithm == "astar" else params_for(args.algorithm, **overrides)
    try:  # before the warm-up: a plan that cannot run fails at once
        check_budget(grid, args.algorithm, aco_params)
    except PlanTooLargeError as err:
        raise CliError("too_large", f"{args.map}: {err}") from None
    warm_up_planner()
    if args.queries:
        if args.start or args.goal:
            raise CliError("bad_argument", "--queries cannot be combined with --start/--goal")
        return _run_queries(grid, args, aco_params)
    if args.start is None or args.goal is None:
        raise CliError("bad_argument", "--start and --goal are required (or give --queries)")
    result = _plan_one(grid, args.start, args.goal, args, aco_params)
    if args.plot:  # before printing, so a bad --plot path reports one error and nothing else
        _write_plot(grid, result, args)
    if args.json:
        sys.stdout.write(msgspec.json.encode(result.to_json_dict()).decode() + "\n")
    else:
        _print_summary(result, args)
    return EXIT_OK


def _write_plot(grid: OccupancyGrid, result: PlanResult, args: argparse.Namespace) -> None:
    from antnav.plotting import plot_paths

    try:
        plot_paths(
            grid,
            {f"{args.algorithm} path": result.path, "pruned path": result.pruned_path},
            args.plot,
            title=(
                f"{args.algorithm}: length {result.length:.2f}, pruned {result.pruned_length:.2f}"
            ),
        )
    except (OSError, ValueError) as err:  # unwritable path, unknown image format
        reason = " ".join(str(err).split())
        raise CliError("bad_output", f"cannot write plot {args.plot}: {reason}") from None


def _load(path: str) -> OccupancyGrid:
    try:
        return load_map(path)
    except MapFormatError as err:
        raise CliError("bad_map", str(err)) from None


def _plan_one(
    grid: OccupancyGrid, start: Cell, goal: Cell, args: argparse.Namespace, aco_params: object
) -> PlanResult:
    try:
        return plan(
            grid,
            start,
            goal,
            args.algorithm,
            seed=args.seed,
            allow_corner_cutting=args.allow_corner_cutting,
            aco_params=aco_params,  # type: ignore[arg-type]
        )
    except GridError as err:
        raise CliError("bad_cell", str(err)) from None
    except NoPathError as err:
        raise CliError("no_path", str(err), EXIT_NO_RESULT) from None
    except PlanTooLargeError as err:
        raise CliError("too_large", str(err)) from None
    except ValueError as err:
        raise CliError("bad_parameter", str(err)) from None
    except (OverflowError, MemoryError):  # e.g. --ants 10**11: the colony cannot be allocated
        raise CliError(
            "bad_parameter",
            f"--iterations/--ants too large for a {grid.rows}x{grid.cols} map",
        ) from None


def _run_queries(grid: OccupancyGrid, args: argparse.Namespace, aco_params: object) -> int:
    try:
        queries = load_scen(args.queries)
    except MapFormatError as err:
        raise CliError("bad_queries", str(err)) from None
    status = EXIT_OK
    for query in queries:
        line: dict[str, object] = {
            "start": list(query.start),
            "goal": list(query.goal),
            "optimal": query.optimal,
        }
        try:
            line.update(_plan_one(grid, query.start, query.goal, args, aco_params).to_json_dict())
        except CliError as err:
            line["error"] = {"code": err.code, "message": err.message}
            status = max(status, err.status)
            print(f"antnav: error: {err.message}", file=sys.stderr)
        sys.stdout.write(msgspec.json.encode(line).decode() + "\n")
    return status if status in (EXIT_OK, EXIT_BAD_INPUT, EXIT_NO_RESULT) else EXIT_BAD_INPUT


def _print_summary(result: PlanResult, args: argparse.Namespace) -> None:
    conv = result.convergence_iteration
    print(f"algorithm            {result.algorithm} (seed {args.seed})")
    print(f"path                 {len(result.path)} cells, length {result.length:.4f}")
    print(
        f"pruned path          {len(result.pruned_path)} nodes, length {result.pruned_length:.4f}"
    )
    print(f"turning points       {result.turning_points}")
    print(f"convergence iter.    {conv if conv is not None else '-'}")
    print(f"runtime              {result.runtime_s * 1000:.2f} ms")
    print("pruned nodes         " + " ".join(f"({r},{c})" for r, c in result.pruned_path))
