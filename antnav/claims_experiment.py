"""`antnav experiment claims`: every quantitative claim of the paper, with antnav's numbers.

Each claim is measured over the seeds with the runs of `antnav experiment global`
(Tables 1–2: :func:`antnav.experiment_command._run_map`) and `antnav experiment
dynamic` (Tables 3–4: :func:`antnav.dynamic_experiment.run_scenario`), so the
numbers are the ones those tables report; what those runs do not keep (the
iteration-best length of every ACO iteration, needed for the colony's
convergence) comes from re-running the same colony, same seed, with
:func:`services.global_planner.aco.plan_aco` (checked to give the same history).

The verdict follows from the numbers by one rule per kind of claim
(:data:`VERDICT_RULES`, also written into ``claims.json``):

- ``lower`` (the improved variant is lower: shorter, faster, fewer): the change is
  Δ = (improved − baseline) / baseline of the means, significant when
  |z| ≥ :data:`SIGNIFICANT_Z` with z = (mean_i − mean_b) / √(se_i² + se_b²),
  se = std / √(n − 1) (std is the population std the tables show).
  *contradicted* if Δ ≥ 0; *weaker* if the reduction is not significant or is less
  than :data:`PAPER_SHARE` of the paper's; *reproduced* otherwise.
- ``optimal`` (the improved ACO's path is globally optimal, i.e. A*'s length):
  *reproduced* if at least :data:`OPTIMAL_SHARE` of the runs have A*'s length;
  *weaker* if the mean excess over A* is at most :data:`NEAR_OPTIMAL_PCT` %;
  *contradicted* otherwise.
- ``safe`` (the improved DWA reaches the goal without a collision): *contradicted*
  by any collision; *reproduced* if every run reached the goal; *weaker* otherwise.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import msgspec
import numpy as np

from antnav.errors import EXIT_OK, CliError

if TYPE_CHECKING:
    from antnav.dynamic_experiment import ScenarioRuns
    from antnav.experiment_command import MapRuns
    from antnav.navigation import NavigationOutcome
    from services.global_planner.aco import ACOResult
    from services.global_planner.aco_params import ACOParams

Verdict = Literal["reproduced", "weaker", "contradicted"]
Rule = Literal["lower", "optimal", "safe"]

SIGNIFICANT_Z = 2.0
"""|z| at which a difference of means counts (about 95 % two-sided)."""
PAPER_SHARE = 0.5
"""A significant reduction below this share of the paper's relative reduction is weaker."""
OPTIMAL_SHARE = 0.9
"""Share of runs at A*'s length for "globally optimal" to be reproduced."""
NEAR_OPTIMAL_PCT = 5.0
"""Mean excess over A*'s length (%) up to which "globally optimal" is weaker, not contradicted."""
LATE_ITERATION = 10
"""Best-so-far improvements after this iteration are "late" (convergence evidence)."""
CORNER_CUT = 2.0 - math.sqrt(2.0)
"""What replacing two orthogonal steps by one diagonal saves (cell size 1)."""
INITIAL_TURN_S = 10.0
"""The start phase in which the heading change is measured (§4.2.2, Figures 8–9)."""

VERDICT_RULES: dict[str, str] = {
    "lower": (
        f"Δ = (improved − baseline)/baseline of the means; z = Δmean/√(se_i² + se_b²), "
        f"se = std/√(n−1). contradicted if Δ ≥ 0; weaker if |z| < {SIGNIFICANT_Z:g} or the "
        f"reduction is < {PAPER_SHARE:g} × the paper's; else reproduced."
    ),
    "optimal": (
        f"reproduced if ≥ {OPTIMAL_SHARE:.0%} of runs have A*'s length; weaker if the mean "
        f"excess over A* is ≤ {NEAR_OPTIMAL_PCT:g} %; else contradicted."
    ),
    "safe": "contradicted by any collision; reproduced if every run reached; else weaker.",
}

GLOBAL_TABLES = {"20x20": "Table 1", "30x30": "Table 2"}
DYNAMIC_TABLES = {"paper-20x20-dynamic": "Table 3", "paper-30x30-dynamic": "Table 4"}


# --- the claims file's types ---------------------------------------------------------


class Sample(msgspec.Struct, frozen=True, kw_only=True):
    """One variant's values over the seeds (the runs a metric exists for)."""

    label: str
    values: list[float]
    mean: float
    std: float
    """Population standard deviation (as every antnav table shows)."""
    n: int


class PaperNumbers(msgspec.Struct, frozen=True, kw_only=True):
    baseline: float | None
    improved: float
    change_pct: float | None
    """(improved − baseline) / baseline, % (None without a baseline)."""


class Claim(msgspec.Struct, frozen=True, kw_only=True):
    id: str
    claim: str
    source: str
    where: str
    """The map (global claims) or scenario (dynamic claims)."""
    metric: str
    rule: Rule
    paper: PaperNumbers | None
    baseline: Sample | None
    improved: Sample
    reference: float | None = None
    """A*'s length (rule ``optimal``)."""
    collisions: int | None = None
    """Collisions of the improved runs (rule ``safe``)."""
    change_pct: float | None = None
    z: float | None = None
    """None when the standard error is 0 (a difference then counts as significant)."""
    verdict: Verdict
    why: str
    evidence: dict[str, float] = {}


class Machine(msgspec.Struct, frozen=True, kw_only=True):
    cpus: int | None
    cpu_model: str
    load_before: list[float]
    """1, 5, 15 min load averages when the runs began."""
    load_after: list[float]


class ClaimsReport(msgspec.Struct, frozen=True, kw_only=True):
    command: str
    seeds: int
    maps: list[str]
    scenarios: list[str]
    machine: Machine
    verdict_rules: dict[str, str]
    claims: list[Claim]


# --- verdicts ----------------------------------------------------------------------


def sample(label: str, values: Sequence[float]) -> Sample:
    values = [float(v) for v in values]
    mean = statistics.fmean(values) if values else math.nan
    std = statistics.pstdev(values) if len(values) > 1 else 0.0
    return Sample(label=label, values=values, mean=mean, std=std, n=len(values))


def standard_error(s: Sample) -> float:
    """std/√(n−1) (= the sample std over √n); infinite for a single run."""
    return s.std / math.sqrt(s.n - 1) if s.n > 1 else math.inf


def lower_verdict(
    baseline: Sample, improved: Sample, paper_change_pct: float | None
) -> tuple[Verdict, float | None, float | None]:
    """Rule ``lower``: the verdict, Δ (%; None for a zero baseline) and z (None when the
    standard error is 0)."""
    diff = improved.mean - baseline.mean
    change_pct = 100.0 * diff / baseline.mean if baseline.mean != 0.0 else None
    se = math.hypot(standard_error(baseline), standard_error(improved))
    z = diff / se if 0.0 < se < math.inf else (0.0 if se == math.inf else None)
    significant = (z is None and diff != 0.0) or (z is not None and abs(z) >= SIGNIFICANT_Z)
    if diff >= 0.0:
        return "contradicted", change_pct, z
    if not significant:
        return "weaker", change_pct, z
    if (
        paper_change_pct is not None
        and change_pct is not None
        and -change_pct < PAPER_SHARE * -paper_change_pct
    ):
        return "weaker", change_pct, z
    return "reproduced", change_pct, z


def optimal_verdict(improved: Sample, reference: float) -> tuple[Verdict, float]:
    """Rule ``optimal``: the verdict and the mean excess over ``reference`` (%)."""
    excess_pct = 100.0 * (improved.mean - reference) / reference
    at_optimum = sum(v <= reference + 1e-6 for v in improved.values)
    if at_optimum >= OPTIMAL_SHARE * improved.n:
        return "reproduced", excess_pct
    if excess_pct <= NEAR_OPTIMAL_PCT:
        return "weaker", excess_pct
    return "contradicted", excess_pct


def safe_verdict(reached: Sample, collisions: int) -> Verdict:
    """Rule ``safe`` on the reached flags (1.0 reached) and the collision count."""
    if collisions > 0:
        return "contradicted"
    if all(v == 1.0 for v in reached.values):
        return "reproduced"
    return "weaker"


def _paper(baseline: float | None, improved: float | None) -> PaperNumbers | None:
    if improved is None:
        return None
    change = None if baseline is None else 100.0 * (improved - baseline) / baseline
    return PaperNumbers(baseline=baseline, improved=improved, change_pct=change)


Why = Callable[[Verdict, float | None], str]
"""The sentence of why, given the verdict and Δ (%)."""


def lower_claim(
    *,
    id: str,
    claim: str,
    source: str,
    where: str,
    metric: str,
    baseline: Sample,
    improved: Sample,
    paper: PaperNumbers | None,
    why: Why,
    evidence: dict[str, float] | None = None,
) -> Claim:
    verdict, change, z = lower_verdict(baseline, improved, paper.change_pct if paper else None)
    return Claim(
        id=id,
        claim=claim,
        source=source,
        where=where,
        metric=metric,
        rule="lower",
        paper=paper,
        baseline=baseline,
        improved=improved,
        change_pct=change,
        z=z,
        verdict=verdict,
        why=why(verdict, change),
        evidence=evidence or {},
    )


# --- measurements beyond the tables ----------------------------------------------------


def colony_convergence_iteration(iteration_best: Sequence[float]) -> int | None:
    """1-based first iteration from which the iteration-best length stays at its last value:
    the colony's convergence (all later iterations' best ants as long as the last one's)."""
    if not iteration_best or not math.isfinite(iteration_best[-1]):
        return None
    last = iteration_best[-1]
    t = len(iteration_best)
    while t > 0 and abs(iteration_best[t - 1] - last) <= 1e-9:
        t -= 1
    return t + 1


def late_improvements(history: Sequence[float]) -> tuple[int, int]:
    """Best-so-far improvements after :data:`LATE_ITERATION`: how many, and how many of
    them are whole multiples of :data:`CORNER_CUT` (corner cuts of a staircase)."""
    late = cuts = 0
    for t in range(max(1, LATE_ITERATION), len(history)):
        gain = history[t - 1] - history[t]
        if gain > 1e-9:
            late += 1
            cuts += abs(gain / CORNER_CUT - round(gain / CORNER_CUT)) < 1e-6
    return late, cuts


def heading_change_rad(trajectory: Sequence[Sequence[float]], until_s: float = math.inf) -> float:
    """Σ |Δθ| (wrapped) over the trajectory's samples ``[t, x, y, θ, v, w]`` up to ``until_s``."""
    rows = np.asarray([row for row in trajectory if row[0] <= until_s + 1e-9], dtype=float)
    if len(rows) < 2:
        return 0.0
    dtheta = np.diff(rows[:, 3])
    return float(np.abs(np.arctan2(np.sin(dtheta), np.cos(dtheta))).sum())


def mean_distance_to_path_m(
    trajectory: Sequence[Sequence[float]], path_xy: Sequence[tuple[float, float]]
) -> float:
    """Mean distance (m) of the trajectory's positions from the polyline ``path_xy``."""
    points = np.asarray([row[1:3] for row in trajectory], dtype=float)
    nodes = np.asarray(path_xy, dtype=float)
    if len(nodes) == 1:
        return float(np.linalg.norm(points - nodes[0], axis=1).mean())
    a, b = nodes[:-1], nodes[1:]
    ab = b - a
    length2 = np.maximum((ab**2).sum(axis=1), 1e-12)
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip((ap * ab[None]).sum(axis=2) / length2[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return float(np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1).mean())


def total_compute_ms(outcome: NavigationOutcome) -> float:
    """The local planner's wall-clock compute over the mission (ms), global planning excluded."""
    decisions = max(1, outcome.steps + (1 if outcome.reached else 0))
    return outcome.compute_ms_per_step * decisions


# --- global claims (Tables 1–2, §3.2, §4.2.1) ------------------------------------------


def colony_runs(res: MapRuns, name: str, params: ACOParams | None = None) -> list[ACOResult]:
    """The colonies of ``res.runs[name]`` again, same seeds, for their iteration-best lengths
    (checked to repeat the planned history); with ``params``, that variant instead (a
    diagnostic ablation, not a planner antnav offers)."""
    from services.global_planner.aco import plan_aco
    from services.global_planner.astar import astar
    from services.global_planner.planner import params_for

    start, goal = (0, 0), (res.grid.rows - 1, res.grid.cols - 1)
    seed_path = astar(res.grid, start, goal)
    colonies = []
    for seed, planned in enumerate(res.runs[name]):
        again = plan_aco(res.grid, start, goal, params or params_for(name), seed, seed_path)
        if params is None and again.history != planned.history:
            raise RuntimeError(f"{res.size} {name} seed {seed}: the colony did not repeat")
        colonies.append(again)
    return colonies


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{value:+.1f} %"


def _versus(change: float | None, paper: PaperNumbers | None) -> str:
    """antnav's change, and the paper's beside it when there is one."""
    if paper is None or paper.change_pct is None:
        return _pct(change)
    return f"{_pct(change)} against the paper's {_pct(paper.change_pct)}"


def _iterations(values: Sequence[int | None]) -> list[float]:
    """Convergence iterations as floats (0 for a colony that never converged: none here)."""
    return [float(v or 0) for v in values]


def global_claims(res: MapRuns) -> list[Claim]:
    """The ACO claims on one map: traditional ACO against the improved ACO as printed."""
    from antnav.experiment_command import PAPER_TABLES
    from common.paths import turning_points
    from services.global_planner.planner import params_for

    size = res.size
    source = GLOBAL_TABLES.get(size, "Tables 1–2")
    trad_runs, imp_runs = res.runs["aco"], res.runs["improved-aco-paper"]
    shortcut_runs = res.runs["improved-aco"]
    colonies = {name: colony_runs(res, name) for name in ("aco", "improved-aco-paper")}
    shortcut_colonies = colony_runs(res, "improved-aco")
    eq36_only = colony_runs(res, "aco", params_for("aco", goal_heuristic=True))
    paper = PAPER_TABLES.get(size, {})
    p_trad, p_imp = paper.get("aco"), paper.get("improved-aco-paper")

    def paper_column(i: int, scale: float = 1.0) -> PaperNumbers | None:
        return _paper(p_trad[i] * scale, p_imp[i] * scale) if p_trad and p_imp else None

    def plateau(cs: Sequence[ACOResult]) -> list[float]:
        return _iterations([colony_convergence_iteration(c.iteration_best) for c in cs])

    trad, imp = "traditional ACO", "improved ACO"
    astar_len = res.astar.length
    lengths = (
        sample(trad, [r.length for r in trad_runs]),
        sample(imp, [r.length for r in imp_runs]),
    )
    conv = (
        sample(trad, _iterations([r.convergence_iteration for r in trad_runs])),
        sample(imp, _iterations([r.convergence_iteration for r in imp_runs])),
    )
    colony = (
        sample(trad, plateau(colonies["aco"])),
        sample(imp, plateau(colonies["improved-aco-paper"])),
    )
    shortcut_conv = statistics.fmean(_iterations([r.convergence_iteration for r in shortcut_runs]))
    shortcut_colony = statistics.fmean(plateau(shortcut_colonies))
    eq36_conv = statistics.fmean(_iterations([c.convergence_iteration for c in eq36_only]))
    eq36_colony = statistics.fmean(plateau(eq36_only))
    unsettled = statistics.fmean(
        c.iteration_best[-1] - c.history[-1] for c in colonies["improved-aco-paper"]
    )
    late = [late_improvements(c.history) for c in colonies["improved-aco-paper"]]
    late_n, late_cuts = sum(n for n, _ in late), sum(k for _, k in late)
    turns = (
        sample(trad, [float(r.turning_points) for r in trad_runs]),
        sample(imp, [float(r.turning_points) for r in imp_runs]),
    )
    runtime = (
        sample(trad, [1000.0 * r.runtime_s for r in trad_runs]),
        sample(imp, [1000.0 * r.runtime_s for r in imp_runs]),
    )
    pruned_len = sample("pruned path", [r.pruned_length for r in imp_runs])
    pruned_turns = sample("pruned path", [float(turning_points(r.pruned_path)) for r in imp_runs])
    optimal = sum(abs(r.length - astar_len) < 1e-6 for r in imp_runs)
    shortcut_optimal = sum(abs(r.length - astar_len) < 1e-6 for r in shortcut_runs)

    def runtime_why(verdict: Verdict, change: float | None) -> str:
        same = (
            f"{_versus(change, paper_column(3))}: both colonies run all T = 100 iterations "
            "of N = 50 ants (no early stop, as in Algorithm 1) in the same compiled kernel"
        )
        if verdict == "reproduced":
            return same + ", and the improved ants' walks are shorter."
        if verdict == "weaker":
            return same + (
                ", so only the improved ants' shorter walks save time, less than the paper "
                "reports or too little to tell from wall-clock noise on a shared machine."
            )
        return same + (
            ", so the cost is set by walk lengths that differ by little next to wall-clock "
            "noise on a shared machine; the paper does not say what made its improved ACO faster."
        )

    verdict, excess = optimal_verdict(lengths[1], astar_len)
    return [
        lower_claim(
            id=f"aco-length/{size}",
            claim="improved ACO paths are shorter than traditional ACO's",
            source=source,
            where=size,
            metric="path length (cells)",
            baseline=lengths[0],
            improved=lengths[1],
            paper=paper_column(0),
            why=lambda v, d: (
                f"{_versus(d, paper_column(0))}: the goal-aware heuristic (Eq 3.6) makes "
                "diagonal steps attractive, while η = 1/d_ij with β = 5 (Eq 3.2) weighs a "
                "diagonal (1/√2)^5 ≈ 0.18 of a straight step, so traditional ants walk "
                f"staircases ({lengths[0].mean:.2f} against A*'s {astar_len:.2f})."
            ),
        ),
        Claim(
            id=f"aco-optimal/{size}",
            claim="the improved ACO finds the globally optimal path (A*'s length)",
            source="abstract, §3.2, §6",
            where=size,
            metric="path length (cells)",
            rule="optimal",
            paper=None,
            baseline=None,
            improved=lengths[1],
            reference=astar_len,
            change_pct=excess,
            verdict=verdict,
            why=(
                f"{optimal}/{len(imp_runs)} runs have A*'s length, the mean is {_pct(excess)} "
                "above it"
                + (
                    ""
                    if verdict == "reproduced"
                    else ": the last refinements are single corner cuts the colony may not find "
                    "in 100 iterations"
                )
                + f"; with the detour shortcut (beyond the paper) {shortcut_optimal}/"
                f"{len(shortcut_runs)} are optimal."
            ),
            evidence={
                "optimal_runs": float(optimal),
                "shortcut_optimal_runs": float(shortcut_optimal),
            },
        ),
        lower_claim(
            id=f"aco-convergence-best-so-far/{size}",
            claim="the improved ACO converges in fewer iterations; antnav's metric: first "
            "iteration whose best-so-far length equals the final one",
            source=source,
            where=size,
            metric="convergence iteration",
            baseline=conv[0],
            improved=conv[1],
            paper=paper_column(1),
            why=lambda v, d: (
                f"{_versus(d, paper_column(1))}: the metric counts iterations to the last "
                "improvement, and the traditional colony stops improving early, stuck on "
                f"staircases {lengths[0].mean:.2f} long, while the improved one keeps cutting "
                f"corners ({late_cuts} of its {late_n} improvements after iteration "
                f"{LATE_ITERATION} over {len(late)} runs are whole multiples of 2 − √2 ≈ 0.59); "
                f"the traditional ACO with Eq 3.6 alone converges at {eq36_conv:.1f}, the "
                f"improved ACO with the detour shortcut at {shortcut_conv:.1f}."
            ),
            evidence={
                "late_improvements": float(late_n),
                "late_corner_cuts": float(late_cuts),
                "traditional_with_eq36_mean": eq36_conv,
                "improved_with_shortcut_mean": shortcut_conv,
            },
        ),
        lower_claim(
            id=f"aco-convergence-colony/{size}",
            claim="the improved ACO converges in fewer iterations; read as the colony's "
            "convergence: first iteration from which the iteration-best length stays constant",
            source=source,
            where=size,
            metric="convergence iteration",
            baseline=colony[0],
            improved=colony[1],
            paper=paper_column(1),
            why=lambda v, d: (
                f"{_versus(d, paper_column(1))}: the traditional ants end up on staircases of "
                "one length, the improved colony hardly settles before the last iterations (its "
                f"last iteration's best ant is {unsettled:.2f} longer than its best-so-far on "
                "average) because with Eq 3.6 near-optimal paths differ by corner cuts and the "
                "ants keep mixing them "
                f"(traditional ACO with Eq 3.6 alone: {eq36_colony:.1f}; improved ACO with the "
                f"detour shortcut: {shortcut_colony:.1f})."
            ),
            evidence={
                "improved_last_iteration_excess": unsettled,
                "traditional_with_eq36_mean": eq36_colony,
                "improved_with_shortcut_mean": shortcut_colony,
            },
        ),
        lower_claim(
            id=f"aco-turning-points/{size}",
            claim="improved ACO paths have fewer turning points",
            source=source,
            where=size,
            metric="turning points",
            baseline=turns[0],
            improved=turns[1],
            paper=paper_column(2),
            why=lambda v, d: (
                f"{_versus(d, paper_column(2))}: the improved path is close to A*'s, which "
                f"itself turns {res.astar.turning_points} times on this map, and the traditional "
                f"staircases keep long straight runs ({turns[0].mean:.1f} turns); the paper's "
                "maps are not published."
            ),
            evidence={"astar_turning_points": float(res.astar.turning_points)},
        ),
        lower_claim(
            id=f"aco-runtime/{size}",
            claim="the improved ACO runs faster",
            source=source,
            where=size,
            metric="runtime (ms, wall-clock)",
            baseline=runtime[0],
            improved=runtime[1],
            paper=paper_column(3, scale=1000.0),
            why=runtime_why,
        ),
        lower_claim(
            id=f"pruning-length/{size}",
            claim="deleting redundant nodes gives a shorter path (improved ACO path → pruned)",
            source="§4.2.1, Figure 3",
            where=size,
            metric="path length (cells)",
            baseline=sample("improved ACO path", lengths[1].values),
            improved=pruned_len,
            paper=None,
            why=lambda v, d: (
                f"{_pct(d)}: each kept segment is a line of sight between path nodes (exact "
                "test against square cells), never longer than the cells it replaces."
            ),
        ),
        lower_claim(
            id=f"pruning-turning-points/{size}",
            claim="deleting redundant nodes gives fewer turning points",
            source="§4.2.1, Figure 3",
            where=size,
            metric="turning points",
            baseline=sample("improved ACO path", turns[1].values),
            improved=pruned_turns,
            paper=None,
            why=lambda v, d: (
                f"{_pct(d)}: only the nodes where line of sight breaks are kept, so the pruned "
                f"path turns {pruned_turns.mean:.1f} times instead of {turns[1].mean:.1f}."
            ),
        ),
    ]


# --- dynamic claims (Tables 3–4, §4.2, §5.2) -------------------------------------------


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
        return _paper(p_trad[i], p_imp[i]) if p_trad and p_imp else None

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
    start_theta = res.scenario.start.theta_rad

    def compute_why(verdict: Verdict, change: float | None) -> str:
        dearer = per_step[1].mean > per_step[0].mean
        return (
            f"{_versus(change, paper_column(1))}: a step of the improved DWA costs "
            f"{per_step[1].mean:.2f} ms against {per_step[0].mean:.2f}"
            + (" (more samples pass its window, two more critics)" if dearer else "")
            + f", over {statistics.fmean(r.steps for r in imp_ok):.0f} steps against "
            f"{statistics.fmean(r.steps for r in trad_ok):.0f}."
        )

    def deviation_why(verdict: Verdict, change: float | None) -> str:
        if verdict == "contradicted":
            return (
                f"{_pct(change)}: measured from the ACO's cell path, the improved robot drives "
                "the pruned path's straight segments, which cut across the cells the cell path "
                "bends around."
            )
        return (
            f"{_pct(change)}: the traditional robot follows every node of the cell path and "
            "overshoots its corners (w ≤ 0.35 rad/s), the improved one drives the pruned path's "
            "straight segments and δ_g (Eq 4.6) pulls it back toward the path after an avoidance."
        )

    def start_why(verdict: Verdict, change: float | None) -> str:
        if verdict == "contradicted":
            return (
                f"{_pct(change)}: the improved robot starts facing its first sub-goal (Eq 4.4), "
                f"yet turns as much in the first {INITIAL_TURN_S:g} s as the traditional one "
                f"(which starts at {start_theta:.2f} rad), so those turns are not the start "
                "heading's."
            )
        return (
            f"{_pct(change)}: the improved robot starts facing its first sub-goal (Eq 4.4), the "
            f"traditional one at the scenario's heading ({start_theta:.2f} rad) and turns first."
        )

    return [
        lower_claim(
            id=f"dwa-length/{name}", claim="the improved DWA's trajectory is shorter",
            source=source, where=name, metric="trajectory length (m), runs that reached",
            baseline=length[0], improved=length[1], paper=paper_column(0),
            why=lambda v, d: (
                f"{_versus(d, paper_column(0))}: both follow the same improved-ACO path, the "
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
                f"{_versus(d, paper_column(1))}: it drives "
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
                f"{_pct(d)}: the pruned path has few nodes, so the robot turns where line of "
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


# --- the command -------------------------------------------------------------------------


def add_arguments(experiments: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add ``claims`` to the ``experiment`` sub-commands (the subparsers action)."""
    from antnav.dynamic_experiment import DEFAULT_SCENARIOS
    from common.data import PAPER_MAPS

    claims = experiments.add_parser(
        "claims",
        help="every quantitative claim of the paper, with antnav's numbers and a verdict",
        allow_abbrev=False,
    )
    claims.add_argument("--seeds", type=int, default=30, help="runs per variant (≥ 1)")
    claims.add_argument("--maps", nargs="+", default=list(PAPER_MAPS), choices=list(PAPER_MAPS))
    claims.add_argument(
        "--scenarios",
        nargs="+",
        default=list(DEFAULT_SCENARIOS),
        help="shipped scenario names or scenario files",
    )
    claims.add_argument("--out", default="out/experiments", help="folder for claims.md/.json")
    claims.add_argument("--no-progress", action="store_true")
    claims.set_defaults(handler=run_claims)


def machine(load_before: Sequence[float]) -> Machine:
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return Machine(
        cpus=os.cpu_count(),
        cpu_model=model,
        load_before=[round(x, 2) for x in load_before],
        load_after=[round(x, 2) for x in os.getloadavg()],
    )


def run_claims(args: argparse.Namespace) -> int:
    from antnav.dynamic_experiment import run_scenario
    from antnav.experiment_command import _run_map
    from antnav.navigate_command import load, warm_up

    if args.seeds < 1:
        raise CliError("bad_argument", f"--seeds must be at least 1, got {args.seeds}")
    scenarios = [(key, load(key)) for key in args.scenarios]  # every bad file before any run
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:  # fail before the long run, not after it
        raise CliError("bad_output", f"cannot create output folder {out}: {err.strerror}") from None
    load_before = os.getloadavg()
    warm_up()  # the planners' kernels and the DWA's, before anything is timed
    progress = not args.no_progress
    claims: list[Claim] = []
    for size in args.maps:
        claims += global_claims(_run_map(size, args.seeds, show_progress=progress))
    for key, scenario in scenarios:
        claims += dynamic_claims(run_scenario(key, scenario, args.seeds, show_progress=progress))
    report = ClaimsReport(
        command=(
            f"antnav experiment claims --seeds {args.seeds} --maps {' '.join(args.maps)} "
            f"--scenarios {' '.join(args.scenarios)} --out {args.out}"
        ),
        seeds=args.seeds,
        maps=list(args.maps),
        scenarios=list(args.scenarios),
        machine=machine(load_before),
        verdict_rules=VERDICT_RULES,
        claims=claims,
    )
    table = format_claims_table(report)
    try:
        (out / "claims.md").write_text(table)
        (out / "claims.json").write_bytes(msgspec.json.format(msgspec.json.encode(report)) + b"\n")
    except OSError as err:
        raise CliError("bad_output", f"cannot write results in {out}: {err}") from None
    print(table)
    print(f"wrote {out / 'claims.md'} and {out / 'claims.json'}")
    return EXIT_OK


# --- the table ---------------------------------------------------------------------------


def _cell(s: Sample | None, seeds: int) -> str:
    """mean ± std, both to the mean's precision; n when fewer runs than seeds."""
    if s is None or s.n == 0:
        return "–"
    digits = 2 if abs(s.mean) < 1000 else 0
    text = f"{s.mean:.{digits}f} ± {s.std:.{digits}f}"
    return text if s.n == seeds else f"{text} (n={s.n})"


def _reached(s: Sample | None) -> str:
    return "–" if s is None else f"{sum(s.values):.0f}/{s.n} reached"


def _paper_cell(claim: Claim) -> str:
    p = claim.paper
    if p is None:
        return "–"
    if p.baseline is None:
        return f"{p.improved:g}"
    return f"{p.baseline:g} → {p.improved:g} ({_pct(p.change_pct)})"


def _row(claim: Claim, seeds: int) -> str:
    baseline, improved = _cell(claim.baseline, seeds), _cell(claim.improved, seeds)
    change = _pct(claim.change_pct)
    if claim.rule == "optimal":
        baseline = f"A* {claim.reference:.2f}"
        change = f"{_pct(claim.change_pct)} vs A*"
    elif claim.rule == "safe":
        baseline = _reached(claim.baseline)
        improved = f"{_reached(claim.improved)}, {claim.collisions} collisions"
        change = "–"
    cells = [
        f"{claim.claim} ({claim.source})",
        claim.where,
        claim.metric,
        _paper_cell(claim),
        baseline,
        improved,
        change,
        f"**{claim.verdict}**",
        claim.why,
    ]
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def format_claims_table(report: ClaimsReport) -> str:
    """Markdown: one row per claim, the paper's numbers, antnav's mean ± std, verdict, why."""
    m = report.machine
    lines = [
        f"`{report.command}`: {report.seeds} seeds per variant; mean ± std (population) over "
        "the seeds (DWA rows over the runs that reached the goal; n shown when fewer). Global "
        "rows compare the traditional ACO with the improved ACO as the paper prints it (no "
        "detour shortcut); dynamic rows compare the traditional and improved DWA on the same "
        "worlds (run k: obstacle phases and ACO seed k). The paper's numbers are single runs "
        "on its own maps.",
        "",
        f"Machine: {m.cpus} CPUs, {m.cpu_model}; load average (1/5/15 min) "
        f"{' / '.join(f'{x:.2f}' for x in m.load_before)} before, "
        f"{' / '.join(f'{x:.2f}' for x in m.load_after)} after.",
        "",
        "Verdicts: " + " ".join(f"*{rule}*: {text}" for rule, text in report.verdict_rules.items()),
        "",
        "| claim (source) | map | metric | paper: baseline → improved | antnav baseline "
        "| antnav improved | change | verdict | why |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [_row(claim, report.seeds) for claim in report.claims]
    counts = {v: sum(c.verdict == v for c in report.claims) for v in ("reproduced", "weaker")}
    counts["contradicted"] = len(report.claims) - sum(counts.values())
    lines += ["", ", ".join(f"{n} {verdict}" for verdict, n in counts.items()) + "."]
    return "\n".join(lines) + "\n"
