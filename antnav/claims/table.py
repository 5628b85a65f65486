"""``claims.md``: one Markdown row per claim, the paper's numbers beside antnav's."""

from __future__ import annotations

from antnav.claims.report import Claim, ClaimsReport, Sample
from antnav.claims.wording import pct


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
    return f"{p.baseline:g} → {p.improved:g} ({pct(p.change_pct)})"


def _row(claim: Claim, seeds: int) -> str:
    baseline, improved = _cell(claim.baseline, seeds), _cell(claim.improved, seeds)
    change = pct(claim.change_pct)
    if claim.rule == "optimal":
        baseline = f"A* {claim.reference:.2f}"
        change = f"{pct(claim.change_pct)} vs A*"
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
