"""The verdict of a claim, by one rule per kind (:data:`VERDICT_RULES`, also in ``claims.json``)."""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence

from antnav.claims.report import Claim, PaperNumbers, Sample, Verdict

SIGNIFICANT_Z = 2.0
"""|z| at which a difference of means counts (about 95 % two-sided)."""
PAPER_SHARE = 0.5
"""A significant reduction below this share of the paper's relative reduction is weaker."""
OPTIMAL_SHARE = 0.9
"""Share of runs at A*'s length for "globally optimal" to be reproduced."""
NEAR_OPTIMAL_PCT = 5.0
"""Mean excess over A*'s length (%) up to which "globally optimal" is weaker, not contradicted."""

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


def paper_numbers(baseline: float | None, improved: float | None) -> PaperNumbers | None:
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
