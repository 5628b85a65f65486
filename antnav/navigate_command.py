"""`antnav navigate`: one scenario run end to end in one process (global plan + DWA + world)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import msgspec

from antnav import human
from antnav.errors import EXIT_NO_RESULT, EXIT_OK, CliError
from common.arguments import non_negative_int

if TYPE_CHECKING:
    from sim.scenario import Scenario

# The simulator and the planners are imported where they are used, so building the
# parser (every `antnav` command) stays cheap.


PLANNERS = ("traditional", "improved")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scenario",
        required=True,
        help="scenario TOML file, or the name of a shipped one (e.g. paper-20x20-dynamic)",
    )
    parser.add_argument("--planner", choices=PLANNERS, default="improved", help="DWA variant")
    parser.add_argument(
        "--planner-config",
        metavar="FILE.toml",
        help="the local planner's tuning (antnav config --defaults); its variant replaces "
        "--planner",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, help="ACO seed (default: the scenario's `seed`)"
    )
    add_sensor_argument(parser)
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    parser.add_argument("--plot", help="write a PNG: map, paths, trajectory, obstacle routes")
    parser.add_argument("--animate", help="write a GIF of the run (about one frame per second)")
    parser.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar while --animate draws (it shows only on a terminal anyway)",
    )


# --- scenarios -------------------------------------------------------------------


def add_sensor_argument(parser: argparse.ArgumentParser) -> None:
    """``--sensor ideal|scan``: the scenario's ``[sensor] kind`` for this run."""
    parser.add_argument(
        "--sensor", choices=("ideal", "scan"),
        help="how the robot senses: exactly (ideal) or by a simulated laser scan through the "
        "tracker (scan); default: the scenario's [sensor] table, else ideal",
    )  # fmt: skip


def resolve_scenario(text: str) -> Path:
    """A scenario file path, or a shipped scenario's name (:func:`sim.shipped.resolve_scenario`);
    an unknown name is a one-line CliError."""
    from sim.scenario import ScenarioError
    from sim.shipped import resolve_scenario as resolve

    try:
        return resolve(text)
    except ScenarioError as err:
        raise CliError("bad_scenario", str(err)) from None


def load(text: str) -> Scenario:
    """A scenario by file or shipped name (:func:`sim.shipped.load_named_scenario`); an unknown
    name or a bad file is a one-line CliError."""
    from sim.scenario import ScenarioError
    from sim.shipped import load_named_scenario

    try:
        return load_named_scenario(text)
    except ScenarioError as err:
        raise CliError("bad_scenario", str(err)) from None


def obstacle_routes(scenario: Scenario) -> list[list[tuple[float, float]]]:
    """Each moving obstacle's route in metres, closed for a loop (what the plots draw)."""
    from sim.scenario import moving_obstacles, scenario_grid

    routes = []
    for obstacle in moving_obstacles(scenario, scenario_grid(scenario)):
        points = list(obstacle.route_xy_m)
        if obstacle.mode == "loop":
            points.append(points[0])
        routes.append(points)
    return routes


def added_cells(scenario: Scenario) -> list[tuple[int, int]]:
    """Every grey cell of the scenario, whenever it appears."""
    return [tuple(cell) for added in scenario.added_cells for cell in added.cells]  # type: ignore[misc]


# --- running ---------------------------------------------------------------------

_WARM_UP_SCENARIO = """
name = "warm-up"
time_limit_s = 3.0
[map]
inline = '''
....
....
'''
[start]
cell = [1, 0]
[goal]
cell = [1, 3]
[[moving_obstacles]]
shape = "disc"
size_m = 0.2
speed_mps = 0.4
route_cells = [[0, 3], [0, 2]]
"""


def warm_up() -> None:
    """Compile (or load from numba's cache) the planners' kernels before anything is timed."""
    from antnav.navigation import navigate
    from services.global_planner.planner import warm_up as warm_up_planner
    from sim.scenario import parse_scenario

    warm_up_planner()
    scenario = parse_scenario(_WARM_UP_SCENARIO, source="<warm-up>")
    for planner in PLANNERS:
        navigate(scenario, planner, 0)  # type: ignore[arg-type]


def run_navigation(
    scenario: Scenario, planner: str, seed: int | None, config_file: str | None = None
) -> Any:
    """:func:`antnav.navigation.navigate`, its failures turned into CliErrors."""
    from antnav.navigation import navigate
    from services.global_planner.planner import NoPathError

    config, planner = planner_config(config_file, planner)
    from sim.scenario import ScenarioError

    try:
        return navigate(scenario, planner, seed, config=config)  # type: ignore[arg-type]
    except ScenarioError as err:
        raise CliError("bad_scenario", str(err)) from None
    except NoPathError as err:
        raise CliError("no_path", f"{scenario.name}: {err}", EXIT_NO_RESULT) from None


def planner_config(config_file: str | None, planner: str) -> tuple[Any, str]:
    """``--planner-config``'s configuration (None without one) and the DWA variant it
    names (else ``--planner``); a bad file is a one-line CliError."""
    from services.local_planner.config.files import PlannerConfigError, load_planner_config

    if config_file is None:
        return None, planner
    try:
        config = load_planner_config(config_file)
    except PlannerConfigError as err:
        raise CliError("bad_planner_config", str(err)) from None
    return config, config.variant


def finite_or_none(value: Any) -> Any:
    """``value`` with every NaN/inf float replaced by None (JSON has neither)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    return value


def check_output_path(option: str, value: str | None, suffixes: tuple[str, ...]) -> None:
    """Fail before the run, not after it: a known image suffix and an existing folder."""
    if value is None:
        return
    path = Path(value)
    if path.suffix.lower() not in suffixes:
        raise CliError(
            "bad_argument", f"{option} {value}: expected a file ending in {' or '.join(suffixes)}"
        )
    if not path.parent.is_dir():
        raise CliError("bad_output", f"{option} {value}: folder {path.parent} does not exist")


def run(args: argparse.Namespace) -> int:
    check_output_path("--plot", args.plot, (".png", ".svg", ".pdf"))
    check_output_path("--animate", args.animate, (".gif",))
    from sim.scenario import with_sensor

    scenario = with_sensor(load(args.scenario), args.sensor)
    warm_up()
    if scenario.is_fleet:
        from antnav.fleet_command import run_fleet

        return run_fleet(args, scenario)
    outcome = run_navigation(scenario, args.planner, args.seed, args.planner_config)
    if args.plot:  # before printing, so a bad --plot path reports one error and nothing else
        write_plot(scenario, {args.planner: outcome}, args.plot, _title(scenario, outcome))
    if args.animate:
        write_animation(scenario, outcome, args.animate, show_progress=not args.no_progress)
    if args.json:
        payload = finite_or_none(navigation_json(scenario, outcome))
        sys.stdout.write(msgspec.json.encode(payload).decode() + "\n")
    else:
        print_summary(scenario, outcome)
    return EXIT_OK if outcome.reached else EXIT_NO_RESULT


def navigation_json(scenario: Scenario, outcome: Any) -> dict[str, object]:
    """The outcome's JSON fields with the map frame beside the cells: ``start_xy_m``,
    ``goal_xy_m``, ``global_path_xy_m``, ``followed_nodes_xy_m`` (cell centres, metres)."""
    from sim.scenario import scenario_grid

    grid = scenario_grid(scenario)
    in_metres = {
        "global_path": ("global_path_xy_m", outcome.global_path),
        "followed_nodes": ("followed_nodes_xy_m", outcome.followed_nodes),
    }
    payload: dict[str, object] = {}
    for key, value in outcome.to_json_dict().items():
        payload[key] = value
        if key == "seed":
            payload["cell_size_m"] = grid.cell_size_m
            payload["start_xy_m"] = outcome.trajectory[0][1:3] if outcome.trajectory else None
            goal = scenario.goal
            payload["goal"] = list(goal.cell) if goal is not None else None
            payload["goal_xy_m"] = list(grid.cell_center_xy(goal.cell)) if goal else None
        if key in in_metres:
            metres_key, cells = in_metres[key]
            payload[metres_key] = [list(xy) for xy in grid.cells_to_xy(cells)]
    return payload


def _title(scenario: Scenario, outcome: Any) -> str:
    status = f"reached in {outcome.time_to_goal_s:.1f} s" if outcome.reached else outcome.reason
    return f"{scenario.name}: {outcome.planner} DWA, seed {outcome.seed}\n{status}"


def write_plot(scenario: Scenario, runs: dict[str, Any], out: str | Path, title: str) -> None:
    from antnav.plotting import plot_navigation
    from sim.scenario import scenario_grid

    try:
        plot_navigation(
            scenario_grid(scenario),
            runs,
            out,
            title=title,
            added_cells=added_cells(scenario),
            obstacle_routes=obstacle_routes(scenario),
            detection_radius_m=scenario.detection_radius_m,
        )
    except (OSError, ValueError) as err:  # unwritable path, unknown image format
        reason = " ".join(str(err).split())
        raise CliError("bad_output", f"cannot write plot {out}: {reason}") from None


def write_animation(
    scenario: Scenario, outcome: Any, out: str | Path, *, show_progress: bool = True
) -> None:
    """The GIF of a run; a progress bar on stderr while the frames are drawn, when stderr is a
    terminal and ``show_progress``."""
    from tqdm import tqdm

    from antnav.plotting import animate_navigation
    from sim.scenario import moving_obstacles, scenario_grid

    grid = scenario_grid(scenario)
    # disable=None: tqdm shows the bar only on a terminal, so piped stderr stays one line.
    with tqdm(
        desc=f"animating {Path(out).name}",
        unit="frame",
        file=sys.stderr,
        disable=None if show_progress else True,
        leave=False,
    ) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        try:
            animate_navigation(
                grid,
                outcome,
                moving_obstacles(scenario, grid),
                out,
                title=_title(scenario, outcome),
                added_cells=[(a.time_s, a.cells) for a in scenario.added_cells],
                detection_radius_m=scenario.detection_radius_m,
                robot_radius_m=scenario.robot.radius_m,
                progress=progress,
            )
        except (OSError, ValueError) as err:
            reason = " ".join(str(err).split())
            raise CliError("bad_output", f"cannot write animation {out}: {reason}") from None


def _number(value: float | None, unit: str, digits: int = 2) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}f} {unit}"


def print_summary(scenario: Scenario, outcome: Any) -> None:
    from common.paths import path_length
    from sim.scenario import scenario_grid

    grid = scenario_grid(scenario)
    goal = scenario.goal_spec().cell
    start_xy = outcome.trajectory[0][1:3] if outcome.trajectory else None
    start_cell = grid.xy_to_cell(*start_xy) if start_xy else None
    global_cells = path_length(outcome.global_path) if outcome.global_path else None
    print(f"scenario             {scenario.name} ({outcome.planner} DWA, seed {outcome.seed})")
    print(
        f"map                  {grid.rows} × {grid.cols} cells of "
        f"{human.coordinate(grid.cell_size_m)} m, origin {human.point(grid.origin_xy_m)}"
    )
    if start_xy is not None and start_cell is not None:
        print(f"start                {human.point(start_xy)}, cell {human.cell(start_cell)}")
    print(f"goal                 {human.point(grid.cell_center_xy(goal))}, cell {human.cell(goal)}")
    if global_cells is not None:
        print(
            f"global path          {human.metres(global_cells * grid.cell_size_m)} "
            f"({global_cells:.2f} cells), {len(outcome.global_path)} cells"
        )
    print(f"reached              {'yes' if outcome.reached else 'no'}")
    print(f"reason               {outcome.reason}")
    print(f"trajectory length    {_number(outcome.trajectory_length_m, 'm')}")
    print(f"time to goal         {_number(outcome.time_to_goal_s, 's (simulated)')}")
    print(f"steps                {outcome.steps}")
    print(f"replans              {outcome.replans}")
    print(f"collisions           {outcome.collisions}")
    print(f"min clearance        {_number(outcome.min_clearance_m, 'm', 3)}")
    print(f"compute              {_number(outcome.compute_ms_per_step, 'ms/step', 3)}")
    print(f"samples              {outcome.samples_per_step:.1f} per step")
