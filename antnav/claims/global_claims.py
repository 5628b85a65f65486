"""The ACO claims on one map (Tables 1–2, §3.2, §4.2.1): traditional against improved ACO."""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from typing import TYPE_CHECKING

from antnav.claims.measures import (
    LATE_ITERATION,
    colony_convergence_iteration,
    colony_runs,
    late_improvements,
)
from antnav.claims.report import Claim, PaperNumbers, Verdict
from antnav.claims.verdicts import lower_claim, optimal_verdict, paper_numbers, sample
from antnav.claims.wording import pct, versus

if TYPE_CHECKING:
    from antnav.experiment_command import MapRuns
    from services.global_planner.aco import ACOResult

GLOBAL_TABLES = {"20x20": "Table 1", "30x30": "Table 2"}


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
        return paper_numbers(p_trad[i] * scale, p_imp[i] * scale) if p_trad and p_imp else None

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
            f"{versus(change, paper_column(3))}: both colonies run all T = 100 iterations "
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
                f"{versus(d, paper_column(0))}: the goal-aware heuristic (Eq 3.6) makes "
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
                f"{optimal}/{len(imp_runs)} runs have A*'s length, the mean is {pct(excess)} "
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
                f"{versus(d, paper_column(1))}: the metric counts iterations to the last "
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
                f"{versus(d, paper_column(1))}: the traditional ants end up on staircases of "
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
                f"{versus(d, paper_column(2))}: the improved path is close to A*'s, which "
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
                f"{pct(d)}: each kept segment is a line of sight between path nodes (exact "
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
                f"{pct(d)}: only the nodes where line of sight breaks are kept, so the pruned "
                f"path turns {pruned_turns.mean:.1f} times instead of {turns[1].mean:.1f}."
            ),
        ),
    ]
