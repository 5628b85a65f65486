"""`antnav plan`: one global plan, or every query of a MovingAI .scen file.

Positions are world metres in the map frame (ROS map_server: x right, y up, the
origin at the map's lower-left corner) or, as the alternative, cells
``(row, col)`` from the top row.  Every length is printed in both: metres
(``length_m``) and cell units (``length``: 1 per straight step, √2 per diagonal).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import msgspec

from antnav import human
from antnav.errors import EXIT_BAD_INPUT, EXIT_NO_RESULT, EXIT_OK, CliError
from common.arguments import positive_int
from common.grid import Cell, GridError, OccupancyGrid
from common.map_formats import MapFormatError
from common.movingai_scen import ScenQuery, load_scen
from services.global_planner.aco_params import ACOParams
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

OPTIMAL_TOLERANCE = 1e-6
"""How close a query's length must be to its .scen optimum to count as optimal (cells)."""


def parse_cell(text: str) -> Cell:
    """``"ROW,COL"`` (zero-based) to a cell; argparse shows the ValueError's message."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return (int(parts[0]), int(parts[1]))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected ROW,COL (two integers), got {text!r}") from None


def parse_xy(text: str) -> tuple[float, float]:
    """``"X,Y"`` in metres (map frame) to a point; argparse shows the error's message."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        x, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected X,Y (two numbers, metres), got {text!r}"
        ) from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"expected X,Y (two finite numbers), got {text!r}")
    return (x, y)


NEGATIVE_NUMBER = re.compile(r"^-\.?\d")
"""What argparse takes for a value, not an option, when it starts with "-": a map's origin
is often negative, so ``--start-xy -0.9,2.9`` must work.  Python 3.11's own rule takes only
plain numbers (``-0.9``); this one anything that starts like a negative number (no option of
``plan`` does)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser._negative_number_matcher = NEGATIVE_NUMBER
    parser.add_argument(
        "--map",
        required=True,
        help="map file (text grid, MovingAI .map, ROS .yaml) or a shipped map's name "
        "(paper-20x20, paper-30x30)",
    )
    for end in ("start", "goal"):
        group = parser.add_mutually_exclusive_group()
        group.add_argument(
            f"--{end}-xy",
            type=parse_xy,
            metavar="X,Y",
            help=f"{end} point in metres, map frame (x right, y up from the map's origin)",
        )
        group.add_argument(
            f"--{end}",
            type=parse_cell,
            metavar="ROW,COL",
            help=f"{end} cell (zero-based, row 0 on top)",
        )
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
    given = [args.start, args.start_xy, args.goal, args.goal_xy]
    if args.queries:
        if any(value is not None for value in given):
            raise CliError(
                "bad_argument",
                "--queries cannot be combined with --start/--goal/--start-xy/--goal-xy",
            )
        warm_up_planner()
        return _run_queries(grid, args, aco_params)
    start = _endpoint(grid, args.start, args.start_xy, "start")
    goal = _endpoint(grid, args.goal, args.goal_xy, "goal")
    warm_up_planner()
    result = _plan_one(grid, start, goal, args, aco_params)
    if args.plot:  # before printing, so a bad --plot path reports one error and nothing else
        _write_plot(grid, result, args)
    if args.json:
        payload = plan_json(grid, result, start, goal)
        sys.stdout.write(msgspec.json.encode(payload).decode() + "\n")
    else:
        _print_summary(grid, result, args)
    return EXIT_OK


def _endpoint(
    grid: OccupancyGrid, cell: Cell | None, xy: tuple[float, float] | None, end: str
) -> Cell:
    """The cell of ``--END-xy`` (must be on the map and free) or of ``--END``."""
    if xy is not None:
        try:
            return grid.free_cell_at_xy(xy[0], xy[1], f"--{end}-xy")
        except GridError as err:
            raise CliError("bad_cell", str(err)) from None
    if cell is None:
        raise CliError(
            "bad_argument",
            f"--{end}-xy or --{end} is required (or give --queries for a .scen file)",
        )
    return cell


def plan_json(
    grid: OccupancyGrid, result: PlanResult, start: Cell, goal: Cell
) -> dict[str, object]:
    """The planner's JSON fields with the map frame beside the cells: ``start_xy_m``,
    ``path_xy_m`` (cell centres), ``length_m`` ... in full precision."""
    size = grid.cell_size_m
    in_metres = {
        "path": ("path_xy_m", [list(p) for p in grid.cells_to_xy(result.path)]),
        "length": ("length_m", result.length * size),
        "pruned_path": (
            "pruned_path_xy_m",
            [list(p) for p in grid.cells_to_xy(result.pruned_path)],
        ),
        "pruned_length": ("pruned_length_m", result.pruned_length * size),
    }
    payload: dict[str, object] = {
        "start": list(start),
        "start_xy_m": list(grid.cell_center_xy(start)),
        "goal": list(goal),
        "goal_xy_m": list(grid.cell_center_xy(goal)),
        "cell_size_m": size,
    }
    for key, value in result.to_json_dict().items():
        payload[key] = value
        if key in in_metres:
            metres_key, metres_value = in_metres[key]
            payload[metres_key] = metres_value
    return payload


def _write_plot(grid: OccupancyGrid, result: PlanResult, args: argparse.Namespace) -> None:
    from antnav.plotting import plot_paths

    size = grid.cell_size_m
    try:
        plot_paths(
            grid,
            {f"{args.algorithm} path": result.path, "pruned path": result.pruned_path},
            args.plot,
            title=(
                f"{args.algorithm}: length {human.metres(result.length * size)}, "
                f"pruned {human.metres(result.pruned_length * size)}"
            ),
        )
    except (OSError, ValueError) as err:  # unwritable path, unknown image format
        reason = " ".join(str(err).split())
        raise CliError("bad_output", f"cannot write plot {args.plot}: {reason}") from None


def _load(text: str) -> OccupancyGrid:
    from sim.shipped import load_named_map

    try:
        return load_named_map(text)
    except MapFormatError as err:
        raise CliError("bad_map", str(err)) from None


def _plan_one(
    grid: OccupancyGrid,
    start: Cell,
    goal: Cell,
    args: argparse.Namespace,
    aco_params: ACOParams | None,
) -> PlanResult:
    try:
        return plan(
            grid,
            start,
            goal,
            args.algorithm,
            seed=args.seed,
            allow_corner_cutting=args.allow_corner_cutting,
            aco_params=aco_params,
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


# --- a .scen file of queries ----------------------------------------------------------


def _run_queries(
    grid: OccupancyGrid, args: argparse.Namespace, aco_params: ACOParams | None
) -> int:
    try:
        queries = load_scen(args.queries)
    except MapFormatError as err:
        raise CliError("bad_queries", str(err)) from None
    if not args.json:
        _print_queries_header(grid, args)
    status = EXIT_OK
    outcomes: list[dict[str, object]] = []
    for number, query in enumerate(queries, 1):
        line: dict[str, object] = {"optimal": query.optimal}
        try:
            result = _plan_one(grid, query.start, query.goal, args, aco_params)
            line.update(plan_json(grid, result, query.start, query.goal))
        except CliError as err:
            line.update(_query_endpoints(grid, query))
            line["error"] = {"code": err.code, "message": err.message}
            status = max(status, err.status)
            print(f"antnav: error: {err.message}", file=sys.stderr)
        outcomes.append(line)
        if args.json:
            sys.stdout.write(msgspec.json.encode(line).decode() + "\n")
        else:
            print(_query_row(number, line))
    if not args.json:
        print(_queries_total(outcomes))
    return status if status in (EXIT_OK, EXIT_BAD_INPUT, EXIT_NO_RESULT) else EXIT_BAD_INPUT


def _query_endpoints(grid: OccupancyGrid, query: ScenQuery) -> dict[str, object]:
    return {
        "start": list(query.start),
        "start_xy_m": list(grid.cell_center_xy(query.start)),
        "goal": list(query.goal),
        "goal_xy_m": list(grid.cell_center_xy(query.goal)),
    }


_QUERY_COLUMNS = "{:>5}  {:<18} {:<18} {:>10} {:>14} {:>15} {:>12}"


def _print_queries_header(grid: OccupancyGrid, args: argparse.Namespace) -> None:
    print(f"{Path(args.queries).name} on {_map_line(grid)}; {args.algorithm} (seed {args.seed})")
    print(
        _QUERY_COLUMNS.format(
            "query",
            "start (m)",
            "goal (m)",
            "length (m)",
            "length (cells)",
            "optimal (cells)",
            "runtime",
        )
    )


def _query_row(number: int, line: dict[str, object]) -> str:
    start, goal = human.pair(_point(line, "start_xy_m")), human.pair(_point(line, "goal_xy_m"))
    if "error" in line:
        error = line["error"]
        assert isinstance(error, dict)
        return f"{number:>5}  {start:<18} {goal:<18} {'error: ' + str(error['code'])}"
    return _QUERY_COLUMNS.format(
        number,
        start,
        goal,
        f"{line['length_m']:.2f}",
        f"{line['length']:.2f}",
        f"{line['optimal']:.2f}",
        human.milliseconds(_number(line, "runtime_s")),
    )


def _number(line: dict[str, object], key: str) -> float:
    """A number of a query's JSON line (:func:`plan_json` and the ``.scen`` optimal length)."""
    value = line[key]
    assert isinstance(value, int | float), f"{key} = {value!r} is not a number"
    return float(value)


def _point(line: dict[str, object], key: str) -> Sequence[float]:
    """A map-frame point of a query's JSON line (``start_xy_m``, ``goal_xy_m``)."""
    value = line[key]
    assert isinstance(value, list | tuple), f"{key} = {value!r} is not a point"
    return value


def _queries_total(outcomes: list[dict[str, object]]) -> str:
    planned = [line for line in outcomes if "error" not in line]
    optimal = sum(
        1
        for line in planned
        if abs(_number(line, "length") - _number(line, "optimal")) <= OPTIMAL_TOLERANCE
    )
    runtime_s = sum(_number(line, "runtime_s") for line in planned)
    return (
        f"{len(outcomes)} queries: {len(planned)} planned, {len(outcomes) - len(planned)} failed; "
        f"{optimal} of {len(planned)} at the .scen optimal length; "
        f"planning {human.milliseconds(runtime_s)} in all"
    )


# --- one plan, for a reader ----------------------------------------------------------


def _map_line(grid: OccupancyGrid) -> str:
    name = Path(grid.source).name
    return (
        f"{name} ({grid.rows} × {grid.cols} cells of {human.coordinate(grid.cell_size_m)} m, "
        f"origin {human.point(grid.origin_xy_m)})"
    )


def _print_summary(grid: OccupancyGrid, result: PlanResult, args: argparse.Namespace) -> None:
    size = grid.cell_size_m
    start, goal = result.path[0], result.path[-1]
    conv = result.convergence_iteration
    print(f"map                  {_map_line(grid)}")
    print(f"algorithm            {result.algorithm} (seed {args.seed})")
    print(
        f"start                {human.point(grid.cell_center_xy(start))}, cell {human.cell(start)}"
    )
    print(f"goal                 {human.point(grid.cell_center_xy(goal))}, cell {human.cell(goal)}")
    print(
        f"path                 {human.metres(result.length * size)} "
        f"({result.length:.2f} cells), {len(result.path)} cells"
    )
    print(
        f"pruned path          {human.metres(result.pruned_length * size)} "
        f"({result.pruned_length:.2f} cells), {len(result.pruned_path)} nodes"
    )
    print(f"turning points       {result.turning_points}")
    print(f"convergence iter.    {conv if conv is not None else '-'}")
    print(f"runtime              {human.milliseconds(result.runtime_s)}")
    print(f"pruned nodes         {human.points(grid.cells_to_xy(result.pruned_path))}")
    print(f"pruned nodes (cells) {human.cells(result.pruned_path)}")
