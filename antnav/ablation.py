"""`antnav experiment ablation`: what each addition beyond the paper buys, switched off in turn.

For each DWA variant — the two heading targets of the heading term φ (Eq 4.3):
the improved DWA aims at the current sub-goal of the pruned path, the
traditional DWA at the node of the unpruned cell path (with the look-ahead, the
farthest node up to 2 m ahead that it sees with room) — the rows are:

* ``paper``: :meth:`PlannerConfig.paper`, the paper's DWA and none of the additions;
* ``full``: the variant's preset, every addition on;
* ``without NAME``: the preset with one addition off (:meth:`PlannerConfig.without`),
  for each addition that can change what the variant does
  (:meth:`PlannerConfig.variant_additions`).

Every row runs the same worlds: the shipped scenarios (``sim/scenarios/*.toml``)
plus ``--count`` generated ones (the recipe of :mod:`sim.random_scenarios`:
grey cells on the A* path, 1–3 moving obstacles crossing it; scenario k on the
paper maps in turn, seeded by k), each ``--seeds`` times: run k uses the moving
obstacles' phases drawn with seed k (:func:`sim.scenario.randomized_phases`) and
ACO seed k, as ``antnav experiment dynamic`` does.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import msgspec
from tqdm import tqdm

from antnav.claims.report import Machine, machine
from antnav.errors import EXIT_OK, CliError, output_folder

if TYPE_CHECKING:
    from services.local_planner.config import DWAVariant, PlannerConfig
    from sim.scenario import Scenario

DEFAULT_BASES = ("paper-20x20-dynamic", "paper-30x30-dynamic")
"""The shipped scenarios whose maps the generated scenarios are drawn on, in turn."""

MOVING_CONTACT_MPS = 0.01
"""A collision counts as "moving" when the robot's |v| at contact exceeds this."""


def add_arguments(experiments: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``ablation`` to the ``experiment`` sub-commands (the subparsers action)."""
    abl = experiments.add_parser(
        "ablation",
        help="the paper's DWA, the full planner, and each addition switched off",
        allow_abbrev=False,
    )
    abl.add_argument("--count", type=int, default=60, help="generated scenarios (≥ 0)")
    abl.add_argument("--seeds", type=int, default=1, help="runs per scenario and row (≥ 1)")
    abl.add_argument(
        "--scenarios", nargs="*", default=None,
        help="shipped scenario names or files (default: every shipped scenario)",
    )  # fmt: skip
    abl.add_argument(
        "--bases", nargs="+", default=list(DEFAULT_BASES),
        help="shipped scenarios whose maps the generated scenarios use, in turn",
    )  # fmt: skip
    abl.add_argument("--out", default="out/experiments", help="folder for ablation.md/.json")
    abl.add_argument("--no-progress", action="store_true")
    abl.set_defaults(handler=run_ablation)


# --- what runs ---------------------------------------------------------------------


@dataclass(frozen=True)
class Row:
    """One configuration of the table."""

    variant: str
    name: str
    """``paper``, ``full`` or ``without NAME``."""
    config: PlannerConfig

    @property
    def label(self) -> str:
        return f"{self.variant} DWA, {self.name}"


def ablation_rows() -> list[Row]:
    """paper, full and one ``without NAME`` per addition of the variant, for both variants."""
    from services.local_planner.config import PlannerConfig

    rows = []
    variants: tuple[DWAVariant, ...] = ("improved", "traditional")
    for variant in variants:
        full: PlannerConfig = getattr(PlannerConfig, variant)()
        rows.append(Row(variant, "paper", PlannerConfig.paper(variant)))
        rows.append(Row(variant, "full", full))
        rows += [Row(variant, f"without {name}", full.without(name)) for name in
                 full.variant_additions()]  # fmt: skip
    return rows


def generated_scenarios(bases: Sequence[Scenario], count: int) -> list[Scenario]:
    """Scenario k (k < ``count``) of :func:`sim.random_scenarios.random_scenario` on
    ``bases[k % len(bases)]``."""
    from sim.random_scenarios import random_scenario

    return [random_scenario(bases[k % len(bases)], k) for k in range(count)]


class RunRecord(msgspec.Struct, frozen=True, kw_only=True):
    """One run of one row."""

    scenario: str
    seed: int
    reached: bool
    collisions: int
    contact_speed_mps: float | None
    """|v| at the collision (None: no collision)."""
    stuck: bool
    """Gave up (stuck, no path) without a collision and before the time limit."""
    time_to_goal_s: float | None
    trajectory_length_m: float
    compute_ms_per_step: float
    reason: str


def run_row(row: Row, worlds: Sequence[tuple[Scenario, int]]) -> list[RunRecord]:
    from antnav.navigation import navigate
    from services.global_planner.planner import NoPathError

    records = []
    for world, seed in worlds:
        try:
            outcome = navigate(world, row.variant, seed, config=row.config)  # type: ignore[arg-type]
        except NoPathError as err:
            records.append(
                RunRecord(scenario=world.name, seed=seed, reached=False, collisions=0,
                          contact_speed_mps=None, stuck=True, time_to_goal_s=None,
                          trajectory_length_m=0.0, compute_ms_per_step=0.0, reason=str(err))
            )  # fmt: skip
            continue
        contact = abs(outcome.trajectory[-1][4]) if outcome.collisions else None
        records.append(
            RunRecord(
                scenario=world.name,
                seed=seed,
                reached=outcome.reached,
                collisions=outcome.collisions,
                contact_speed_mps=contact,
                stuck=not outcome.reached
                and not outcome.collisions
                and outcome.reason != "time limit",
                time_to_goal_s=outcome.time_to_goal_s,
                trajectory_length_m=outcome.trajectory_length_m,
                compute_ms_per_step=outcome.compute_ms_per_step,
                reason=outcome.reason,
            )
        )
    return records


# --- the summary -----------------------------------------------------------------


class RowSummary(msgspec.Struct, frozen=True, kw_only=True):
    variant: str
    name: str
    additions_off: list[str]
    runs: int
    reached: int
    collisions: int
    moving_collisions: int
    """Collisions with |v| > MOVING_CONTACT_MPS at contact."""
    stuck: int
    time_limit: int
    mean_time_to_goal_s: float | None
    """Over the runs that reached the goal."""
    mean_ms_per_step: float
    changed_vs_full: int
    """Runs whose outcome (reached, collisions, time to goal, length) differs from the
    same run of the variant's ``full`` row."""
    records: list[RunRecord]


class AblationReport(msgspec.Struct, frozen=True, kw_only=True):
    command: str
    scenarios: list[str]
    seeds: int
    machine: Machine
    rows: list[RowSummary]


def _signature(r: RunRecord) -> tuple[object, ...]:
    return (r.reached, r.collisions, r.time_to_goal_s, round(r.trajectory_length_m, 6))


def summarise(row: Row, records: list[RunRecord], full: list[RunRecord]) -> RowSummary:
    times = [r.time_to_goal_s for r in records if r.time_to_goal_s is not None]
    return RowSummary(
        variant=row.variant,
        name=row.name,
        additions_off=[name for name, on in row.config.additions().items() if not on],
        runs=len(records),
        reached=sum(r.reached for r in records),
        collisions=sum(r.collisions for r in records),
        moving_collisions=sum(
            r.contact_speed_mps is not None and r.contact_speed_mps > MOVING_CONTACT_MPS
            for r in records
        ),
        stuck=sum(r.stuck for r in records),
        time_limit=sum(r.reason == "time limit" for r in records),
        mean_time_to_goal_s=statistics.fmean(times) if times else None,
        mean_ms_per_step=statistics.fmean(r.compute_ms_per_step for r in records)
        if records
        else 0.0,
        changed_vs_full=sum(
            _signature(a) != _signature(b) for a, b in zip(records, full, strict=True)
        ),
        records=records,
    )


def format_ablation_table(report: AblationReport) -> str:
    m = report.machine
    lines = [
        f"`{report.command}`: {len(report.scenarios)} scenarios × {report.seeds} seed(s) per "
        "row (run k: obstacle phases and ACO seed k). Time to goal (simulated s) over the "
        "runs that reached it; compute is wall-clock ms per control step. *moving*: "
        f"collisions with |v| > {MOVING_CONTACT_MPS} m/s at contact; *changed*: runs whose "
        "outcome (reached, collisions, time, length) differs from the variant's full row.",
        "",
        f"Machine: {m.cpus} CPUs, {m.cpu_model}; load average (1/5/15 min) "
        f"{' / '.join(f'{x:.2f}' for x in m.load_before)} before, "
        f"{' / '.join(f'{x:.2f}' for x in m.load_after)} after.",
        "",
        "| DWA | configuration | runs | reached | collisions | moving | stuck | time limit "
        "| time to goal (s) | compute (ms/step) | changed |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in report.rows:
        time_text = f"{row.mean_time_to_goal_s:.1f}" if row.mean_time_to_goal_s else "–"
        changed = "–" if row.name == "full" else str(row.changed_vs_full)
        lines.append(
            f"| {row.variant} | {row.name} | {row.runs} | {row.reached} | {row.collisions} "
            f"| {row.moving_collisions} | {row.stuck} | {row.time_limit} | {time_text} "
            f"| {row.mean_ms_per_step:.2f} | {changed} |"
        )
    return "\n".join(lines) + "\n"


# --- the command -------------------------------------------------------------------


def run_ablation(args: argparse.Namespace) -> int:
    from antnav.navigate_command import load, warm_up
    from sim.scenario import randomized_phases
    from sim.shipped import shipped_scenario_names

    if args.count < 0:
        raise CliError("bad_argument", f"--count must be at least 0, got {args.count}")
    if args.seeds < 1:
        raise CliError("bad_argument", f"--seeds must be at least 1, got {args.seeds}")
    names = shipped_scenario_names() if args.scenarios is None else list(args.scenarios)
    scenarios = [load(name) for name in names]  # every bad file before any run
    if args.count:
        scenarios += generated_scenarios([load(name) for name in args.bases], args.count)
    out = output_folder(args.out)
    load_before = os.getloadavg()
    warm_up()
    worlds = [(randomized_phases(s, k), k) for s in scenarios for k in range(args.seeds)]
    rows = ablation_rows()
    results = {
        row.label: run_row(row, worlds)
        for row in tqdm(rows, desc="ablation", disable=args.no_progress, leave=False)
    }
    summaries = [
        summarise(row, results[row.label], results[f"{row.variant} DWA, full"]) for row in rows
    ]
    command = f"antnav experiment ablation --count {args.count} --seeds {args.seeds}"
    if args.scenarios is not None:
        command += " --scenarios " + " ".join(args.scenarios)
    if args.count and list(args.bases) != list(DEFAULT_BASES):
        command += " --bases " + " ".join(args.bases)
    report = AblationReport(
        command=command,
        scenarios=[s.name for s in scenarios],
        seeds=args.seeds,
        machine=machine(load_before),
        rows=summaries,
    )
    table = format_ablation_table(report)
    try:
        (out / "ablation.md").write_text(table)
        (out / "ablation.json").write_text(
            json.dumps(msgspec.to_builtins(report), indent=1, ensure_ascii=False) + "\n"
        )
    except OSError as err:
        raise CliError("bad_output", f"cannot write results in {out}: {err}") from None
    print(table)
    print(f"wrote {out / 'ablation.md'} and {out / 'ablation.json'}")
    return EXIT_OK
