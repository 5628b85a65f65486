"""What `antnav experiment fleet` keeps and shows: one record per run, a summary per fleet
size and mode (mean ± std over the seeds), the Markdown table and the cost figure.

``fleet.json`` is :class:`FleetReport` (``msgspec.to_builtins``): the command, the
machine, every :class:`FleetSummary` and every :class:`FleetRunRecord`.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path

import msgspec

from antnav.claims.report import Machine

MODES = ("cooperative", "anonymous")
"""Cooperative: the improved preset (robots predict each other from the trajectories they
announce); anonymous: the same with the ``cooperation`` addition off (the others are
moving discs)."""


class RealtimeFigures(msgspec.Struct, frozen=True, kw_only=True):
    """What only a realtime fleet over the bus measures (None in a lockstep run): filled by
    ``--clock realtime`` from ``antnav up --json``'s ``cost``."""

    cmd_vel_interval_p50_ms: float
    """Median over robots of each robot's median interval between two cmd_vel as the
    simulator received them (10 Hz: 100 ms)."""
    cmd_vel_interval_p99_ms: float
    """The worst robot's 99th percentile of those intervals."""
    cpu_percent_per_robot: float | None
    """CPU of a robot's local planner (its process's, shared by the robots it hosts), % of
    one core while the fleet drove, mean over robots (None: no ``/proc`` to read it)."""


class FleetRunRecord(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=True):
    """One run: one fleet size, one seed, one mode."""

    robots: int
    seed: int
    mode: str
    scenario: str
    success: bool
    """Every robot reached its goal."""
    reached: int
    reached_fraction: float
    robot_collisions: int
    """Robots whose mission ended touching another robot."""
    obstacle_collisions: int
    """Robots whose mission ended touching anything else (a blocked cell, the map edge)."""
    makespan_s: float
    """Simulated time until the last robot's mission ended."""
    mean_time_to_goal_s: float | None
    """Over the robots that reached their goal (None: none did)."""
    ticks: int
    """Control ticks of the lockstep loop (the longest robot mission's steps)."""
    wall_s: float
    """Wall-clock time of the whole run (first plans included)."""
    wall_ms_per_tick: float
    failures: list[str]
    """Each robot's reason, for the robots that did not reach their goal."""
    realtime: RealtimeFigures | None = None


class Stat(msgspec.Struct, frozen=True, kw_only=True):
    """Mean and population standard deviation over ``n`` runs (as every antnav table)."""

    mean: float
    std: float
    n: int


def stat(values: Sequence[float]) -> Stat | None:
    if not values:
        return None
    std = statistics.pstdev(values) if len(values) > 1 else 0.0
    return Stat(mean=statistics.fmean(values), std=std, n=len(values))


class FleetSummary(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=True):
    """Every seed of one fleet size and mode."""

    robots: int
    mode: str
    runs: int
    successes: int
    reached_fraction: Stat
    robot_collisions: Stat
    obstacle_collisions: Stat
    makespan_s: Stat
    mean_time_to_goal_s: Stat | None
    """Over the runs in which some robot reached its goal."""
    wall_ms_per_tick: Stat
    cmd_vel_interval_p50_ms: Stat | None = None
    """Realtime runs only (see :class:`RealtimeFigures`), likewise the next two."""
    cmd_vel_interval_p99_ms: Stat | None = None
    cpu_percent_per_robot: Stat | None = None


class FleetReport(msgspec.Struct, frozen=True, kw_only=True):
    command: str
    map: str
    clock: str
    robots: list[int]
    seeds: int
    machine: Machine
    summaries: list[FleetSummary]
    runs: list[FleetRunRecord]


def summarise(records: Sequence[FleetRunRecord]) -> list[FleetSummary]:
    """One summary per (fleet size, mode), sizes ascending, modes in :data:`MODES` order."""
    groups: dict[tuple[int, str], list[FleetRunRecord]] = {}
    for record in records:
        groups.setdefault((record.robots, record.mode), []).append(record)
    order = sorted(groups, key=lambda key: (key[0], MODES.index(key[1])))
    return [_summary(groups[key]) for key in order]


def _summary(runs: list[FleetRunRecord]) -> FleetSummary:
    def over(values: Sequence[float]) -> Stat:
        result = stat(values)
        assert result is not None  # a group has at least one run
        return result

    realtime = [r.realtime for r in runs if r.realtime is not None]
    return FleetSummary(
        robots=runs[0].robots,
        mode=runs[0].mode,
        runs=len(runs),
        successes=sum(r.success for r in runs),
        reached_fraction=over([r.reached_fraction for r in runs]),
        robot_collisions=over([float(r.robot_collisions) for r in runs]),
        obstacle_collisions=over([float(r.obstacle_collisions) for r in runs]),
        makespan_s=over([r.makespan_s for r in runs]),
        mean_time_to_goal_s=stat(
            [r.mean_time_to_goal_s for r in runs if r.mean_time_to_goal_s is not None]
        ),
        wall_ms_per_tick=over([r.wall_ms_per_tick for r in runs]),
        cmd_vel_interval_p50_ms=stat([f.cmd_vel_interval_p50_ms for f in realtime]),
        cmd_vel_interval_p99_ms=stat([f.cmd_vel_interval_p99_ms for f in realtime]),
        cpu_percent_per_robot=stat(
            [f.cpu_percent_per_robot for f in realtime if f.cpu_percent_per_robot is not None]
        ),
    )


# --- the table -----------------------------------------------------------------------


def _cell(value: Stat | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value.mean:.{digits}f} ± {value.std:.{digits}f}"


HEADER = (
    "| robots | mode | success | reached | robot–robot collisions | obstacle collisions "
    "| makespan (s) | mean time to goal (s) | lockstep wall ms/tick |"
)
REALTIME_HEADER = " cmd_vel interval p50 (ms) | cmd_vel interval p99 (ms) | CPU per robot (%) |"


def format_fleet_table(report: FleetReport) -> str:
    """Markdown: one row per (fleet size, mode), mean ± std over the seeds; the realtime
    columns only when the runs measured them."""
    m = report.machine
    realtime = any(s.cmd_vel_interval_p99_ms is not None for s in report.summaries)
    lines = [
        f"`{report.command}`: random fleets on {report.map} ({report.seeds} seed(s) per row: "
        "seed k is the k-th drawn fleet and ACO seed k; both modes meet the same fleets), "
        f"improved DWA, {report.clock}. Success: runs in which every robot reached its goal; "
        "reached: fraction of the robots; collisions: robots whose mission ended in contact; "
        "makespan and time to goal in simulated s; wall ms/tick: the run's wall-clock time "
        "(first plans included) over its control ticks, "
        + (
            "every service its own process and a local planner process per robot (10 Hz, so "
            "about 100 plus the start-up); cmd_vel interval: between two of a robot's "
            "commands as the simulator received them, p50 the median robot's, p99 the worst "
            "robot's; CPU: a robot's planner process, % of one core while the fleet drove, "
            "mean over robots."
            if realtime
            else "every robot stepped in one process."
        ),
        "",
        f"Machine: {m.cpus} CPUs, {m.cpu_model}; load average (1/5/15 min) "
        f"{' / '.join(f'{x:.2f}' for x in m.load_before)} before, "
        f"{' / '.join(f'{x:.2f}' for x in m.load_after)} after.",
        "",
        HEADER + (REALTIME_HEADER if realtime else ""),
        "|---" * (9 + (3 if realtime else 0)) + "|",
    ]
    for s in report.summaries:
        row = (
            f"| {s.robots} | {s.mode} | {s.successes}/{s.runs} | {_cell(s.reached_fraction)} "
            f"| {_cell(s.robot_collisions)} | {_cell(s.obstacle_collisions)} "
            f"| {_cell(s.makespan_s, 1)} | {_cell(s.mean_time_to_goal_s, 1)} "
            f"| {_cell(s.wall_ms_per_tick)} |"
        )
        if realtime:
            row += (
                f" {_cell(s.cmd_vel_interval_p50_ms, 1)} | {_cell(s.cmd_vel_interval_p99_ms, 1)} "
                f"| {_cell(s.cpu_percent_per_robot, 1)} |"
            )
        lines.append(row)
    return "\n".join(lines) + "\n"


# --- the figure ----------------------------------------------------------------------


def plot_fleet_cost(report: FleetReport, out: Path) -> None:
    """Two panels against fleet size (log 2): lockstep wall ms per tick, and makespan;
    mean ± std over the seeds, one line per mode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (cost_ax, time_ax) = plt.subplots(1, 2, figsize=(10.0, 4.0))
    for mode, marker in zip(MODES, ("o", "s"), strict=True):
        rows = [s for s in report.summaries if s.mode == mode]
        if not rows:
            continue
        sizes = [s.robots for s in rows]
        for ax, values in (
            (cost_ax, [s.wall_ms_per_tick for s in rows]),
            (time_ax, [s.makespan_s for s in rows]),
        ):
            ax.errorbar(sizes, [v.mean for v in values], yerr=[v.std for v in values],
                        marker=marker, capsize=3, label=mode)  # fmt: skip
    for ax, label in (
        (cost_ax, f"{report.clock} wall time per tick (ms)"),
        (time_ax, "makespan (simulated s)"),
    ):
        ax.set_xscale("log", base=2)
        ax.set_xticks(report.robots, [str(n) for n in report.robots])
        ax.set_xlabel("robots")
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.suptitle(f"Fleet cost on {report.map}, {report.seeds} seed(s) per point")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


__all__ = [
    "HEADER",
    "MODES",
    "FleetReport",
    "FleetRunRecord",
    "FleetSummary",
    "RealtimeFigures",
    "Stat",
    "format_fleet_table",
    "plot_fleet_cost",
    "summarise",
]
