"""`antnav experiment fleet`: how a fleet's outcome and cost grow with its size, cooperative
and anonymous (issue 11).

For each fleet size N of ``--robots`` and each seed k < ``--seeds``, fleet k of N robots on
``--map`` (:func:`sim.random_fleet.random_fleet`: random free starts and goals, seed k) runs
once per mode of :data:`antnav.fleet_report.MODES` with the improved DWA and ACO seed k,
so both modes meet the same fleets:

* ``cooperative``: :meth:`PlannerConfig.improved`;
* ``anonymous``: the same with the ``cooperation`` addition off.

``--clock lockstep`` runs every robot in one process in lockstep
(:func:`antnav.navigation.navigate_fleet`) and times the whole run.  ``--clock realtime``
deploys each fleet as ``antnav up --realtime`` would (every service its own process, a
local planner process per robot, or per ``--robots-per-process`` robots, ``auto`` by
default as there; the recorder on), at 10 Hz of the wall clock, and adds what only that measures
(:class:`antnav.fleet_report.RealtimeFigures`): the cmd_vel interval per robot as the
simulator saw the commands arrive, and the CPU of each robot's planner.

Writes ``fleet.md`` (the table), ``fleet.json`` (:class:`antnav.fleet_report.FleetReport`)
and ``fleet.png`` (wall ms per tick and makespan against fleet size) in ``--out``;
``--json`` prints the JSON instead of the table.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import msgspec
from tqdm import tqdm

from antnav.errors import EXIT_OK, CliError, output_folder
from antnav.fleet_report import (
    MODES,
    FleetReport,
    FleetRunRecord,
    format_fleet_table,
    plot_fleet_cost,
    summarise,
)
from antnav.up_fleet import AUTO, robots_per_process_arg
from common.arguments import positive_int

if TYPE_CHECKING:
    from services.local_planner.config import PlannerConfig
    from sim.scenario import Scenario

DEFAULT_ROBOTS = (1, 2, 4, 8, 16, 32)
DEFAULT_SEEDS = 3
DEFAULT_MAP = "warehouse-64x64"
""":data:`sim.random_fleet.WAREHOUSE_MAP`, not imported: building the parser stays cheap."""

FleetRunner = Callable[["Scenario", str, int], FleetRunRecord]
"""Runs one fleet scenario in one mode with one seed and measures it."""


def robot_counts(text: str) -> list[int]:
    """``--robots``: comma-separated fleet sizes ≥ 1, returned ascending without repeats."""
    try:
        counts = [positive_int(part.strip()) for part in text.split(",")]
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(
            f"expected fleet sizes >= 1 separated by commas (e.g. 1,2,4), got {text!r}"
        ) from None
    return sorted(set(counts))


def add_arguments(experiments: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``fleet`` to the ``experiment`` sub-commands (the subparsers action)."""
    fleet = experiments.add_parser(
        "fleet",
        help="random fleets of growing size, cooperative vs anonymous avoidance",
        allow_abbrev=False,
    )
    fleet.add_argument(
        "--robots", type=robot_counts, default=list(DEFAULT_ROBOTS), metavar="N,N,...",
        help=f"fleet sizes (default {','.join(map(str, DEFAULT_ROBOTS))})",
    )  # fmt: skip
    fleet.add_argument(
        "--seeds", type=positive_int, default=DEFAULT_SEEDS,
        help=f"fleets per size, each run in both modes (default {DEFAULT_SEEDS})",
    )  # fmt: skip
    fleet.add_argument(
        "--map", default=DEFAULT_MAP, help=f"map file or shipped map name (default {DEFAULT_MAP})"
    )
    fleet.add_argument(
        "--clock", choices=sorted(RUNNERS), default="lockstep",
        help="lockstep: every robot in one process; realtime: antnav up --realtime, every "
        "service its own process at 10 Hz (adds cmd_vel intervals and CPU per robot)",
    )  # fmt: skip
    fleet.add_argument(
        "--robots-per-process", type=robots_per_process_arg, default=AUTO, metavar="K",
        help="--clock realtime: K robots' local planners per process (default auto, as "
        "antnav up)",
    )  # fmt: skip
    fleet.add_argument("--json", action="store_true", help="print fleet.json instead of the table")
    fleet.add_argument("--out", default="out/experiments", help="folder for fleet.md/.json/.png")
    fleet.add_argument("--no-progress", action="store_true")
    fleet.set_defaults(handler=run_fleet_experiment)


# --- one run -------------------------------------------------------------------------


def mode_config(mode: str) -> PlannerConfig:
    """The local planner's configuration of a mode (see the module docstring)."""
    from services.local_planner.config import PlannerConfig

    if mode == "cooperative":
        return PlannerConfig.improved()
    if mode == "anonymous":
        return PlannerConfig.improved().without("cooperation")
    raise ValueError(f"no mode {mode!r}; the modes are {', '.join(MODES)}")


def run_lockstep(scenario: Scenario, mode: str, seed: int) -> FleetRunRecord:
    """Every robot of ``scenario`` in one process, lockstep; wall time of the whole run."""
    from antnav.navigation import navigate_fleet

    config = mode_config(mode)
    began = time.perf_counter()
    outcome = navigate_fleet(scenario, "improved", seed, config=config)
    wall_s = time.perf_counter() - began
    runs = [run for _, run in outcome.robots]
    ticks = max(run.steps for run in runs)
    times = [run.time_to_goal_s for run in runs if run.time_to_goal_s is not None]
    return FleetRunRecord(
        robots=len(runs),
        seed=seed,
        mode=mode,
        scenario=scenario.name,
        success=outcome.reached == len(runs),
        reached=outcome.reached,
        reached_fraction=outcome.reached / len(runs),
        robot_collisions=outcome.robot_collisions,
        obstacle_collisions=outcome.obstacle_collisions,
        makespan_s=outcome.makespan_s,
        mean_time_to_goal_s=statistics.fmean(times) if times else None,
        ticks=ticks,
        wall_s=wall_s,
        wall_ms_per_tick=1000.0 * wall_s / max(ticks, 1),
        failures=[f"{name}: {run.reason}" for name, run in outcome.robots if not run.reached],
    )


def run_realtime(
    scenario: Scenario, mode: str, seed: int, per_process: int | str = AUTO
) -> FleetRunRecord:
    """``scenario`` deployed with ``antnav up --realtime`` (a subprocess: its own services,
    hub and recording, in a temporary folder), its JSON read back."""
    import subprocess
    import tempfile

    from antnav.fleet_report import RealtimeFigures
    from sim.scenario.encoding import scenario_toml

    with tempfile.TemporaryDirectory(prefix="antnav-fleet-") as folder:
        work = Path(folder)
        (work / "fleet.toml").write_text(scenario_toml(scenario, work))
        tuning = []
        if mode == "anonymous":
            (work / "anonymous.toml").write_text("[navigator.cooperation]\nenabled = false\n")
            tuning = ["--planner-config", str(work / "anonymous.toml")]
        command = [
            sys.executable, "-m", "antnav.cli", "up", "--scenario", str(work / "fleet.toml"),
            "--realtime", "--json", "--quiet", "--seed", str(seed), *tuning,
            "--robots-per-process", str(per_process), "--record", str(work / "run.mcap"),
            "--log-dir", str(work / "logs"),
        ]  # fmt: skip
        began = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        wall_s = time.perf_counter() - began
        try:
            result = json.loads(done.stdout)
            fleet, cost = result["fleet"], result["cost"]
        except (ValueError, KeyError):
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
            raise CliError("service_failed", f"{scenario.name} ({mode}): {tail[0]}") from None
    robots = result["robots"]
    times = [r["time_to_goal_s"] for r in robots if r.get("time_to_goal_s") is not None]
    paced = [c for c in cost["robots"].values() if "cmd_interval_p99_ms" in c]
    cpu = [c["planner_cpu_percent"] for c in cost["robots"].values() if "planner_cpu_percent" in c]
    realtime = None
    if paced:
        realtime = RealtimeFigures(
            cmd_vel_interval_p50_ms=statistics.median(c["cmd_interval_p50_ms"] for c in paced),
            cmd_vel_interval_p99_ms=max(c["cmd_interval_p99_ms"] for c in paced),
            cpu_percent_per_robot=statistics.fmean(cpu) if cpu else None,
        )
    ticks = max((r.get("steps", 0) for r in robots), default=0)
    return FleetRunRecord(
        robots=len(robots),
        seed=seed,
        mode=mode,
        scenario=scenario.name,
        success=fleet["reached"] == len(robots),
        reached=fleet["reached"],
        reached_fraction=fleet["reached"] / max(len(robots), 1),
        robot_collisions=fleet["robot_collisions"],
        obstacle_collisions=fleet["obstacle_collisions"],
        makespan_s=fleet["makespan_s"],
        mean_time_to_goal_s=statistics.fmean(times) if times else None,
        ticks=ticks,
        wall_s=wall_s,
        wall_ms_per_tick=1000.0 * wall_s / max(ticks, 1),
        failures=[
            f"{r['name']}: {r.get('reason', 'no outcome')}" for r in robots if not r.get("reached")
        ],
        realtime=realtime,
    )


RUNNERS: dict[str, FleetRunner] = {"lockstep": run_lockstep, "realtime": run_realtime}
"""``--clock`` → how a run is made and measured."""


# --- the command ---------------------------------------------------------------------


def fleets(map_name: str, sizes: list[int], seeds: int) -> list[Scenario]:
    """Fleet k of each size (k < ``seeds``), every one drawn before any run."""
    return [draw_fleet(map_name, n, k) for n in sizes for k in range(seeds)]


def draw_fleet(map_name: str, robots: int, seed: int, **options: float) -> Scenario:
    """:func:`sim.random_fleet.random_fleet`; a fleet that cannot be placed or a bad map is
    a one-line CliError."""
    from common.map_formats import MapFormatError
    from sim.random_fleet import RandomFleetError, random_fleet

    try:
        return random_fleet(map_name, robots, seed, **options)
    except RandomFleetError as err:
        raise CliError("bad_argument", str(err)) from None
    except (MapFormatError, OSError) as err:
        raise CliError("bad_map", f"--map {map_name}: {err}") from None


def run_fleet_experiment(args: argparse.Namespace) -> int:
    from antnav.claims.report import machine
    from antnav.navigate_command import warm_up

    scenarios = fleets(args.map, args.robots, args.seeds)
    out = output_folder(args.out)
    load_before = os.getloadavg()
    warm_up()
    runner = RUNNERS[args.clock]
    if args.clock == "realtime":
        runner = functools.partial(run_realtime, per_process=args.robots_per_process)
    jobs = [(scenario, mode) for scenario in scenarios for mode in MODES]
    records = [
        runner(scenario, mode, scenario.seed)
        for scenario, mode in tqdm(jobs, desc="fleet", disable=args.no_progress, leave=False)
    ]
    report = FleetReport(
        command=_command(args),
        map=Path(args.map).stem,
        clock=args.clock,
        robots=list(args.robots),
        seeds=args.seeds,
        machine=machine(load_before),
        summaries=summarise(records),
        runs=records,
    )
    table = format_fleet_table(report)
    text = json.dumps(msgspec.to_builtins(report), indent=1, ensure_ascii=False) + "\n"
    try:
        (out / "fleet.md").write_text(table)
        (out / "fleet.json").write_text(text)
        plot_fleet_cost(report, out / "fleet.png")
    except OSError as err:
        raise CliError("bad_output", f"cannot write results in {out}: {err}") from None
    if args.json:
        sys.stdout.write(text)
    else:
        print(table)
        print(f"wrote {out / 'fleet.md'}, {out / 'fleet.json'} and {out / 'fleet.png'}")
    return EXIT_OK


def _command(args: argparse.Namespace) -> str:
    command = (
        f"antnav experiment fleet --robots {','.join(map(str, args.robots))} --seeds {args.seeds}"
    )
    if args.map != DEFAULT_MAP:
        command += f" --map {args.map}"
    if args.clock != "lockstep":
        command += f" --clock {args.clock}"
    if args.clock == "realtime" and args.robots_per_process != AUTO:
        command += f" --robots-per-process {args.robots_per_process}"
    return command


__all__ = [
    "DEFAULT_MAP",
    "DEFAULT_ROBOTS",
    "RUNNERS",
    "FleetRunner",
    "add_arguments",
    "draw_fleet",
    "fleets",
    "mode_config",
    "robot_counts",
    "run_fleet_experiment",
    "run_lockstep",
    "run_realtime",
]
