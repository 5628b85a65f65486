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

This module is the command; the claims are measured and judged in
:mod:`antnav.claims` (one job per module), and every name is importable from here.
"""

from __future__ import annotations

import argparse
import os

import msgspec

from antnav.claims.dynamic_claims import DYNAMIC_TABLES, dynamic_claims
from antnav.claims.global_claims import GLOBAL_TABLES, global_claims
from antnav.claims.measures import (
    CORNER_CUT,
    INITIAL_TURN_S,
    LATE_ITERATION,
    colony_convergence_iteration,
    colony_runs,
    heading_change_rad,
    late_improvements,
    mean_distance_to_path_m,
    total_compute_ms,
)
from antnav.claims.report import (
    Claim,
    ClaimsReport,
    Machine,
    PaperNumbers,
    Rule,
    Sample,
    Verdict,
    machine,
)
from antnav.claims.table import format_claims_table
from antnav.claims.verdicts import (
    NEAR_OPTIMAL_PCT,
    OPTIMAL_SHARE,
    PAPER_SHARE,
    SIGNIFICANT_Z,
    VERDICT_RULES,
    Why,
    lower_claim,
    lower_verdict,
    optimal_verdict,
    safe_verdict,
    sample,
    standard_error,
)
from antnav.errors import EXIT_OK, CliError, output_folder


def add_arguments(
    experiments: argparse._SubParsersAction[argparse.ArgumentParser],
) -> None:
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


def run_claims(args: argparse.Namespace) -> int:
    from antnav.dynamic_experiment import run_scenario
    from antnav.experiment_command import _run_map
    from antnav.navigate_command import load, warm_up

    if args.seeds < 1:
        raise CliError("bad_argument", f"--seeds must be at least 1, got {args.seeds}")
    scenarios = [(key, load(key)) for key in args.scenarios]  # every bad file before any run
    out = output_folder(args.out)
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


__all__ = [
    "CORNER_CUT",
    "DYNAMIC_TABLES",
    "GLOBAL_TABLES",
    "INITIAL_TURN_S",
    "LATE_ITERATION",
    "NEAR_OPTIMAL_PCT",
    "OPTIMAL_SHARE",
    "PAPER_SHARE",
    "SIGNIFICANT_Z",
    "VERDICT_RULES",
    "Claim",
    "ClaimsReport",
    "Machine",
    "PaperNumbers",
    "Rule",
    "Sample",
    "Verdict",
    "Why",
    "add_arguments",
    "colony_convergence_iteration",
    "colony_runs",
    "dynamic_claims",
    "format_claims_table",
    "global_claims",
    "heading_change_rad",
    "late_improvements",
    "lower_claim",
    "lower_verdict",
    "machine",
    "mean_distance_to_path_m",
    "optimal_verdict",
    "run_claims",
    "safe_verdict",
    "sample",
    "standard_error",
    "total_compute_ms",
]
