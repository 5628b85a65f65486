"""`antnav experiment dynamic`: the paper's Tables 3–4 over many seeds, with Figures 8–13.

Run ``k`` of a scenario uses the moving-obstacle phases of
:func:`sim.scenario.randomized_phases` with seed ``k`` and ACO seed ``k``, and
is run once with each DWA variant, so both planners meet the same worlds.
"""

from __future__ import annotations

import argparse
import re
import statistics
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from tqdm import tqdm

from antnav.errors import EXIT_OK, CliError, output_folder
from antnav.navigate_command import (
    PLANNERS,
    add_sensor_argument,
    load,
    run_navigation,
    warm_up,
    write_plot,
)

if TYPE_CHECKING:
    from antnav.navigation import NavigationOutcome
    from sim.scenario import Scenario

DEFAULT_SCENARIOS = ("paper-20x20-dynamic", "paper-30x30-dynamic")

PAPER_TABLES: dict[str, dict[str, tuple[float, float]]] = {
    "paper-20x20-dynamic": {"traditional": (35.54, 185.61), "improved": (32.71, 168.47)},
    "paper-30x30-dynamic": {"traditional": (55.25, 262.83), "improved": (47.83, 192.41)},
}
"""Tables 3–4 of the paper (single runs on its own maps): trajectory length (m), time (s)."""

PLANNER_LABELS = {"traditional": "traditional DWA", "improved": "improved DWA"}


def add_arguments(experiments: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``dynamic`` to the ``experiment`` sub-commands (the subparsers action)."""
    dyn = experiments.add_parser(
        "dynamic", help="Tables 3–4: traditional vs improved DWA", allow_abbrev=False
    )
    dyn.add_argument("--seeds", type=int, default=30, help="runs per planner and scenario (≥ 1)")
    dyn.add_argument(
        "--scenarios",
        nargs="+",
        default=list(DEFAULT_SCENARIOS),
        help="shipped scenario names or scenario files",
    )
    dyn.add_argument("--out", default="out/experiments", help="folder for the table and PNGs")
    dyn.add_argument("--no-progress", action="store_true")
    add_sensor_argument(dyn)
    dyn.set_defaults(handler=run_dynamic)


@dataclass(frozen=True)
class ScenarioRuns:
    """Every run of both planners on one scenario; ``runs[planner][k]`` used seed ``k``."""

    key: str
    """What the user asked for (a shipped name or a file), the key into PAPER_TABLES."""
    scenario: Scenario
    runs: dict[str, list[NavigationOutcome]]
    seed0_scenario: Scenario
    """The scenario with seed 0's obstacle phases (what the figure shows)."""


def run_dynamic(args: argparse.Namespace) -> int:
    if args.seeds < 1:
        raise CliError("bad_argument", f"--seeds must be at least 1, got {args.seeds}")
    from sim.scenario import with_sensor

    scenarios = [(key, with_sensor(load(key), args.sensor)) for key in args.scenarios]
    out = output_folder(args.out)
    warm_up()
    results = [
        run_scenario(key, scenario, args.seeds, show_progress=not args.no_progress)
        for key, scenario in scenarios
    ]
    table = format_dynamic_table(results, args.seeds)
    try:
        (out / "dynamic.md").write_text(table)
        figures = _write_figures(results, out)
    except OSError as err:
        raise CliError("bad_output", f"cannot write results in {out}: {err}") from None
    print(table)
    print(f"wrote {out / 'dynamic.md'} and {len(figures)} figures in {out}/")
    return EXIT_OK


def run_scenario(key: str, scenario: Scenario, seeds: int, show_progress: bool) -> ScenarioRuns:
    from sim.scenario import randomized_phases

    runs: dict[str, list[NavigationOutcome]] = {planner: [] for planner in PLANNERS}
    worlds = [randomized_phases(scenario, k) for k in range(seeds)]
    jobs = [(planner, k) for k in range(seeds) for planner in PLANNERS]
    for planner, k in tqdm(jobs, desc=scenario.name, disable=not show_progress, leave=False):
        runs[planner].append(run_navigation(worlds[k], planner, k))
    return ScenarioRuns(key, scenario, runs, worlds[0])


# --- the table -------------------------------------------------------------------


def _mean_std(values: Sequence[float]) -> str:
    if not values:
        return "–"
    mean = statistics.fmean(values)
    std = statistics.pstdev(values) if len(values) > 1 else 0.0
    return f"{mean:.2f} ± {std:.2f}"


def _failures(runs: Sequence[NavigationOutcome]) -> str:
    reasons = Counter(r.reason for r in runs if not r.reached)
    return "; ".join(f"{reason} ×{n}" for reason, n in reasons.most_common()) or "–"


def format_dynamic_table(results: Sequence[ScenarioRuns], seeds: int) -> str:
    """Markdown: one row per (scenario, planner) over the seeds, the paper's numbers beside."""
    from antnav.navigation import GLOBAL_ALGORITHM

    lines = [
        f"Dynamic navigation, {seeds} seeds per row: run k uses moving-obstacle phases "
        f"drawn with seed k and ACO seed k; both DWA variants follow the {GLOBAL_ALGORITHM} "
        "global path. Length and time to goal (simulated s) are mean ± std over successful "
        "runs; replans, min clearance and compute (wall-clock ms per control step, global "
        "planning excluded) over all runs. The paper's numbers are single runs on its own "
        "(unpublished) maps.",
        "",
        "| scenario | planner | success | collisions | trajectory length (m) "
        "| time to goal (s) | replans | min clearance (m) | compute (ms/step) "
        "| samples/step | paper (length m / time s) | failures |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for res in results:
        for planner in PLANNERS:
            runs = res.runs[planner]
            ok = [r for r in runs if r.reached]
            paper = PAPER_TABLES.get(res.key, PAPER_TABLES.get(res.scenario.name, {})).get(planner)
            paper_text = f"{paper[0]:g} / {paper[1]:g}" if paper else "–"
            clearance = [r.min_clearance_m for r in runs if r.min_clearance_m is not None]
            clearance_text = (
                f"{min(clearance):.3f} worst, {statistics.fmean(clearance):.3f} mean"
                if clearance
                else "–"
            )
            times = [r.time_to_goal_s for r in ok if r.time_to_goal_s is not None]
            lines.append(
                f"| {res.scenario.name} | {PLANNER_LABELS[planner]} "
                f"| {len(ok)}/{len(runs)} ({100 * len(ok) / len(runs):.0f}%) "
                f"| {sum(r.collisions for r in runs)} "
                f"| {_mean_std([r.trajectory_length_m for r in ok])} | {_mean_std(times)} "
                f"| {statistics.fmean(float(r.replans) for r in runs):.2f} | {clearance_text} "
                f"| {_mean_std([r.compute_ms_per_step for r in runs])} "
                f"| {statistics.fmean(r.samples_per_step for r in runs):.0f} "
                f"| {paper_text} | {_failures(runs)} |"
            )
    return "\n".join(lines) + "\n"


# --- the figures -------------------------------------------------------------------


def figure_name(scenario: Scenario) -> str:
    return "dynamic-" + re.sub(r"[^\w.-]+", "_", scenario.name) + "-seed0.png"


def _write_figures(results: Sequence[ScenarioRuns], out: Path) -> list[Path]:
    """Figures 8–13: per scenario, both planners' trajectories for seed 0 on one map."""
    written = []
    for res in results:
        seed0 = {PLANNER_LABELS[p]: res.runs[p][0] for p in PLANNERS}
        summary = "; ".join(
            f"{label}: "
            + (f"{run.time_to_goal_s:.1f} s" if run.time_to_goal_s is not None else "not reached")
            for label, run in seed0.items()
        )
        path = out / figure_name(res.scenario)
        write_plot(res.seed0_scenario, seed0, path, f"{res.scenario.name}, seed 0\n{summary}")
        written.append(path)
    return written
