"""The DWA claims on one scenario (Tables 3–4, §4.2, §5.2): traditional against improved DWA."""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable
from typing import TYPE_CHECKING

from antnav.claims.measures import (
    INITIAL_TURN_S,
    heading_change_rad,
    mean_distance_to_path_m,
    total_compute_ms,
)
from antnav.claims.report import Claim, PaperNumbers, Sample, Verdict
from antnav.claims.verdicts import lower_claim, paper_numbers, safe_verdict, sample
from antnav.claims.wording import pct, versus

if TYPE_CHECKING:
    from antnav.dynamic_experiment import ScenarioRuns
    from antnav.navigation import NavigationOutcome

DYNAMIC_TABLES = {"paper-20x20-dynamic": "Table 3", "paper-30x30-dynamic": "Table 4"}


def dynamic_claims(res: ScenarioRuns) -> list[Claim]:
    """The DWA claims on one scenario: traditional against improved DWA, same worlds."""
    from antnav.dynamic_experiment import PAPER_TABLES
    from sim.scenario import scenario_grid

    name = res.scenario.name
    source = DYNAMIC_TABLES.get(res.key, DYNAMIC_TABLES.get(name, "Tables 3–4"))
    paper = PAPER_TABLES.get(res.key, PAPER_TABLES.get(name, {}))
    p_trad, p_imp = paper.get("traditional"), paper.get("improved")
    trad_ok = [r for r in res.runs["traditional"] if r.reached]
    imp_ok = [r for r in res.runs["improved"] if r.reached]
    if not (trad_ok and imp_ok):  # nothing to compare: the safety claim says why
        return [_safety_claim(res, source)]
    grid = scenario_grid(res.scenario)

    def both(metric: Callable[[NavigationOutcome], float]) -> tuple[Sample, Sample]:
        return (
            sample("traditional DWA", [metric(r) for r in trad_ok]),
            sample("improved DWA", [metric(r) for r in imp_ok]),
        )

    def paper_column(i: int) -> PaperNumbers | None:
        return paper_numbers(p_trad[i], p_imp[i]) if p_trad and p_imp else None

    def deviation(r: NavigationOutcome) -> float:
        return mean_distance_to_path_m(
            r.trajectory, [grid.cell_center_xy(c) for c in r.global_path]
        )

    length = both(lambda r: r.trajectory_length_m)
    time_s = both(lambda r: r.time_to_goal_s or math.nan)
    compute = both(total_compute_ms)
    per_step = both(lambda r: r.compute_ms_per_step)
    turning = both(lambda r: heading_change_rad(r.trajectory))
    start_turn = both(lambda r: heading_change_rad(r.trajectory, INITIAL_TURN_S))
    off_path = both(deviation)
    start_theta = res.scenario.start_spec().theta_rad

    def compute_why(verdict: Verdict, change: float | None) -> str:
        dearer = per_step[1].mean > per_step[0].mean
        return (
            f"{versus(change, paper_column(1))}: a step of the improved DWA costs "
            f"{per_step[1].mean:.2f} ms against {per_step[0].mean:.2f}"
            + (" (more samples pass its window, two more critics)" if dearer else "")
            + f", over {statistics.fmean(r.steps for r in imp_ok):.0f} steps against "
            f"{statistics.fmean(r.steps for r in trad_ok):.0f}."
        )

    def deviation_why(verdict: Verdict, change: float | None) -> str:
        if verdict == "contradicted":
            return (
                f"{pct(change)}: measured from the ACO's cell path, the improved robot drives "
                "the pruned path's straight segments, which cut across the cells the cell path "
                "bends around."
            )
        return (
            f"{pct(change)}: the traditional robot follows every node of the cell path and "
            "overshoots its corners (w ≤ 0.35 rad/s), the improved one drives the pruned path's "
            "straight segments and δ_g (Eq 4.6) pulls it back toward the path after an avoidance."
        )

    def start_why(verdict: Verdict, change: float | None) -> str:
        if verdict == "contradicted":
            return (
                f"{pct(change)}: the improved robot starts facing its first sub-goal (Eq 4.4), "
                f"yet turns as much in the first {INITIAL_TURN_S:g} s as the traditional one "
                f"(which starts at {start_theta:.2f} rad), so those turns are not the start "
                "heading's."
            )
        return (
            f"{pct(change)}: the improved robot starts facing its first sub-goal (Eq 4.4), the "
            f"traditional one at the scenario's heading ({start_theta:.2f} rad) and turns first."
        )

    return [
        lower_claim(
            id=f"dwa-length/{name}", claim="the improved DWA's trajectory is shorter",
            source=source, where=name, metric="trajectory length (m), runs that reached",
            baseline=length[0], improved=length[1], paper=paper_column(0),
            why=lambda v, d: (
                f"{versus(d, paper_column(0))}: both follow the same improved-ACO path, the "
                "improved DWA after redundant-node deletion (any-angle segments), the "
                "traditional one through every cell node, corners included."
            ),
        ),
        lower_claim(
            id=f"dwa-time/{name}",
            claim='the improved DWA reaches the goal sooner (the paper\'s "runtime")',
            source=source, where=name, metric="time to goal (simulated s)",
            baseline=time_s[0], improved=time_s[1], paper=paper_column(1),
            why=lambda v, d: (
                f"{versus(d, paper_column(1))}: it drives "
                f"{length[0].mean - length[1].mean:.1f} m less and turns "
                f"{turning[1].mean:.1f} rad in all against {turning[0].mean:.1f}, each turn at "
                "w ≤ 0.35 rad/s (a right angle takes at least 4.5 s)."
            ),
        ),
        lower_claim(
            id=f"dwa-compute/{name}",
            claim="the improved DWA takes less runtime (read as wall-clock compute per mission)",
            source=source, where=name,
            metric="local-planner compute per mission (ms; the paper: runtime, s)",
            baseline=compute[0], improved=compute[1], paper=paper_column(1), why=compute_why,
        ),
        _safety_claim(res, source),
        lower_claim(
            id=f"dwa-smoothness/{name}",
            claim="the improved DWA's motion is smoother (total heading change)",
            source="§5.2, Remark 3", where=name, metric="Σ|Δθ| over the run (rad)",
            baseline=turning[0], improved=turning[1], paper=None,
            why=lambda v, d: (
                f"{pct(d)}: the pruned path has few nodes, so the robot turns where line of "
                "sight breaks instead of at every staircase corner of the cell path."
            ),
        ),
        lower_claim(
            id=f"dwa-path-deviation/{name}",
            claim="the improved DWA stays closer to the global path",
            source="§5.2, Figures 8–9, 12–13", where=name,
            metric="mean distance from the first global path (m)",
            baseline=off_path[0], improved=off_path[1], paper=None, why=deviation_why,
        ),
        lower_claim(
            id=f"dwa-initial-turn/{name}",
            claim="the improved DWA avoids the large turn at the start (initial heading, Eq 4.4)",
            source="§4.2.2, Figures 8–9", where=name,
            metric=f"Σ|Δθ| in the first {INITIAL_TURN_S:g} s (rad)",
            baseline=start_turn[0], improved=start_turn[1], paper=None, why=start_why,
        ),
    ]  # fmt: skip


def _safety_claim(res: ScenarioRuns, source: str) -> Claim:
    runs, trad_runs = res.runs["improved"], res.runs["traditional"]
    reached = sample("improved DWA", [1.0 if r.reached else 0.0 for r in runs])
    trad = sample("traditional DWA", [1.0 if r.reached else 0.0 for r in trad_runs])
    collisions = sum(r.collisions for r in runs)
    verdict = safe_verdict(reached, collisions)
    failures = "; ".join(sorted({r.reason for r in runs if not r.reached}))
    why = f"{sum(r.reached for r in runs)}/{len(runs)} reached with {collisions} collisions"
    if verdict == "reproduced":
        why += (
            ": the admissible window (Eq 4.2) is checked against every sensed obstacle and a "
            "braking plan is kept, so the robot stops rather than hits."
        )
    else:
        why += f"; the runs that did not reach ended with: {failures}."
    return Claim(
        id=f"dwa-safe/{res.scenario.name}",
        claim="the improved DWA reaches the goal collision-free",
        source=f"{source}, §5.2", where=res.scenario.name,
        metric="reached share (collisions counted)", rule="safe", paper=None,
        baseline=trad, improved=reached, collisions=collisions, verdict=verdict, why=why,
        evidence={
            "traditional_reached": float(sum(r.reached for r in trad_runs)),
            "traditional_collisions": float(sum(r.collisions for r in trad_runs)),
        },
    )  # fmt: skip
